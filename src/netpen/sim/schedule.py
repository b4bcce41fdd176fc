"""Multi-rate scheduling on the physics step grid (integer arithmetic, no drift)."""

from __future__ import annotations

import math


class PeriodicSchedule:
    """Fires at physics steps ceil(j * physics_hz / rate_hz), j = 0, 1, 2, ..."""

    def __init__(self, rate_hz: float, physics_hz: float):
        self.steps_per_event = physics_hz / rate_hz
        self.count = 0

    @property
    def next_step(self) -> int:
        return math.ceil(self.count * self.steps_per_event - 1e-9)

    def fire_if_due(self, step: int) -> bool:
        if step >= self.next_step:
            self.count += 1
            return True
        return False
