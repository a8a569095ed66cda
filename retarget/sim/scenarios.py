"""How a fall starts: a push at the torso or an intentional fall; a fall detector; what the robot does.

Scenario names follow the paper's fall names, by the direction the robot falls: `push-back` pushes the torso
from the front so the robot falls backwards ("Back" falls), `push-front` pushes from behind, `push-left` and
`push-right` from the side; `intentional` starts the sequence at t = 0 without a push (a goalkeeper dive).

Reactions: `sequence` plays the fall sequence from the moment the detector fires (plus its latency);
`hold` keeps the standing posture (no reaction, the paper's "Head" falls); `limp` switches the servos off at
detection.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import numpy as np

from retarget.errors import RetargetError
from retarget.robots.model import Robot

DIRECTIONS = {"front": (1.0, 0.0), "back": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
REACTIONS = ("sequence", "hold", "limp")


@dataclass(frozen=True)
class Push:
    """A push at the torso: it makes the robot fall towards `direction`. `speed` (m/s) is the whole-body
    speed change it would give a free body (impulse = mass × speed), spread over `duration` (s) from `start`
    (s), applied `height` (m) above the torso link's origin, turned by `angle_deg` about the vertical."""

    direction: str = "back"
    speed: float = 1.0
    duration: float = 0.1
    start: float = 0.2
    height: float = 0.0
    angle_deg: float = 0.0  # the push direction turned about the vertical (counter-clockwise seen from above)

    def force(self, robot: Robot) -> np.ndarray:
        """(3,) world force (N) during the push."""
        dx, dy = DIRECTIONS[self.direction]
        a = np.radians(self.angle_deg)
        d = np.array([dx * np.cos(a) - dy * np.sin(a), dx * np.sin(a) + dy * np.cos(a), 0.0])
        return robot.mass * self.speed / self.duration * d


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


@dataclass(frozen=True)
class Scenario:
    """A fall scenario. Times in s; `after` is how long to simulate after the reaction starts; `max_wait`
    how long to wait for the detector before reporting that the robot did not fall."""

    name: str
    push: Push | None = field(default_factory=Push)
    detector: Detector = field(default_factory=Detector)
    reaction: str = "sequence"
    after: float = 2.5
    max_wait: float = 2.0
    timestep: float = 0.002
    friction: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.reaction not in REACTIONS:
            raise RetargetError(f"unknown reaction {self.reaction!r}", fix=f"use one of {', '.join(REACTIONS)}")
        if not 0 < self.timestep <= 0.002:
            raise RetargetError(f"timestep {self.timestep} s: damage impulses need a timestep of at most 2 ms")
        if self.push is not None and self.push.direction not in DIRECTIONS:
            raise RetargetError(f"unknown push direction {self.push.direction!r}",
                                fix=f"use one of {', '.join(DIRECTIONS)}")

    @property
    def intentional(self) -> bool:
        return self.push is None

    def as_dict(self) -> dict:
        return asdict(self)


SCENARIOS = ("push-front", "push-back", "push-left", "push-right", "intentional")


def scenario(name: str, **overrides) -> Scenario:
    """A named scenario (see module doc) with optional field overrides (e.g. reaction="hold")."""
    push_fields = {k: overrides.pop(k) for k in ("speed", "duration", "start", "height", "angle_deg")
                   if k in overrides}
    if name == "intentional":
        return Scenario(name, push=None, **overrides)
    if not name.startswith("push-") or name[5:] not in DIRECTIONS:
        raise RetargetError(f"unknown scenario {name!r}", fix=f"use one of {', '.join(SCENARIOS)}")
    return Scenario(name, push=replace(Push(direction=name[5:]), **push_fields), **overrides)
