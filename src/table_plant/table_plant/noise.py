"""The measurement noise of the simulated table (importable without numpy: the command line's --help reads it)."""

from __future__ import annotations

from dataclasses import dataclass

from table_plant.errors import TableParameterError


@dataclass(frozen=True)
class SensorNoise:
    """White Gaussian measurement noise, seeded (standard deviations; 0 disables a channel)."""

    displacement_std: float = 0.0     # [m]
    acceleration_std: float = 0.0     # [m/s^2]
    seed: int = 0

    def validate(self) -> None:
        """Raise TableParameterError for negative standard deviations."""
        if self.displacement_std < 0.0 or self.acceleration_std < 0.0:
            raise TableParameterError('noise standard deviations must be >= 0')


#: Noise of the paper-style numerical simulation (docs/reproduction.md explains the choice).
PAPER_NOISE = SensorNoise(displacement_std=1.0e-5, acceleration_std=0.027, seed=1)
