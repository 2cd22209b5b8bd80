"""Shake table plant of the NDE lab: table models (pure numpy) and the table_plant node."""
