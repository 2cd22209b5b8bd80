"""Numerical structures of the NDE: restoring-force laws, SDOF structure, velocity fusion (paper Eq. 6, 11)."""
