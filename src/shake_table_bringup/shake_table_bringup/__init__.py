"""Bring-up of the NDE lab: cases, the offline simulation, the graph launcher and the shake-table command."""
