"""What a case and the command line choose from, importable without numpy (``shake-table --help`` reads it)."""

from __future__ import annotations

#: The modes of a run: the structure simulated on the table, the NDE, or the bare table.
MODES = ('mounted', 'nde', 'bare')
#: What each mode is, for --help and the first line of every summary.
MODE_HELP = {
    'mounted': 'the structure on the table, simulated as one plant (paper Section 3; Section 4.2 with --actual)',
    'nde': 'the bare table disturbed by the numerical structure through u_d = f_d / k0b (paper Section 4.1)',
    'bare': 'the bare table, undisturbed (identification)',
}
STRUCTURES = ('linear', 'nonlinear')
DT = 0.001
#: Highest denominator order of a ``sysid`` fit.
MAX_ORDER = 8
