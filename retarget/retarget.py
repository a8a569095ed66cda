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
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from retarget.errors import RetargetError
from retarget.ik import BACKENDS, FrameTargets, IKWeights
from retarget.io import provenance
from retarget.kinematics import frame_placements, pinocchio_model, to_pin_q
from retarget.mjmodel import build_spec
from retarget.motion import Motion
from retarget.robot import Robot
from retarget.sequence import FallSequence, extract_keyframes

DEFAULT_WEIGHTS = IKWeights()
TASK_FRAMES = ("pelvis", "head", "left_hand", "right_hand", "left_foot", "right_foot")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _frame_from(left: np.ndarray, right: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations with y along right→left and z as close to `up` as orthogonality allows."""
    y = _unit(left - right)
    x = _unit(np.cross(y, up))
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*np.shape(yaw), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


@dataclass(frozen=True)
class RobotGeometry:
    """Sizes of the robot used for scaling (m), from its zero pose."""

    pelvis_height: float
    arm_length: float


def robot_geometry(robot: Robot) -> RobotGeometry:
    model = pinocchio_model(robot)
    q = to_pin_q(robot, model, np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(robot.n))
    f = robot.frames
    pel, lfoot = frame_placements(model, q, [f["pelvis"], f["left_foot"]])
    parents = {j.child: j for j in robot.joints + robot.fixed_joints}
    torso_links = {f["torso"], f["pelvis"], robot.root_link}
    shoulders = []
    for side in ("left", "right"):
        link, first = f[f"{side}_hand"], None
        while link in parents and link not in torso_links:
            j = parents[link]
            if j.kind == "revolute":
                first = j
            link = j.parent
        if first is None:
            raise RetargetError(f"no joint between the torso and the {side} hand frame", file=robot.urdf_path)
        shoulders.append(first.name)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    sh = data.oMi[model.getJointId(shoulders[0])].translation
    hand = data.oMf[model.getFrameId(f["left_hand"], pin.FrameType.BODY)].translation
    return RobotGeometry(float(pel[2, 3] - lfoot[2, 3]), float(np.linalg.norm(hand - sh)))


def standing_pelvis_height(motion: Motion) -> float:
    """Human pelvis height when standing straight (m): leg length (hip–knee–ankle) plus the ankle's height
    above the floor with the foot down (5th percentile). Taken from the skeleton, so a clip that starts in the
    air or on the ground still scales right."""
    ankle = np.minimum(motion.kp("l_ankle")[:, 2], motion.kp("r_ankle")[:, 2])
    return motion.leg_length + max(0.0, float(np.percentile(ankle, 5)))


def human_targets(motion: Motion, robot: Robot, first: int, last: int) -> tuple[dict[str, np.ndarray], dict]:
    """Robot-scaled world targets (arrays over frames first..last-1) and the scaling used."""
    geo = robot_geometry(robot)
    P = motion.positions
    h_stand = standing_pelvis_height(motion)
    s = geo.pelvis_height / h_stand
    arm_h = float(np.median(np.linalg.norm(motion.kp("l_shoulder") - motion.kp("l_elbow"), axis=1)
                            + np.linalg.norm(motion.kp("l_elbow") - motion.kp("l_wrist"), axis=1)))
    s_arm = geo.arm_length / arm_h
    seg = slice(first, last)
    kp = {k: P[seg, motion.keypoints[k]] for k in motion.keypoints}
    chest = kp.get("chest", kp["pelvis"])
    neck = kp.get("neck", kp["head"])
    if np.median(np.linalg.norm(neck - chest, axis=1)) < 0.05:  # CMU's Neck sits on Spine1
        neck = kp["head"]
    R_pel = _frame_from(kp["l_hip"], kp["r_hip"], chest - kp["pelvis"])
    R_torso = _frame_from(kp["l_shoulder"], kp["r_shoulder"], neck - chest)
    # turn the clip so the human faces +x at its first frame, pelvis over the origin
    yaw0 = np.arctan2(R_pel[0, 1, 0], R_pel[0, 0, 0])
    Rw = _rot_z(-yaw0)
    origin = np.array([kp["pelvis"][0, 0], kp["pelvis"][0, 1], 0.0])

    def place(p: np.ndarray) -> np.ndarray:
        return s * ((p - origin) @ Rw.T)

    out = {"pelvis_pos": place(kp["pelvis"]), "pelvis_rot": Rw @ R_pel, "torso_rot": Rw @ R_torso,
           "head_pos": place(kp["head"])}
    for side, h in (("left", "l"), ("right", "r")):
        out[f"{side}_hand_pos"] = place(kp[f"{h}_shoulder"]) + s_arm * ((kp[f"{h}_wrist"] - kp[f"{h}_shoulder"]) @ Rw.T)
        ankle = kp[f"{h}_ankle"]
        toe = kp.get(f"{h}_toe")
        fwd = (toe - ankle) if toe is not None else R_pel[:, :, 0]
        fwd = fwd @ Rw.T
        yaw = np.arctan2(fwd[:, 1], fwd[:, 0])
        pitch = np.arctan2(-fwd[:, 2], np.linalg.norm(fwd[:, :2], axis=1))
        full_ankle = P[:, motion.keypoints[f"{h}_ankle"]]
        full_fwd = (P[:, motion.keypoints[f"{h}_toe"]] - full_ankle) if toe is not None else None
        on_ground = full_ankle[:, 2] < np.percentile(full_ankle[:, 2], 20) + 0.02
        pitch0 = (float(np.median(np.arctan2(-full_fwd[on_ground, 2], np.linalg.norm(full_fwd[on_ground, :2], axis=1))))
                  if full_fwd is not None else 0.0)
        out[f"{side}_foot_rot"] = _rot_z(yaw) @ Rotation.from_euler("y", (pitch - pitch0)[:, None]).as_matrix()
        # the sole frame sits below the ankle: keep the human ankle's height above the floor, scaled
        out[f"{side}_foot_pos"] = place(ankle) - np.array([0, 0, s * np.percentile(full_ankle[:, 2], 5)])
    scaling = {"scale": s, "arm_scale": s_arm, "human_pelvis_height_m": h_stand,
               "robot_pelvis_height_m": geo.pelvis_height, "human_arm_length_m": arm_h,
               "robot_arm_length_m": geo.arm_length, "heading_rad": float(yaw0)}
    return out, scaling


def _shape_points(robot: Robot) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Per link with shapes: (link, local sample points (K, 3), radius per point (K,)) bounding its shapes."""
    out = []
    for link, (_, shapes) in robot.links.items():
        pts, rad = [], []
        for s in shapes:
            R = Rotation.from_euler("xyz", s.rpy).as_matrix()
            c = np.array(s.xyz)
            if s.kind == "sphere":
                pts.append(c[None]), rad.append([s.size[0]])
            elif s.kind == "box":
                signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
                corners = signs * np.array(s.size) / 2
                pts.append(c + corners @ R.T), rad.append([0.0] * 8)
            else:
                r, h = s.size
                ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
                ring = np.stack([r * np.cos(ang), r * np.sin(ang), np.zeros_like(ang)], axis=1)
                loc = np.concatenate([ring + [0, 0, h / 2], ring - [0, 0, h / 2]])
                pts.append(c + loc @ R.T), rad.append([0.0] * len(loc))
        if pts:
            out.append((link, np.concatenate(pts), np.concatenate(rad)))
    return out


def lowest_points(robot: Robot, qpins: np.ndarray) -> np.ndarray:
    """(T,) lowest world z (m) of all collision shapes for Pinocchio configurations (T, nq)."""
    model = pinocchio_model(robot)
    data = model.createData()
    shapes = _shape_points(robot)
    ids = [model.getFrameId(link, pin.FrameType.BODY) for link, _, _ in shapes]
    out = np.empty(len(qpins))
    for t, q in enumerate(qpins):
        pin.framesForwardKinematics(model, data, q)
        low = np.inf
        for fid, (_, pts, rad) in zip(ids, shapes):
            M = data.oMf[fid]
            z = pts @ M.rotation[2] + M.translation[2] - rad
            low = min(low, float(z.min()))
        out[t] = low
    return out


def _adjacent_pairs(robot: Robot) -> set[tuple[str, str]]:
    """Link pairs joined through links without shapes only (the two halves of a 2- or 3-axis joint):
    their shapes touch by construction, so their overlap is not a self-collision."""
    parent = {j.child: j.parent for j in robot.joints + robot.fixed_joints}
    shaped = {ln for ln, (_, shapes) in robot.links.items() if shapes}
    pairs = set()
    for ln in shaped:
        p = parent.get(ln)
        while p is not None:
            if p in shaped:
                pairs.add(tuple(sorted((ln, p))))
                break
            p = parent.get(p)
    return pairs


def self_collisions(robot: Robot, base_pos: np.ndarray, base_quat: np.ndarray, q: np.ndarray,
                    tolerance: float = 0.005) -> list[dict]:
    """Link pairs (not adjacent) whose shapes overlap by more than `tolerance` (m): frames and first frame."""
    spec = build_spec(robot)
    for g in spec.geoms:
        g.contype = g.conaffinity = 0 if g.name == "floor" else 1
    model = spec.compile()
    data = mujoco.MjData(model)
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in robot.joint_names]
    adjacent = _adjacent_pairs(robot)
    hits: dict[tuple[str, str], set[int]] = {}
    for t in range(len(q)):
        data.qpos[:3], data.qpos[3:7] = base_pos[t], base_quat[t]
        data.qpos[qadr] = q[t]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        for c in data.contact[: data.ncon]:
            if c.dist < -tolerance:
                pair = tuple(sorted((model.body(model.geom_bodyid[c.geom1]).name,
                                     model.body(model.geom_bodyid[c.geom2]).name)))
                if pair not in adjacent:
                    hits.setdefault(pair, set()).add(t)
    return [{"bodies": list(k), "frames": len(v), "first_frame": min(v)} for k, v in sorted(hits.items())]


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


def quality_report(robot: Robot, tg: dict[str, np.ndarray], qpins: np.ndarray, q: np.ndarray,
                   dt: float) -> dict:
    """Keypoint errors after scaling, joint-limit margins, peak joint speeds against the limits."""
    model = pinocchio_model(robot)
    data = model.createData()
    links = [robot.frames[k] for k in TASK_FRAMES]
    ids = [model.getFrameId(ln, pin.FrameType.BODY) for ln in links]
    err = np.zeros((len(q), len(TASK_FRAMES)))
    for t, qp in enumerate(qpins):
        pin.framesForwardKinematics(model, data, qp)
        for k, (name, fid) in enumerate(zip(TASK_FRAMES, ids)):
            err[t, k] = np.linalg.norm(data.oMf[fid].translation - tg[f"{name}_pos"][t])
    margin = np.minimum(q - robot.lower, robot.upper - q)  # (T, n)
    speed = np.abs(np.diff(q, axis=0)) / dt if len(q) > 1 else np.zeros((1, robot.n))
    ratio = speed.max(axis=0) / robot.speed_limit
    return {
        "frames": len(q), "dt_s": dt,
        "keypoint_error_m": {"per_frame_mean": err.mean(axis=1).round(5).tolist(),
                             "per_frame_max": err.max(axis=1).round(5).tolist(),
                             "worst": float(err.max()), "mean": float(err.mean()),
                             "worst_by_frame": {n: float(err[:, k].max()) for k, n in enumerate(TASK_FRAMES)}},
        "joint_limit_violations": int((margin < -1e-9).sum()),
        "joint_limit_margin_min_rad": {n: float(margin[:, j].min()) for j, n in enumerate(robot.joint_names)},
        "peak_speed_over_limit": {n: float(ratio[j]) for j, n in enumerate(robot.joint_names)},
        "speed_limit_violations": int((speed > robot.speed_limit * (1 + 1e-6)).sum()),
    }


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
    from retarget.falls import choose_fall, find_falls
    from retarget.motion import load_motion

    motion = load_motion(path)
    first, last = choose_fall(motion, find_falls(motion), index=fall_index)
    return retarget(motion, robot, first, last)
