"""Exceptions of the table_plant package."""

from __future__ import annotations


class TablePlantError(Exception):
    """Base class of the errors raised by the table_plant package."""


class TableParameterError(TablePlantError, ValueError):
    """A table parameter is outside its physical range."""


class StrokeLimitError(TablePlantError):
    """The table displacement left the stroke of the actuator."""

    def __init__(self, step: int, displacement: float, stroke: float) -> None:
        super().__init__(f'table displacement {displacement:+.4f} m at step {step} exceeds the stroke '
                         f'limit +-{stroke:.4f} m')
        self.step = step
        self.displacement = displacement
        self.stroke = stroke


class TargetError(TablePlantError):
    """The real-time table target did something the protocol does not allow, or reported a fault."""


class TargetProtocolError(TargetError):
    """A malformed or out-of-sequence packet from the target."""


class TargetFaultError(TargetError):
    """The target reported a fault in its status (its own interlock, stroke or watchdog)."""


class TableModelError(TableParameterError):
    """A physical table model (a model file or its values) that cannot run: the message names the file and the
    field."""
