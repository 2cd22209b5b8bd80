"""Exceptions of the nsbc_controller package."""

from __future__ import annotations


class ControllerError(Exception):
    """Base class of the errors raised by the nsbc_controller package."""


class ModelParameterError(ControllerError, ValueError):
    """A parameter of the linear model or of a filter is outside its allowed range."""


class RecordError(ControllerError, ValueError):
    """A ground-motion record cannot be read or is not valid.

    The message names the file, and the line where there is one.
    """
