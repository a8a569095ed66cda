"""The fall detector on the IMU, shared by the simulator and the fall runtime that runs on the robot: plain Python
(no numpy), so that the same rule runs in the simulator, in the reference runtime and in the generated NAOqi module.

The IMU gives the torso's orientation (a w-x-y-z quaternion, world from torso) and its angular rate (rad/s). The
tilt is the angle between the torso's z axis and the vertical; the tilt direction is where the torso leans towards,
in the torso's own heading: 0 deg front (+x), 90 left (+y), 180 back, -90 right (the names of
`retarget.sim.scenarios.DIRECTIONS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def tilt_deg(quat_wxyz) -> float:
    """Angle (deg) between a body's z axis and the world vertical, for one w-x-y-z quaternion (4,)."""
    _, x, y, _ = (float(v) for v in quat_wxyz)
    zz = min(1.0, max(-1.0, 1.0 - 2.0 * (x * x + y * y)))
    return math.degrees(math.acos(zz))


def tilt_direction_deg(quat_wxyz) -> float:
    """Direction (deg, in (-180, 180]) the body's z axis leans towards, in the body's heading: 0 front, 90 left,
    180 back, -90 right; 0 for an upright body. The heading is the yaw psi of the split R = Rz(psi) S with S a
    rotation about a horizontal axis (psi = 2 atan2(z, w)), so a lean does not turn it."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    up_x, up_y = 2.0 * (x * z + w * y), 2.0 * (y * z - w * x)  # the body's z axis in the world, horizontal part
    if up_x * up_x + up_y * up_y < 1e-18:
        return 0.0
    d = math.degrees(math.atan2(up_y, up_x) - 2.0 * math.atan2(z, w))
    return d - 360.0 * math.ceil((d - 180.0) / 360.0)


@dataclass(frozen=True)
class Detector:
    """Fall detector on the IMU: fires when the torso tilt exceeds `tilt_deg`, or when the tilt exceeds
    `min_tilt_deg` and the angular rate exceeds `rate` (rad/s); the reaction starts `latency` (s) later."""

    tilt_deg: float = 20.0
    min_tilt_deg: float = 5.0
    rate: float = 2.0
    latency: float = 0.02

    def fires(self, tilt_deg: float, rate: float) -> bool:
        return tilt_deg >= self.tilt_deg or (tilt_deg >= self.min_tilt_deg and rate >= self.rate)
