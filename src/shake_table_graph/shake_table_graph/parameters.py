"""Declaring validated ROS parameters in one line each (default, description, range, read-only)."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from shake_table_graph.schema import described_fields, parameter_name
from shake_table_graph.topics import RunBinding


def declare(node: Node, name: str, default: Any, description: str, low: float | None = None,
            high: float | None = None, read_only: bool = True, choices: tuple[str, ...] | None = None) -> Any:
    """Declare ``name`` with a ParameterDescriptor and return its value.

    Numeric ranges are enforced by rclpy on set; ``choices`` are listed in the description and checked here.

    Raises
    ------
    ValueError
        The value (from a YAML file or ``-p``) is not one of ``choices``.
    """
    text = description + (f' (one of: {", ".join(choices)})' if choices else '')
    desc = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None and high is not None:
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
        elif isinstance(default, float):
            desc.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    value = node.declare_parameter(name, default, desc).value
    if choices is not None and value not in choices:
        raise ValueError(f'parameter {node.get_name()}.{name} = {value!r} is not one of {choices}')
    return value


def declare_run(node: Node) -> RunBinding:
    """Declare ``run_id`` (the experiment this node takes part in) and return the node's binding to it."""
    return RunBinding(declare(node, 'run_id', '', 'identity of the run this node takes part in ("" = the first run '
                              'whose table_plant it sees waiting to start)'))


def declare_fields(node: Node, cls) -> dict[str, Any]:
    """Declare a ROS parameter for every :func:`~shake_table_graph.schema.param` field of the dataclass ``cls``
    (its name, default, description with unit, and range) and return their values by field name."""
    return {name: declare(node, parameter_name(name, info), default, info.text(), info.low, info.high,
                          choices=info.choices)
            for name, default, info in described_fields(cls)}
