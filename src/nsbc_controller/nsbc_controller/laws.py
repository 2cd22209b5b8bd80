"""The control laws of this package by name (importable without scipy: the command line's --help reads them)."""

from __future__ import annotations

#: ``ibc``: the inverse-model feed-forward alone; ``nsbc``: plus the nonlinear-signal feedback (paper Eq. 7-10).
CONTROLLERS = ('ibc', 'nsbc')
