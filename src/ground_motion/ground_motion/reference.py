"""The experiment's reference, defined once: which record, in which units, scaled and cut how, at which rate.

Every part of a run that needs the reference builds it from a :class:`ReferenceSpec` - the controller node (for
the contract's context and NSBC's feed-forward), the scorer and the recorder (which score it and write it into the
bag), the offline simulation (``shake_table_experiment.case``) - so that a controller is scored against the run's
reference and never against a value it sends itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ground_motion.records import WINDOW_TAPER_S, GroundMotion, prepare_reference, read_record, synthetic_motion


@dataclass(frozen=True)
class ReferenceSpec:
    """What the reference of a run is made of.

    Parameters
    ----------
    record : str
        The record file; ``''`` = the built-in synthetic motion (:func:`~ground_motion.records.synthetic_motion`).
    units : str
        The units of the record's values; ``''`` = the format's default (or the file's header).
    amplitude : float
        Scale factor, 1.0 = 100 %, in (0, 10].
    window : (float, float), optional
        Start and end [s] inside the record; None = the whole record.
    dt : float
        Control period [s].
    taper : float
        A window's taper and its zones to and from rest [s] (:func:`~ground_motion.records.prepare_reference`);
        0 = the plain cut.
    """

    record: str = ''
    units: str = ''
    amplitude: float = 1.0
    window: tuple[float, float] | None = None
    dt: float = 0.001
    taper: float = WINDOW_TAPER_S

    def motion(self) -> GroundMotion:
        """The record as read (before resampling, scaling and windowing)."""
        if not self.record:
            return synthetic_motion(dt=self.dt)
        return read_record(Path(self.record), self.units or None)

    def prepare(self) -> GroundMotion:
        """The reference acceleration the table realises, one value per step [m/s^2] (``.acceleration``)."""
        return prepare_reference(self.motion(), self.dt, self.amplitude, self.window, self.taper)

    @staticmethod
    def from_parameters(record: str, units: str, amplitude: float, window: list[float],
                        dt: float, taper: float = WINDOW_TAPER_S) -> ReferenceSpec:
        """The spec of the nodes' parameters: ``window`` as a ROS parameter, ``[0.0]`` (one value) = whole record."""
        return ReferenceSpec(record, units, float(amplitude),
                             (float(window[0]), float(window[1])) if len(window) == 2 else None, dt, float(taper))

    def parameters(self) -> dict:
        """The nodes' parameters of this spec (the inverse of :meth:`from_parameters`, without ``dt``); a record
        file as an absolute path, for a node started in another directory (``shake-table run --external``)."""
        record = str(Path(self.record).resolve()) if self.record and Path(self.record).is_file() else self.record
        return {'record': record, 'units': self.units, 'amplitude': float(self.amplitude),
                'window': [float(v) for v in self.window] if self.window else [0.0],
                'window_taper': float(self.taper)}
