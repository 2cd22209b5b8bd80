"""NSBC and IBC shake-table controllers (paper Eq. 13-15), ground-motion records and the controller node."""
