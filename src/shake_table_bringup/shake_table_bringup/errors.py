"""Exceptions of the shake_table_bringup package."""

from __future__ import annotations


class BringupError(Exception):
    """Base class of the errors raised by the bring-up package."""


class CaseError(BringupError, ValueError):
    """A case (command-line options or parameter file) is not valid."""


class PreflightError(CaseError):
    """A pre-flight check failed: the run would move the table outside its limits."""


class DomainBusyError(BringupError):
    """Another experiment holds the ROS domain: the run refuses to start (exit status 4, like the plant's)."""

    exit_code = 4
