"""Discrete-time design the cores share at run time, on numpy alone.

- :mod:`~discrete_time.hold`: the matrix exponential and the zero-order hold of a state space (the exact
  discretisation of every model here), transfer function <-> state space;
- :mod:`~discrete_time.butterworth`: Butterworth low-, high- and band-pass filters, bilinear with pre-warping;
- :mod:`~discrete_time.resampling`: polyphase resampling with a Kaiser-windowed FIR;
- :mod:`~discrete_time.filtering`: the bilinear transform of a transfer function, IIR and zero-phase filtering of a
  whole signal (the built-in ground motion's generation).

They are what ``scipy.linalg.expm``, ``scipy.signal.cont2discrete`` / ``tf2ss`` / ``ss2tf`` / ``butter`` /
``resample_poly`` / ``bilinear`` / ``lfilter`` / ``sosfiltfilt`` compute, by the same algorithms and, but for the
matrix exponential and the resampling's convolution (a few units of round-off), to the same bits
(``test_discrete_time.py`` checks them against scipy): importing ``scipy.signal`` costs 0.7 s on the development
machine, most of a ``shake-table simulate`` and of a node's start, for a handful of small designs. scipy stays the
library of the offline analysis (identification, spectra, correlation, eigen-analysis).
"""
