"""Shake table plant of the NDE lab: table models (pure numpy/scipy) and the table_plant node."""
