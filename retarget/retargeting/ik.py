"""Whole-body IK on the robot's Pinocchio model: the interface every backend implements, its inputs, and the
registry of backends.

A backend solves one frame at a time, warm-started from the previous frame, with the same tasks and weights:
frame tasks (position + orientation) for pelvis, torso and feet, position tasks for hands and head, a weak posture
task towards the standing posture, a floor-contact task for the groups the human touches the floor with
(`retarget.retargeting.contacts`); joint limits as hard constraints, joint speed limits over the frame's duration,
coupled joints (the NAO's HipYawPitch) as a hard equality, and the floor and self-collisions as hard inequalities
(`retarget.retargeting.constraints`).

All poses are in the world frame (z up, floor at z = 0): positions in m, rotations as (3, 3) matrices R_world_frame,
quaternions w-x-y-z. Joint angles are in `Robot.joint_names` order, rad.

Adding a backend: one module defining a class with the `IKBackend` interface and a constructor
``(robot: Robot, weights: IKWeights | None)``, and one line in `BACKENDS` naming it.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Protocol

from retarget.errors import RetargetError

if TYPE_CHECKING:  # kept out at run time: the CLI imports this module to list the backends
    import numpy as np

    from retarget.robots.model import Robot

BACKENDS: dict[str, str] = {
    "placo": "retarget.retargeting.placo_backend:PlacoIK",
    "pink": "retarget.retargeting.pink_backend:PinkIK",
}
"""IK backend name → ``module:class`` implementing `IKBackend` (imported when first used)."""


@dataclass(frozen=True)
class IKWeights:
    """Task costs in pink's sense: the QP minimises sum ||cost * error||^2 (positions in m, orientations in
    rad, posture in rad). PlaCo weighs squared errors directly, so it is given cost^2.

    The hands and the head (where a fall's contacts and its valuable part are) weigh about as much as the pelvis and
    the feet; the feet's orientation weighs little (a human foot lying on the floor points where a robot's ankle
    often cannot follow: 30-80 deg mean error in the falls measured, whatever its weight); the posture task keeps
    the redundant joints near standing, so that both backends find the same posture. Chosen on five LAFAN1 clips on
    NAO and H1 (benchmarks/bench_retarget_floor.py): against hands 3, head 1, feet 1, posture 0.05, the mean
    keypoint error is lower on all ten runs (by 7-56 %), and PlaCo and pink are within 2.0 % of the robot's height
    of each other on the first fall of every test clip (2.9 % before). Stronger hands and head with the weaker
    posture task made the problem ill-posed on the NAO: the backends then parted by 4.2 % (legs bent one way in one,
    straight in the other)."""

    pelvis_position: float = 10.0
    pelvis_orientation: float = 3.0
    torso_orientation: float = 3.0
    foot_position: float = 10.0
    foot_orientation: float = 0.4
    hand_position: float = 15.0
    head_position: float = 8.0
    posture: float = 0.2
    floor_contact: float = 5.0  # pulls a group's lowest point to the floor where the human's touches it (m)


POSITION_FRAMES = ("pelvis", "head", "left_hand", "right_hand", "left_foot", "right_foot")
"""The task frames with a position target (`FrameTargets.position`)."""


@dataclass(frozen=True)
class FrameTargets:
    """World targets of the task frames: positions p_world_frame (m) and rotations R_world_frame, either for one
    frame (positions (3,), rotations (3, 3)) or along a clip (positions (T, 3), rotations (T, 3, 3)); and which
    contact groups (`retarget.retargeting.contacts.GROUPS`) the human touches the floor with ((G,) or (T, G)
    bool)."""

    pelvis_pos: np.ndarray
    pelvis_rot: np.ndarray
    torso_rot: np.ndarray
    head_pos: np.ndarray
    left_hand_pos: np.ndarray
    right_hand_pos: np.ndarray
    left_foot_pos: np.ndarray
    left_foot_rot: np.ndarray
    right_foot_pos: np.ndarray
    right_foot_rot: np.ndarray
    touching: np.ndarray

    def at(self, t: int) -> FrameTargets:
        """The targets of frame t of a clip's targets."""
        return FrameTargets(**{f.name: getattr(self, f.name)[t] for f in fields(self)})

    def position(self, frame: str) -> np.ndarray:
        """Position target (3,) or (T, 3) m of a task frame with a position target (`POSITION_FRAMES`)."""
        return getattr(self, f"{frame}_pos")


class IKBackend(Protocol):
    """One whole-body IK solver on one robot, stateful: each `solve` starts from the previous configuration."""

    name: str

    def reset(self, p_world_base: np.ndarray, R_world_base: np.ndarray, q: np.ndarray) -> None:
        """Start from a configuration: base position (3,) m, base rotation (3, 3), joints (n,) rad."""

    def solve(self, targets: FrameTargets, dt: float, iterations: int = 2) -> tuple[np.ndarray, np.ndarray,
                                                                                     np.ndarray]:
        """Track one frame's targets over `dt` s (joint speed limits apply over dt) in `iterations` steps; returns
        the base position (3,) m, base quaternion w-x-y-z (4,) and joints (n,) rad."""


def make_backend(name: str, robot: Robot, weights: IKWeights | None = None) -> IKBackend:
    """The IK backend registered as `name` in `BACKENDS`, built for `robot` with task `weights`."""
    if name not in BACKENDS:
        raise RetargetError(f"unknown IK backend {name!r}", fix=f"use one of {', '.join(BACKENDS)}")
    module, cls = BACKENDS[name].split(":")
    return getattr(importlib.import_module(module), cls)(robot, weights)
