"""The reference's defaults that the command line states in its help (this module imports nothing, so
``shake-table --help`` stays free of numpy)."""

#: A window's taper, and its zones to and from rest, where it cuts into the record [s]
#: (:func:`ground_motion.records.prepare_reference`).
WINDOW_TAPER_S = 1.0
