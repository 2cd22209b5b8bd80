"""The reference's node parameters, declared alike by every node that builds the reference."""

from __future__ import annotations

from ground_motion.records import UNITS, WINDOW_TAPER_S
from ground_motion.reference import ReferenceSpec
from shake_table_graph.parameters import declare


def declare_reference(node, dt: float) -> ReferenceSpec:
    """Declare ``record``, ``units``, ``amplitude``, ``window`` and ``window_taper`` on ``node``; return the spec they
    give.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (the controller, the scorer, the recorder).
    dt : float
        The node's control period [s] (its ``rate_hz``).
    """
    record = declare(node, 'record', '', 'reference record file ("" = built-in synthetic motion)')
    units = declare(node, 'units', '', 'units of the record values ("" = the format default)',
                    choices=('',) + tuple(UNITS))
    amplitude = declare(node, 'amplitude', 1.0, 'record scale, 1.0 = 100 %', 1e-3, 10.0)
    window = declare(node, 'window', [0.0], 'record window [T0, T1] in s; one value = whole record')
    taper = declare(node, 'window_taper', WINDOW_TAPER_S, 'a window\'s taper and its zones to and from rest [s]; '
                    '0 = the plain cut', 0.0, 10.0)
    return ReferenceSpec.from_parameters(record, units, amplitude, list(window), dt, taper)
