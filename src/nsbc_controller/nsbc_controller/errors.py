"""Exceptions of the nsbc_controller package."""

from __future__ import annotations


class ControllerError(Exception):
    """Base class of the errors raised by the nsbc_controller package."""


class ModelParameterError(ControllerError, ValueError):
    """A parameter of the linear model or of a filter is outside its allowed range."""


class ControllerLoadError(ControllerError, ValueError):
    """A controller cannot be found or made: an unknown name, a file that is missing, raises on import, lacks
    ``make_controller``, or whose ``make_controller`` raises or returns no controller. The message names it."""


class ControllerRuntimeError(ControllerError, RuntimeError):
    """A controller failed during the run: it raised, or answered a value that is not a finite number. The
    message names the controller and the step."""
