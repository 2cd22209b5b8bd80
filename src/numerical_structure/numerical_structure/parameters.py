"""ROS parameters of a structure, declared the same way by the structure node and the plant's mounted mode."""

from __future__ import annotations

from rclpy.node import Node

from shake_table_graph.parameters import declare
from numerical_structure.sdof import StructureParameters
from numerical_structure.springs import TrilinearParameters


def declare_structure(node: Node) -> StructureParameters:
    """Declare the structure parameters (shared by the plant's mounted mode and the structure node)."""
    kind = declare(node, 'structure', 'nonlinear', 'spring law of the structure', choices=('linear', 'nonlinear'))
    m1 = declare(node, 'm1', 200.0, 'structure mass [kg]', 1e-3, 1e6)
    c1 = declare(node, 'c1', 54.54, 'structure damping [N s/m]', 0.0, 1e9)
    k1 = declare(node, 'k1', 37.18e3, 'structure initial stiffness [N/m]', 1e-3, 1e12)
    tri = TrilinearParameters(
        k1=k1,
        delta11=declare(node, 'delta11', 0.03, 'first elastic limit of Eq. 11 [m]', 1e-6, 10.0),
        delta12=declare(node, 'delta12', 0.045, 'second elastic limit of Eq. 11 [m]', 1e-6, 10.0),
        r11=declare(node, 'r11', 0.5, 'stiffness ratio after the first limit [-]', 0.0, 1.0),
        r12=declare(node, 'r12', 0.05, 'stiffness ratio after the second limit [-]', 0.0, 1.0))
    params = StructureParameters(m1=m1, c1=c1, k1=k1, nonlinear=kind == 'nonlinear', trilinear=tri)
    params.validate()
    return params
