"""Human motion → robot fall sequence by whole-body IK, with a quality report.

Targets (world, m): the human keypoints scaled by s = robot pelvis height / human standing pelvis height
(`standing_pelvis_height`),
after turning the clip so the human faces +x at the first frame and putting the pelvis over the origin.
Hands are placed from the scaled shoulder with the arm scaled by robot arm length / human arm length, so a
robot with relatively longer or shorter arms still reaches where the human's hands point. Orientation targets
for pelvis and torso come from the hip and shoulder lines; feet from the ankle→toe line (flat-foot pitch taken
where the foot is on the ground). Time scales by sqrt(L_robot / L_human) (Froude similarity, `froude_time_scale`)
unless given: robot time = human time x time scale, so a smaller robot plays the human's fall faster, as it falls.

A found fall is retargeted from its reaction frame (`retarget.mocap.falls.reaction_frame`: where the human's trunk
would fire the robot's fall detector, plus its latency, from the fall's onset; the onset where it would not fire
before the impact) to its end, so the sequence's t = 0 is the human's moment that matches the start of the robot's
reaction in the simulator (detection + latency); the servos' rate limiter takes the robot from its posture there to
the sequence (`retarget.sim.rollout.reaction_controls`). The sequence's provenance "human_fall" gives the part of
the clip used: the fall's onset, impact and end, the reaction frame, the frames and times retargeted.

The floor and the robot's own body are constraints of the IK (`retarget.retargeting.constraints`): no shape goes
below z = 0, none enters another, and limbs reach the floor at a bounded speed; contact with the floor is allowed.
Nothing is corrected afterwards: the quality report gives any residual penetration, the frames on the floor
against the human's, the speeds into the floor and, when checked, self-collisions found by the simulator's model.

Entry points, from the most to the least done for the caller: `retarget_file` (a motion file's fall → sequence),
`retarget_fall` (a loaded motion's fall → `RetargetRun`: the falls found, the frames chosen, the sequence) and
`retarget` (given frames of a motion → sequence).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from retarget.detector import Detector
from retarget.errors import RetargetError, warn
from retarget.io import provenance
from retarget.mocap.falls import DEFAULT_DETECTOR, HumanFall, choose_fall, find_falls, reaction_frame
from retarget.mocap.motion import Motion, load_motion
from retarget.retargeting.constraints import collision_params
from retarget.retargeting.ik import IKWeights, make_backend
from retarget.retargeting.quality import (
    TASK_FRAMES,
    QualityReport,
    describe_held,
    floor_contact,
    held_at_limits,
    human_floor_frames,
    keypoint_errors,
    quality_report,
    task_frame_errors,
)
from retarget.retargeting.targets import human_targets, robot_geometry, standing_pelvis_height
from retarget.robots.geometry import self_collisions, shape_lowest_points
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q
from retarget.sequence import BASE_DECIMALS, BaseTrajectory, FallSequence, extract_keyframes

DEFAULT_WEIGHTS = IKWeights()
TIME_SCALES = (0.1, 10.0)  # robot time / human time; the Froude scale is 0.58 for the NAO, 1.0 for the H1
SETTLE_S = 1.0
"""s: the robot is brought from standing onto the first frame, held for this long at the clip's frame time (speed
limits apply) before the fall starts."""

Progress = Callable[[int, int], None]
"""Called after each retargeted frame with (frames done, frames to do)."""


def froude_time_scale(motion: Motion, robot: Robot) -> float:
    """Robot time / human time by Froude similarity: sqrt(robot pelvis height / human standing pelvis height)."""
    return float(np.sqrt(robot_geometry(robot).pelvis_height / standing_pelvis_height(motion)))


def time_scale_for(motion: Motion, robot: Robot, time_scale: float | None) -> float:
    """The time scale (robot time / human time) given, or the Froude one for None; one outside `TIME_SCALES` is
    refused."""
    ts = froude_time_scale(motion, robot) if time_scale is None else float(time_scale)
    if not TIME_SCALES[0] <= ts <= TIME_SCALES[1]:
        raise RetargetError(f"time scale {ts:g} is outside {TIME_SCALES[0]:g}..{TIME_SCALES[1]:g} (robot time / "
                            "human time)", where="time scale", fix="give --time-scale in that range (or leave it out "
                            "for the Froude time scale)")
    return ts


def retarget(motion: Motion, robot: Robot, first: int = 0, last: int | None = None, *, backend: str = "placo",
             time_scale: float | None = None, weights: IKWeights = DEFAULT_WEIGHTS, iterations: int = 2,
             check_self_collisions: bool = True, progress: Progress | None = None) -> FallSequence:
    """Retarget frames first..last-1 of a human motion onto `robot` with the IK `backend` (see `BACKENDS`);
    returns the sequence with its base trajectory and its quality report (`QualityReport.as_dict`) in
    `diagnostics`."""
    ik = make_backend(backend, robot, weights)
    last = motion.n_frames if last is None else last
    if not 0 <= first < last - 1 < motion.n_frames:
        raise RetargetError(f"frame range {first}..{last} is empty or outside the clip ({motion.n_frames} frames)")
    targets, scaling = human_targets(motion, robot, first, last)
    ts = time_scale_for(motion, robot, time_scale)
    dt = motion.frame_time * ts
    T = last - first
    ik.reset(targets.pelvis_pos[0], targets.pelvis_rot[0], robot.standing)
    for _ in range(math.ceil(SETTLE_S / dt)):
        ik.solve(targets.at(0), dt, iterations)
    p_world_base = np.zeros((T, 3))
    quat_world_base = np.zeros((T, 4))  # w-x-y-z
    q = np.zeros((T, robot.n))
    t0 = time.perf_counter()
    for t in range(T):
        try:
            p_world_base[t], quat_world_base[t], q[t] = ik.solve(targets.at(t), dt, iterations)
        except RuntimeError as exc:  # the QP solver's "infeasible" (hard joint-speed and floor constraints)
            raise RetargetError(f"the {backend} IK found no solution at frame {first + t} (t = {t * dt:.3f} s): "
                                f"{exc}", file=motion.source.get("file"),
                                fix="check the clip's keypoints at that frame, or try the other --backend") from None
        if not (np.isfinite(q[t]).all() and np.isfinite(p_world_base[t]).all()):
            raise RetargetError(f"the {backend} IK diverged at frame {first + t} (t = {t * dt:.3f} s)",
                                file=motion.source.get("file"),
                                fix="try the other backend (--backend) or check the clip's keypoints there")
        if progress:
            progress(t + 1, T)
    ik_seconds = time.perf_counter() - t0
    q = np.clip(q, robot.lower, robot.upper)  # remove solver round-off (< 1e-9 rad) at the limits
    model = pinocchio_model(robot)
    qpins = to_pin_q(robot, model, p_world_base, quat_world_base, q)
    err = task_frame_errors(robot, targets, qpins)
    errors = keypoint_errors(err)
    held = held_at_limits(robot, err, q, dt)
    if held:
        warn(f"the robot stops following the human, held at joint limits: {describe_held(held, dt)} (frames "
             f"counted from {first}; the quality report lists every span)", file=motion.source.get("file"),
             where=f"frames {first + min(h.first for h in held)}-{first + max(h.last for h in held) - 1}",
             fix="the IK's local steps cannot unfold a limb held against its joint limits; retarget a range that "
                 "ends before it (--start/--end) or try the other --backend")
    shape_low = shape_lowest_points(robot, qpins)
    contact = floor_contact(robot, shape_low, human_floor_frames(motion, first, last), dt)
    collisions = self_collisions(robot, p_world_base, quat_world_base, q) if check_self_collisions else None
    report = quality_report(robot, errors, q, dt, shape_low, ik_seconds, collisions, contact,
                            collision_params(robot).max_floor_approach_speed, held)
    prov = provenance({"motion": motion.source.get("file", "")} if motion.source.get("file") else None,
                      backend=backend, time_scale=ts, frames=[int(first), int(last)], iterations=iterations,
                      weights=weights.__dict__, **scaling)
    prov["motion"] = dict(motion.source)
    # rounded as the sequence file keeps it, so that a sequence equals its saved copy
    base = BaseTrajectory(p_world_base.round(BASE_DECIMALS), quat_world_base.round(BASE_DECIMALS))
    seq = FallSequence(robot.name, robot.joint_names, np.arange(T) * dt, q, (), prov, report.as_dict(), base)
    return replace(seq, keyframes=extract_keyframes(seq))


@dataclass(frozen=True)
class RetargetRun:
    """A human clip's fall retargeted: the motion, the human falls found in it, the frames [first, last) of the
    clip retargeted and the robot sequence."""

    motion: Motion
    falls: tuple[HumanFall, ...]
    first: int
    last: int
    sequence: FallSequence

    @property
    def quality(self) -> QualityReport:
        """The sequence's quality report."""
        return QualityReport.from_dict(self.sequence.diagnostics)


def retarget_fall(motion: Motion, robot: Robot, *, fall_index: int | None = None, start: float | None = None,
                  end: float | None = None, backend: str = "placo", time_scale: float | None = None,
                  check_self_collisions: bool = True, progress: Progress | None = None,
                  detector: Detector = DEFAULT_DETECTOR) -> RetargetRun:
    """A human fall of a clip retargeted onto the robot: the fall found at `fall_index` (default the first), from
    its reaction frame for `detector` (module doc) to its end, or the time range `start`..`end` (s) of the clip; the
    other options as for `retarget`. The sequence's provenance "human_fall" gives the part of the clip used."""
    falls = tuple(find_falls(motion))
    first, last = choose_fall(motion, falls, index=fall_index, start=start, end=end)
    fall = None if start is not None or end is not None else falls[fall_index or 0]
    react = None
    if fall is not None:
        react = reaction_frame(motion, fall, time_scale_for(motion, robot, time_scale), detector)
        first = fall.onset if react is None else react
    seq = retarget(motion, robot, first, last, backend=backend, time_scale=time_scale,
                   check_self_collisions=check_self_collisions, progress=progress)
    used = clip_span(motion, first, last, fall, react)
    seq = replace(seq, provenance={**seq.provenance, "human_fall": used})
    return RetargetRun(motion, falls, first, last, seq)


def clip_span(motion: Motion, first: int, last: int, fall: HumanFall | None, react: int | None) -> dict:
    """The part of the clip a sequence was retargeted from, for its provenance: frames [first, last) and their times
    (s, the last frame's included); for a found fall also the fall (onset, impact, end: frames and s), its reaction
    frame (`reaction_frame`, None where the detector would not fire before the impact) and whether the sequence
    starts there (`aligned_to_detector`)."""
    dt = motion.frame_time
    out: dict = {"frames": [int(first), int(last)], "times_s": [round(first * dt, 6), round((last - 1) * dt, 6)]}
    if fall is not None:
        out.update(fall=fall.as_dict(), reaction_frame=react,
                   reaction_s=None if react is None else round(react * dt, 6), aligned_to_detector=react is not None)
    return out


def retarget_file(path: str | Path, robot: Robot, *, fall_index: int | None = None, start: float | None = None,
                  end: float | None = None, backend: str = "placo", time_scale: float | None = None,
                  units: str = "auto", up: str = "auto", mapping: str | Path | None = None,
                  check_self_collisions: bool = True, progress: Progress | None = None) -> FallSequence:
    """The sequence of a human motion file's fall (BVH or .motion.json, read with `units`, `up` and the skeleton
    `mapping` file as by `load_motion`), retarget as by `retarget_fall`."""
    motion = load_motion(path, units=units, up=up, mapping=mapping)
    return retarget_fall(motion, robot, fall_index=fall_index, start=start, end=end, backend=backend,
                         time_scale=time_scale, check_self_collisions=check_self_collisions,
                         progress=progress).sequence


def sequence_frame_poses(robot: Robot, seq: FallSequence, frames: tuple[str, ...] = TASK_FRAMES
                         ) -> tuple[np.ndarray, np.ndarray]:
    """World poses of semantic frames along a retargeted sequence, placed by its base trajectory: positions
    (T, len(frames), 3) m and rotations (T, len(frames), 3, 3) (world from frame)."""
    if seq.base is None:
        raise RetargetError("the sequence has no base trajectory (a designed sequence has none)",
                            fix="use a sequence retargeted from a human motion (retarget seed)")
    model = pinocchio_model(robot)
    data = model.createData()
    ids = [model.getFrameId(robot.frames[k], pin.FrameType.BODY) for k in frames]
    q = seq.for_robot(robot.joint_names)
    pos = np.zeros((len(q), len(ids), 3))
    rot = np.zeros((len(q), len(ids), 3, 3))
    for t, (p_world_base, quat_world_base) in enumerate(zip(seq.base.position, seq.base.quaternion_wxyz)):
        pin.framesForwardKinematics(model, data, to_pin_q(robot, model, p_world_base, quat_world_base, q[t]))
        pos[t] = [data.oMf[i].translation for i in ids]
        rot[t] = [data.oMf[i].rotation for i in ids]
    return pos, rot


def sequence_frame_positions(robot: Robot, seq: FallSequence, frames: tuple[str, ...] = TASK_FRAMES) -> np.ndarray:
    """(T, len(frames), 3) world positions (m) of semantic frames along a retargeted sequence, placed by its base
    trajectory."""
    return sequence_frame_poses(robot, seq, frames)[0]
