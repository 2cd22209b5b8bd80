"""Control-accuracy metrics of the NDE lab (paper Eq. 12), scorer and recorder nodes, bag analysis."""
