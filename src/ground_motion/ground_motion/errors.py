"""Exceptions of the ground_motion package."""

from __future__ import annotations


class GroundMotionError(Exception):
    """Base class of the errors raised by the ground_motion package."""


class RecordError(GroundMotionError, ValueError):
    """A ground-motion record cannot be read or is not valid, or its preparation (amplitude, window) is out of range.

    The message names the file, and the line where there is one.
    """
