"""Exceptions of the metrics package."""

from __future__ import annotations


class MetricsError(Exception):
    """Base class of the errors raised by the metrics package."""


class SignalMismatchError(MetricsError, ValueError):
    """The reference and the response cannot be compared (length, emptiness, non-finite values)."""


class BagError(MetricsError):
    """A rosbag2 bag cannot be written or read as this project expects."""
