"""Bring-up of the NDE lab: the shake-table command (its parser and handlers) and the parameter files."""
