"""The reference's defaults that the command line states in its help (this module imports nothing, so
``shake-table --help`` stays free of numpy)."""

#: A window's taper, and its zones to and from rest, where it cuts into the record [s]
#: (:func:`ground_motion.records.prepare_reference`).
WINDOW_TAPER_S = 1.0

#: Corner of the record's baseline [Hz] (``discrete_time.baseline``): the feed-forward's high-pass
#: (``nsbc_controller.feedforward``, its ``highpass_hz``) and where a window takes the whole record's baseline.
BASELINE_HZ = 0.05
