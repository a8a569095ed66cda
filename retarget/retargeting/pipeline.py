"""Human motion → robot fall sequence by whole-body IK, with a quality report.

Targets (world, m): the human keypoints scaled by s = robot pelvis height / human standing pelvis height
(`standing_pelvis_height`),
after turning the clip so the human faces +x at the first frame and putting the pelvis over the origin.
Hands are placed from the scaled shoulder with the arm scaled by robot arm length / human arm length, so a
robot with relatively longer or shorter arms still reaches where the human's hands point. Orientation targets
for pelvis and torso come from the hip and shoulder lines; feet from the ankle→toe line (flat-foot pitch taken
where the foot is on the ground). Time scales by sqrt(L_robot / L_human) (Froude similarity) unless given.

After IK the whole robot is lifted where any shape would be below the floor (the joint targets are not
changed by this; the lift is reported).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from retarget.errors import RetargetError
from retarget.io import provenance
from retarget.mocap.motion import Motion
from retarget.retargeting.ik import BACKENDS, FrameTargets, IKWeights
from retarget.retargeting.quality import TASK_FRAMES, quality_report
from retarget.retargeting.sequence import FallSequence, extract_keyframes
from retarget.retargeting.targets import human_targets
from retarget.robots.geometry import lowest_points, self_collisions
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q

DEFAULT_WEIGHTS = IKWeights()


def retarget(motion: Motion, robot: Robot, first: int = 0, last: int | None = None, *, backend: str = "placo",
             time_scale: float | None = None, weights: IKWeights = DEFAULT_WEIGHTS, iterations: int = 2,
             check_self_collisions: bool = True, progress: Callable[[int], None] | None = None) -> FallSequence:
    """Retarget frames first..last-1 of a human motion onto `robot`; returns the sequence with its quality
    report in `diagnostics`."""
    if backend not in BACKENDS:
        raise RetargetError(f"unknown IK backend {backend!r}", fix=f"use one of {', '.join(BACKENDS)}")
    last = motion.n_frames if last is None else last
    if not 0 <= first < last - 1 < motion.n_frames:
        raise RetargetError(f"frame range {first}..{last} is empty or outside the clip ({motion.n_frames} frames)")
    tg, scaling = human_targets(motion, robot, first, last)
    geo_scale = scaling["robot_pelvis_height_m"] / scaling["human_pelvis_height_m"]
    ts = float(np.sqrt(geo_scale)) if time_scale is None else float(time_scale)
    if not ts > 0:
        raise RetargetError(f"time scale must be positive, got {ts}")
    dt = motion.frame_time * ts
    T = last - first
    ik = BACKENDS[backend](robot, weights)
    ik.reset(tg["pelvis_pos"][0], tg["pelvis_rot"][0], robot.standing)

    def frame(t: int) -> FrameTargets:
        return FrameTargets(**{k: v[t] for k, v in tg.items()})

    for _ in range(30):  # settle onto the first frame (no speed limit before the fall starts)
        ik.solve(frame(0), 1.0, iterations=1)
    base = np.zeros((T, 3))
    quat = np.zeros((T, 4))
    q = np.zeros((T, robot.n))
    t0 = time.perf_counter()
    for t in range(T):
        base[t], quat[t], q[t] = ik.solve(frame(t), dt, iterations)
        if not (np.isfinite(q[t]).all() and np.isfinite(base[t]).all()):
            raise RetargetError(f"the {backend} IK diverged at frame {first + t} (t = {t * dt:.3f} s)",
                                file=motion.source.get("file"),
                                fix="try the other backend (--backend) or check the clip's keypoints there")
        if progress:
            progress(1)
    ik_seconds = time.perf_counter() - t0
    q = np.clip(q, robot.lower, robot.upper)  # remove solver round-off (< 1e-9 rad) at the limits
    model = pinocchio_model(robot)
    qpins = np.array([to_pin_q(robot, model, base[t], quat[t], q[t]) for t in range(T)])
    diag = quality_report(robot, tg, qpins, q, dt)  # the IK's own tracking, before the floor lift
    low = lowest_points(robot, qpins)
    lift = np.maximum(0.0, -low)
    base[:, 2] += lift
    qpins[:, 2] += lift
    diag.update({"floor_lift_max_m": float(lift.max()), "floor_lift_frames": int((lift > 0).sum()),
                 "lowest_point_after_lift_m": float(low.min() + lift[np.argmin(low)]) if T else 0.0,
                 "ik_seconds": ik_seconds, "ik_frames_per_second": T / ik_seconds if ik_seconds > 0 else None})
    if check_self_collisions:
        diag["self_collisions"] = self_collisions(robot, base, quat, q)
    times = np.arange(T) * dt
    prov = provenance({"motion": motion.source.get("file", "")} if motion.source.get("file") else None,
                      backend=backend, time_scale=ts, frames=[int(first), int(last)], iterations=iterations,
                      weights=weights.__dict__, **scaling)
    prov["motion"] = dict(motion.source)
    prov["base_trajectory"] = {"position": base.round(6).tolist(), "quaternion_wxyz": quat.round(6).tolist()}
    seq = FallSequence(robot.name, robot.joint_names, times, q, (), prov, diag)
    return FallSequence(seq.robot, seq.joint_names, seq.times, seq.targets, extract_keyframes(seq), prov, diag)


def sequence_frame_positions(robot: Robot, seq: FallSequence, frames: tuple[str, ...] = TASK_FRAMES) -> np.ndarray:
    """(T, len(frames), 3) world positions (m) of semantic frames along a retargeted sequence, using the base
    trajectory that the retargeting recorded in its provenance."""
    model = pinocchio_model(robot)
    data = model.createData()
    bt = seq.provenance["base_trajectory"]
    base, quat = np.asarray(bt["position"]), np.asarray(bt["quaternion_wxyz"])
    ids = [model.getFrameId(robot.frames[k], pin.FrameType.BODY) for k in frames]
    q = seq.for_robot(robot.joint_names)
    out = np.zeros((len(q), len(ids), 3))
    for t in range(len(q)):
        pin.framesForwardKinematics(model, data, to_pin_q(robot, model, base[t], quat[t], q[t]))
        out[t] = [data.oMf[i].translation for i in ids]
    return out


def retarget_file(path: str | Path, robot: Robot, fall_index: int | None = None) -> FallSequence:
    """A human motion file's fall (the first found, or `fall_index`) retargeted onto the robot with the
    defaults of `retarget seed`."""
    from retarget.mocap.falls import choose_fall, find_falls
    from retarget.mocap.motion import load_motion

    motion = load_motion(path)
    first, last = choose_fall(motion, find_falls(motion), index=fall_index)
    return retarget(motion, robot, first, last)
