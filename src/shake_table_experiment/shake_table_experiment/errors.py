"""Exceptions of the experiment (a case, its pre-flight, its outputs, the ROS domain), also raised by the launch
and the studies for a case they cannot run."""

from __future__ import annotations


class ExperimentError(Exception):
    """Base class of the errors of a case that the shake-table command reports in one line (exit status 2 unless
    the error says another)."""


class CaseError(ExperimentError, ValueError):
    """A case (command-line options or parameter file) is not valid."""


class PreflightError(CaseError):
    """A pre-flight check failed: the run would move the table outside its limits."""


class DomainBusyError(ExperimentError):
    """Another experiment holds the ROS domain: the run refuses to start (exit status 4, like the plant's)."""

    exit_code = 4
