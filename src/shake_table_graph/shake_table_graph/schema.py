"""One description of every ROS parameter, written on the core's dataclass field it sets (no rclpy here).

A core declares a field with :func:`param` (default, description, unit, range); the node declares the ROS
parameter from it (:func:`shake_table_graph.parameters.declare_fields`), the launcher writes its value from the
dataclass instance (:func:`parameter_values`), and ``docs/parameters.md`` is generated from it
(``python -m shake_table_graph.schema``) - so the name, default, unit and range are written once.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

#: Key of the field metadata that carries a :class:`ParamInfo`.
PARAM = 'ros_parameter'


@dataclass(frozen=True)
class ParamInfo:
    """What a ROS parameter means: its description, unit and allowed range or choices."""

    description: str
    unit: str = ''
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    #: The ROS parameter's name where it is not the field's (``abort_ramp_time`` sets ``ramp_time``).
    name: str | None = None

    def text(self) -> str:
        """The description with its unit, as the ParameterDescriptor shows it."""
        return self.description + (f' [{self.unit}]' if self.unit else '')


def param(default: Any, description: str, unit: str = '', low: float | None = None, high: float | None = None,
          choices: tuple[str, ...] | None = None, name: str | None = None) -> Any:
    """A dataclass field that is also a ROS parameter (named ``name``, by default the field's name)."""
    return field(default=default, metadata={PARAM: ParamInfo(description, unit, low, high, choices, name)})


def described_fields(cls) -> list[tuple[str, Any, ParamInfo]]:
    """``(field name, default, info)`` of every field of the dataclass ``cls`` declared with :func:`param`."""
    return [(f.name, f.default, f.metadata[PARAM]) for f in fields(cls) if PARAM in f.metadata]


def parameter_name(field_name: str, info: ParamInfo) -> str:
    """The ROS parameter's name of a described field."""
    return info.name or field_name


def described(cls, field_name: str) -> tuple[Any, ParamInfo]:
    """``(default, info)`` of one described field (for help texts that quote its default and range)."""
    for name, default, info in described_fields(cls):
        if name == field_name:
            return default, info
    raise KeyError(f'{cls.__name__}.{field_name} is not declared with param()')


def parameter_values(instance) -> dict[str, Any]:
    """The ROS parameters that set ``instance`` (a dataclass with :func:`param` fields), by parameter name."""
    return {parameter_name(name, info): getattr(instance, name)
            for name, _default, info in described_fields(type(instance))}
