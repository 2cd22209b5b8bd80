"""The experiment's reference: a ground-motion record as every node and the offline simulation realise it."""
