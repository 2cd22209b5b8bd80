"""Exceptions of the numerical_structure package."""

from __future__ import annotations


class StructureError(Exception):
    """Base class of the errors raised by the numerical_structure package."""


class StructureParameterError(StructureError, ValueError):
    """A structural parameter is outside its physical range."""
