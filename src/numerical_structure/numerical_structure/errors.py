"""Exceptions of the numerical_structure package."""

from __future__ import annotations


class StructureError(Exception):
    """Base class of the errors raised by the numerical_structure package."""


class StructureParameterError(StructureError, ValueError):
    """A structural parameter is outside its physical range."""


class StructureModelError(StructureError, ValueError):
    """A structure model file cannot be used: it is missing, malformed, or its model is not physical."""


class StructureRuntimeError(StructureError, RuntimeError):
    """A structure model failed while it ran (an analysis step that did not converge)."""
