"""The reference fall runtime: what runs on the robot, fed IMU samples at the control rate. No simulator, IK or
robot model: numpy and the library's own data only (a test imports it alone).

Each `FallRuntime.step(t, quat_wxyz, gyro)` takes one IMU sample (the torso's orientation, world from torso, w-x-y-z,
and its angular rate, rad/s) at time t (s). Until the detector (`retarget.detector.Detector`) fires, it returns None
(the robot's own controller keeps running). When it fires, the runtime measures the tilt direction, picks the
library's fall for it (`FallLibrary.pick`) and, from `latency` s later, returns that fall's joint targets (rad) and
stiffness scale (0-1, times the robot's fall gains) at each step, in the library's joint order, holding the last
keyframe once the sequence ends; a library with `blend` interpolates instead between the two falls around the
direction (`FallLibrary.neighbours`), each at its own time since the start. After the pick it plays open-loop:
later IMU samples change nothing.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from retarget.detector import tilt_deg, tilt_direction_deg
from retarget.library.library import FallLibrary, LibraryFall


@dataclass(frozen=True)
class Command:
    """One control step's command: the fall being played, the joint targets (n,) rad and stiffness scales (n,)."""

    fall: str
    targets: np.ndarray
    stiffness: np.ndarray


class _Timeline:
    """A fall's targets and per-joint stiffness at its keyframe times, interpolated linearly, held at the ends."""

    def __init__(self, fall: LibraryFall, joint_names: tuple[str, ...]) -> None:
        seq = fall.sequence
        self.times = seq.times.tolist()
        self.targets = seq.for_robot(joint_names)
        self.stiffness = (seq.stiffness.per_joint(joint_names, seq.times, seq.times) if seq.stiffness is not None
                          else np.ones_like(self.targets))

    def at(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """Targets (n,) rad and stiffness (n,) u s after the start."""
        k = bisect.bisect_right(self.times, u) - 1
        if k < 0:
            return self.targets[0].copy(), self.stiffness[0].copy()
        if k >= len(self.times) - 1:
            return self.targets[-1].copy(), self.stiffness[-1].copy()
        w = (u - self.times[k]) / (self.times[k + 1] - self.times[k])
        return (self.targets[k] + w * (self.targets[k + 1] - self.targets[k]),
                self.stiffness[k] + w * (self.stiffness[k + 1] - self.stiffness[k]))


class FallRuntime:
    """The detector, the pick and the playback of one fall (see module doc); one instance per fall."""

    def __init__(self, library: FallLibrary) -> None:
        self.library = library
        self._timelines = {f.name: _Timeline(f, library.joint_names) for f in library.falls}
        self.detected_at: float | None = None  # s
        self.direction_deg: float | None = None  # the tilt direction measured at detection
        self.fall: LibraryFall | None = None  # the fall picked (with `blend`: the nearer of the two)
        self._mix: tuple[str, str, float] | None = None  # with `blend`: falls A, B and B's weight

    @property
    def playing(self) -> tuple[str, ...]:
        """The names of the falls it plays: none before a fall, the picked one, or with `blend` the two it mixes."""
        if self.fall is None:
            return ()
        return self._mix[:2] if self._mix is not None else (self.fall.name,)

    @property
    def start(self) -> float | None:
        """When the picked fall starts (s): detection plus the detector's latency."""
        return None if self.detected_at is None else self.detected_at + self.library.detector.latency

    def step(self, t: float, quat_wxyz, gyro) -> Command | None:
        """The command for IMU sample (quat_wxyz (4,), gyro (3,) rad/s) at t (s), or None before the fall starts."""
        if self.detected_at is None:
            gx, gy, gz = (float(v) for v in gyro)
            if not self.library.detector.fires(tilt_deg(quat_wxyz), math.sqrt(gx * gx + gy * gy + gz * gz)):
                return None
            self.detected_at, self.direction_deg = float(t), tilt_direction_deg(quat_wxyz)
            self.fall = self.library.pick(self.direction_deg)
            if self.library.blend:
                a, b, w = self.library.neighbours(self.direction_deg)
                self._mix, self.fall = (a.name, b.name, w), (b if w > 0.5 else a)
        if t < self.start - 1e-12:
            return None
        if self._mix is not None:
            a, b, w = self._mix
            (qa, sa), (qb, sb) = self._timelines[a].at(t - self.start), self._timelines[b].at(t - self.start)
            return Command(self.fall.name, (1.0 - w) * qa + w * qb, (1.0 - w) * sa + w * sb)
        targets, stiffness = self._timelines[self.fall.name].at(t - self.start)
        return Command(self.fall.name, targets, stiffness)
