"""The interface of a numerical structure on the table: what the NDE node, the offline simulation and the plant's
mounted mode drive, whatever the structure is (the paper's SDOF, a shear building, an OpenSeesPy model).

Every step the structure is moved by the table: the measured table displacement, the table velocity (the Eq. 6
fusion in an NDE) and the measured table acceleration; it returns the force it exerts on the table (the base
shear ``f_d``; the NDE feeds back ``u_d = f_d / k0b``, Eq. 5) and its response storey by storey.

Sign conventions (those of the SDOF, paper Eq. 3): displacements are absolute and positive in the excitation
direction; a storey's drift is the displacement of its floor relative to the floor below (storey 1: relative to
the table); ``f_d`` is positive when it pulls the table in the positive direction, so ``f_d = -sum m_i a_i`` (the
floors' absolute accelerations); storey ``i``'s shear is the force it carries, ``V_i = -sum_{j >= i} m_j a_j``
(``V_1 = f_d``).
"""

from __future__ import annotations

from typing import Protocol


class StructureResponse:
    """What a structure gives back for one step (SI units).

    Attributes
    ----------
    force : float
        Force on the table, the base shear ``f_d`` [N].
    drift : float
        Drift of the first storey (the SDOF's ``delta = y1 - y0``) [m].
    restoring_force : float
        Restoring force of the first storey: the spring's ``f_k(delta)`` where the model separates it (SDOF, shear
        building), else the first storey's shear [N].
    drifts : tuple of float
        Drift of every storey, bottom up [m].
    storey_shears : tuple of float
        Shear of every storey, ``V_i = -sum_{j >= i} m_j a_j`` [N].
    floor_accelerations : tuple of float
        Absolute acceleration of every floor, bottom up [m/s^2].
    """

    __slots__ = ('force', 'drift', 'restoring_force', 'drifts', 'storey_shears', 'floor_accelerations')

    def __init__(self, force: float, drift: float, restoring_force: float, drifts: tuple[float, ...],
                 storey_shears: tuple[float, ...], floor_accelerations: tuple[float, ...]) -> None:
        self.force = force
        self.drift = drift
        self.restoring_force = restoring_force
        self.drifts = drifts
        self.storey_shears = storey_shears
        self.floor_accelerations = floor_accelerations


class Structure(Protocol):
    """A numerical structure driven by the table motion, one control period per :meth:`step`."""

    @property
    def mass(self) -> float:
        """Total mass carried by the table [kg]."""
        ...

    @property
    def storeys(self) -> int:
        """Number of storeys (1 for an SDOF)."""
        ...

    @property
    def yielded_steps(self) -> int | None:
        """Steps in which a hysteretic element yielded (None where the model does not tell: an OpenSees model)."""
        ...

    def step(self, table_displacement: float, table_velocity: float,
             table_acceleration: float = 0.0) -> StructureResponse:
        """Advance one step to the end-of-step table displacement [m], velocity [m/s] and acceleration [m/s^2].

        Raises
        ------
        StructureRuntimeError
            The model cannot advance (an OpenSees analysis that does not converge); the message names the model
            and the step.
        """
        ...

    def reset(self) -> None:
        """Return to rest."""
        ...

    def close(self) -> None:
        """Release what the structure holds (an OpenSees domain); a closed structure is not stepped again."""
        ...
