"""Ocean current: constant and irrotational in {n} (SPEC §3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from netpen.frames import unit_ne_from_compass_deg


@dataclass(frozen=True)
class ConstantCurrent:
    speed_mps: float
    toward_deg: float  # compass direction the water flows TOWARD

    def velocity_ned(self) -> np.ndarray:
        """Water velocity (3,) in {n}, m/s."""
        return self.speed_mps * unit_ne_from_compass_deg(self.toward_deg)
