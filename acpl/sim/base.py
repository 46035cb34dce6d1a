"""A moving robot base (Fig. 10 of the paper): the documented motion.

acpl's world frame is the robot's base frame. In a world built with a moving base
(``World(base_motion=...)``), the Panda's base slides on the floor under a stiff
position servo that follows :meth:`BaseSway.offset` (its own x, y in the
simulator's fixed frame, m), and every pose the world reports is in the base's
frame, as a mobile manipulator's sensors report them: the objects drift in it
while the base moves. Policies, demonstrators and success checks are unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acpl.errors import InputError

#: The base's servo on each horizontal axis: stiffness (N/m) and damping (N s/m); it
#: follows the 5 cm/s sway within 3 mm while the arm works (tests/test_base.py).
BASE_KP = 4.0e4
BASE_KV = 2.0e3


@dataclass(frozen=True)
class BaseSway:
    """A figure of eight on the floor: ``amplitude`` sideways (y) and half of it
    forward (x, towards the table) at twice the frequency, starting at rest at the
    origin's velocity peak. ``speed`` (m/s) is the base's largest speed; 0 stands still.

    offset(t) = (A/2 sin 2wt, A sin wt) with w = speed / (sqrt(2) A), so the period is
    about 8.9 s at 5 cm/s with the default 5 cm amplitude.
    """

    speed: float
    amplitude: float = 0.05

    def __post_init__(self):
        for name in ("speed", "amplitude"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise InputError(f"a base sway's {name} is a number, got {value!r}")
        if not np.isfinite(self.speed) or self.speed < 0:
            raise InputError(f"a base speed is a number >= 0 (m/s), got {self.speed!r}")
        if not np.isfinite(self.amplitude) or self.amplitude <= 0:
            raise InputError(f"a base sway's amplitude is a positive length (m), got {self.amplitude!r}")

    @property
    def omega(self) -> float:
        return self.speed / (np.sqrt(2.0) * self.amplitude)

    def offset(self, t: float) -> np.ndarray:
        """The base's (x, y) at time ``t`` (s), in the simulator's fixed frame (m)."""
        w = self.omega
        return np.array([0.5 * self.amplitude * np.sin(2 * w * t), self.amplitude * np.sin(w * t)])

    def velocity(self, t: float) -> np.ndarray:
        w = self.omega
        return np.array([self.amplitude * w * np.cos(2 * w * t), self.amplitude * w * np.cos(w * t)])
