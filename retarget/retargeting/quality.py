"""The retargeting quality report: keypoint errors after scaling, joint-limit margins, peak joint speeds against
the limits, the floor (penetration, contact against the human's, speed into it), self-collisions and the IK's
timing.

A sequence file keeps the report as its "diagnostics" JSON object (`QualityReport.as_dict`); read it back with
`QualityReport.from_dict`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from retarget.errors import RetargetError
from retarget.mocap.falls import CONTACT_HEIGHT_BY_KEYPOINT, CONTACT_HEIGHT_M, NON_FOOT
from retarget.mocap.motion import Motion
from retarget.retargeting.constraints import FLOOR_CONTACT_M
from retarget.retargeting.ik import POSITION_FRAMES, FrameTargets
from retarget.robots.geometry import SelfCollision, SelfCollisionCheck, shapes_on_links
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pinocchio_model, robot_height

TASK_FRAMES = POSITION_FRAMES  # the frames whose keypoint error is reported


@dataclass(frozen=True)
class KeypointErrors:
    """Distances (m) between the robot's task frames (`TASK_FRAMES`) and their targets, after the IK: mean and max
    over the frames per time step ((T,) each, rounded to 1e-5 m), the worst and the mean over the whole clip, and
    the worst per task frame."""

    per_frame_mean: tuple[float, ...]
    per_frame_max: tuple[float, ...]
    worst: float
    mean: float
    worst_by_frame: Mapping[str, float]

    @property
    def worst_frame(self) -> str:
        """The task frame with the largest error."""
        return max(self.worst_by_frame, key=self.worst_by_frame.get)


PARTS = ("hands", "feet", "body")
HUMAN_PART_KEYPOINTS = {"hands": ("l_wrist", "r_wrist"), "feet": ("l_ankle", "r_ankle", "l_toe", "r_toe"),
                        "body": tuple(k for k in NON_FOOT if k not in ("l_wrist", "r_wrist"))}
"""The human keypoints of each body part (a part touches the floor where one is within its contact height)."""


@dataclass(frozen=True)
class FloorContact:
    """One body part ("hands", "feet" or "body") and the floor along a clip: frames in which the robot's part
    touches it (a shape within `FLOOR_CONTACT_M` of z = 0), in which the human's does (a keypoint of the part
    within its contact height, as `retarget.mocap.falls` finds impacts), in which both do; and the fastest speed
    (m/s) at which one of the robot's shapes of the part reached the floor (its lowest point's descent over the
    frame that brought it into contact; 0 when none did)."""

    robot_frames: int
    human_frames: int
    both_frames: int
    approach_speed_max: float


HELD_FRACTION = 0.25
"""A task frame farther than this fraction of the robot's height from its target, for at least `HELD_S` s, while
joints sit at their limits, is held there (`held_at_limits`)."""
HELD_S = 1.0
AT_LIMIT_RAD = 1e-3  # a joint this close to a limit is at it
HELD_LIMIT_SHARE = 0.9  # ... through this share of the span's frames


@dataclass(frozen=True)
class HeldSpan:
    """A stretch of frames [first, last) (indices into the sequence) in which task frame `frame` stays far from its
    target (mean distance `error_m` m) with `joints` at one of their limits: the IK cannot bring the posture back
    along its local steps (a limb folded against its joint limits), so the robot stops following the human there."""

    frame: str
    first: int
    last: int
    error_m: float
    joints: tuple[str, ...]

    def describe(self, dt: float) -> str:
        """One line: the frame, its error (m), where and for how long (s), the joints (the first 4)."""
        joints = ", ".join(self.joints[:4]) + (f" and {len(self.joints) - 4} more" if len(self.joints) > 4 else "")
        return (f"{self.frame} {self.error_m:.2f} m from its target for {(self.last - self.first) * dt:.1f} s from "
                f"t = {self.first * dt:.2f} s (frames {self.first}-{self.last - 1}) with {joints} at their limits")


def describe_held(spans: tuple[HeldSpan, ...], dt: float) -> str:
    """The spans held at joint limits in one line: how many, how long in all (frames held in any, s), the longest."""
    held = np.zeros(max(h.last for h in spans), dtype=bool)
    for h in spans:
        held[h.first:h.last] = True
    longest = max(spans, key=lambda h: h.last - h.first)
    return (f"{len(spans)} span{'s' * (len(spans) > 1)}, {held.sum() * dt:.1f} s in all; the longest: "
            f"{longest.describe(dt)}")


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """The [first, last) index ranges of the runs of True in a bool array (T,)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(int), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def held_at_limits(robot: Robot, err: np.ndarray, q: np.ndarray, dt: float) -> tuple[HeldSpan, ...]:
    """The spans (`HeldSpan`) of task-frame errors err (T, len(TASK_FRAMES)) m above `HELD_FRACTION` of the robot's
    height for at least `HELD_S` s with some joint of q (T, n) rad within `AT_LIMIT_RAD` of a limit through
    `HELD_LIMIT_SHARE` of the span; time step dt s."""
    far = err > HELD_FRACTION * robot_height(robot)
    at_limit = np.minimum(q - robot.lower, robot.upper - q) < AT_LIMIT_RAD  # (T, n)
    spans = []
    for k, name in enumerate(TASK_FRAMES):
        for first, last in _runs(far[:, k]):
            held = at_limit[first:last].mean(axis=0) >= HELD_LIMIT_SHARE
            if (last - first) * dt >= HELD_S and held.any():
                spans.append(HeldSpan(name, first, last, float(err[first:last, k].mean()),
                                      tuple(j for j, h in zip(robot.joint_names, held) if h)))
    return tuple(spans)


@dataclass(frozen=True)
class QualityReport:
    """How well a retargeted sequence follows the human and respects the robot.

    frames: T; dt_s: time step (s); keypoint_error: see `KeypointErrors`; joint_limit_violations: (frame, joint)
    samples beyond a limit by more than 1e-9 rad; joint_limit_margin_min_rad: per joint, the smallest distance to a
    limit (rad); peak_speed_over_limit: per joint, peak speed / speed limit; speed_limit_violations: (step, joint)
    samples faster than the limit (1e-6 relative tolerance); floor_penetration_max_m: the deepest shape point
    below z = 0 in the IK's output, before any correction (m, >= 0); floor_penetration_frames: frames with a point
    more than `FLOOR_CONTACT_M` below (None in files from before it was counted); lowest_point_m: the lowest
    shape point of the sequence as saved (m); ik_seconds: the IK's wall time (s), ik_frames_per_second (None when
    too fast to time); self_collisions: overlapping link pairs, None when not checked; self_collision_frames:
    frames with any (None when not checked); floor_contact: per body part (`PARTS`), see `FloorContact` (None in
    older files); max_floor_approach_speed: the IK's limit on the speed into the floor (m/s; None in older
    files); floor_lifted: the robot was lifted after the IK so that no shape was below the floor (files from
    before the floor was a constraint of the IK); held_at_limits: the spans where a task frame was held far from its
    target at joint limits (`held_at_limits`; None in older files)."""

    frames: int
    dt_s: float
    keypoint_error: KeypointErrors
    joint_limit_violations: int
    joint_limit_margin_min_rad: Mapping[str, float]
    peak_speed_over_limit: Mapping[str, float]
    speed_limit_violations: int
    floor_penetration_max_m: float
    floor_penetration_frames: int | None
    lowest_point_m: float
    ik_seconds: float
    ik_frames_per_second: float | None
    self_collisions: tuple[SelfCollision, ...] | None = None
    self_collision_frames: int | None = None
    floor_contact: Mapping[str, FloorContact] | None = None
    max_floor_approach_speed: float | None = None
    floor_lifted: bool = False
    held_at_limits: tuple[HeldSpan, ...] | None = None

    def as_dict(self) -> dict[str, Any]:
        """The report as the "diagnostics" object of a sequence file."""
        e = self.keypoint_error
        out: dict[str, Any] = {
            "frames": self.frames, "dt_s": self.dt_s,
            "keypoint_error_m": {"per_frame_mean": list(e.per_frame_mean), "per_frame_max": list(e.per_frame_max),
                                 "worst": e.worst, "mean": e.mean, "worst_by_frame": dict(e.worst_by_frame)},
            "joint_limit_violations": self.joint_limit_violations,
            "joint_limit_margin_min_rad": dict(self.joint_limit_margin_min_rad),
            "peak_speed_over_limit": dict(self.peak_speed_over_limit),
            "speed_limit_violations": self.speed_limit_violations,
            "floor_penetration_max_m": self.floor_penetration_max_m,
            "floor_penetration_frames": self.floor_penetration_frames, "lowest_point_m": self.lowest_point_m,
            "floor_lifted": self.floor_lifted,
            "ik_seconds": self.ik_seconds, "ik_frames_per_second": self.ik_frames_per_second,
        }
        if self.self_collisions is not None:
            out["self_collisions"] = [{"bodies": list(c.bodies), "frames": c.frames, "first_frame": c.first_frame}
                                      for c in self.self_collisions]
            out["self_collision_frames"] = self.self_collision_frames
        if self.floor_contact is not None:
            out["floor_contact"] = {k: asdict(c) for k, c in self.floor_contact.items()}
            out["max_floor_approach_speed"] = self.max_floor_approach_speed
        if self.held_at_limits is not None:
            out["held_at_limits"] = [{**asdict(h), "joints": list(h.joints)} for h in self.held_at_limits]
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], file: str | Path | None = None) -> QualityReport:
        """The report of a sequence file's "diagnostics" object; a missing or malformed field gets a
        `RetargetError` naming it. Files from before the floor was a constraint of the IK give their lift as the
        penetration before correction."""
        try:
            e, sc, fps = d["keypoint_error_m"], d.get("self_collisions"), d["ik_frames_per_second"]
            lifted = "floor_lift_max_m" in d
            contact, held = d.get("floor_contact"), d.get("held_at_limits")
            frames_deep = None if lifted else d["floor_penetration_frames"]
            return cls(
                frames=int(d["frames"]), dt_s=float(d["dt_s"]),
                keypoint_error=KeypointErrors(tuple(e["per_frame_mean"]), tuple(e["per_frame_max"]),
                                              float(e["worst"]), float(e["mean"]), dict(e["worst_by_frame"])),
                joint_limit_violations=int(d["joint_limit_violations"]),
                joint_limit_margin_min_rad=dict(d["joint_limit_margin_min_rad"]),
                peak_speed_over_limit=dict(d["peak_speed_over_limit"]),
                speed_limit_violations=int(d["speed_limit_violations"]),
                floor_penetration_max_m=float(d["floor_lift_max_m" if lifted else "floor_penetration_max_m"]),
                floor_penetration_frames=None if frames_deep is None else int(frames_deep),
                lowest_point_m=float(d["lowest_point_after_lift_m" if lifted else "lowest_point_m"]),
                ik_seconds=float(d["ik_seconds"]), ik_frames_per_second=None if fps is None else float(fps),
                self_collisions=None if sc is None else tuple(
                    SelfCollision((c["bodies"][0], c["bodies"][1]), int(c["frames"]), int(c["first_frame"]))
                    for c in sc),
                self_collision_frames=None if sc is None or lifted else int(d["self_collision_frames"]),
                floor_contact=None if contact is None else {k: FloorContact(**c) for k, c in contact.items()},
                max_floor_approach_speed=None if contact is None else float(d["max_floor_approach_speed"]),
                floor_lifted=lifted or bool(d["floor_lifted"]),
                held_at_limits=None if held is None else tuple(
                    HeldSpan(str(h["frame"]), int(h["first"]), int(h["last"]), float(h["error_m"]),
                             tuple(str(j) for j in h["joints"])) for h in held))
        except KeyError as exc:
            raise RetargetError(f"the quality report lacks field {exc.args[0]!r}", file=file, where="diagnostics",
                                fix="retarget the fall again (retarget seed) to write a complete report") from None
        except (TypeError, ValueError, IndexError) as exc:
            raise RetargetError(f"invalid quality report: {exc}", file=file, where="diagnostics",
                                fix="retarget the fall again (retarget seed)") from None

    def summary_lines(self) -> list[str]:
        """The report in a few lines of text (mm, rad, × the speed limit, m/s)."""
        e = self.keypoint_error
        speed = self.peak_speed_over_limit
        fastest = max(speed, key=speed.get)
        if self.floor_lifted:
            floor = (f"floor: robot lifted after the IK by up to {self.floor_penetration_max_m * 1000:.1f} mm; "
                     f"lowest point {self.lowest_point_m * 1000:.1f} mm")
        else:
            floor = (f"floor: deepest point {self.floor_penetration_max_m * 1000:.1f} mm below, "
                     f"{self.floor_penetration_frames} frames more than {FLOOR_CONTACT_M * 1000:.0f} mm; "
                     f"lowest point {self.lowest_point_m * 1000:.1f} mm")
        lines = [
            f"keypoint error after scaling: mean {e.mean * 1000:.1f} mm, worst {e.worst * 1000:.1f} mm "
            f"({e.worst_frame})",
            f"joint-limit violations: {self.joint_limit_violations}; smallest margin "
            f"{min(self.joint_limit_margin_min_rad.values()):.4f} rad",
            f"peak joint speed: {speed[fastest]:.2f} × limit ({fastest}); speed-limit violations: "
            f"{self.speed_limit_violations}",
            floor,
        ]
        if self.floor_contact is not None:
            c = self.floor_contact
            lines.append("frames on the floor, robot/human (both): " + ", ".join(
                f"{k} {v.robot_frames}/{v.human_frames} ({v.both_frames})" for k, v in c.items()))
            lines.append("fastest speed into the floor: " + ", ".join(
                f"{k} {v.approach_speed_max:.2f}" for k, v in c.items())
                + f" m/s (limit {self.max_floor_approach_speed:.2f} m/s)")
        pairs = ", ".join(f"{'–'.join(c.bodies)} ({c.frames} frames)" for c in self.self_collisions or ())
        frames = "" if self.self_collision_frames is None else f" in {self.self_collision_frames} frames"
        lines.append("self-collisions: " + (f"{pairs}{frames}" if pairs else "none"))
        if self.held_at_limits:
            lines.append(f"held at joint limits: {describe_held(self.held_at_limits, self.dt_s)}")
        return lines


def task_frame_errors(robot: Robot, targets: FrameTargets, qpins: np.ndarray) -> np.ndarray:
    """(T, len(TASK_FRAMES)) distances (m) of the task frames to their targets, for Pinocchio configurations
    (T, nq) against a clip's targets (T, ...)."""
    model = pinocchio_model(robot)
    data = model.createData()
    ids = [model.getFrameId(robot.frames[k], pin.FrameType.BODY) for k in TASK_FRAMES]
    at = np.zeros((len(qpins), len(TASK_FRAMES), 3))  # (T, frames, 3) the task frames' positions, m
    for t, qp in enumerate(qpins):
        pin.framesForwardKinematics(model, data, qp)
        at[t] = [data.oMf[fid].translation for fid in ids]
    return np.linalg.norm(at - np.stack([targets.position(name) for name in TASK_FRAMES], axis=1), axis=2)


def keypoint_errors(err: np.ndarray) -> KeypointErrors:
    """The keypoint errors of task-frame distances err (T, len(TASK_FRAMES)) m (`task_frame_errors`)."""
    return KeypointErrors(tuple(err.mean(axis=1).round(5).tolist()), tuple(err.max(axis=1).round(5).tolist()),
                          float(err.max()), float(err.mean()),
                          {n: float(err[:, k].max()) for k, n in enumerate(TASK_FRAMES)})


def robot_parts(robot: Robot) -> tuple[str, ...]:
    """The body part (`PARTS`) of each shape (`shapes_on_links` order): "hands" and "feet" are the shapes of the
    link of the hand and foot frames or, where that link has none, of its nearest ancestor with shapes, unless that
    link also carries the pelvis, torso or head frame; the rest is "body"."""
    parent = {j.child: j.parent for j in robot.joints + robot.fixed_joints}
    shapes = shapes_on_links(robot)
    shaped = {s.link for s in shapes}

    def carrier(link: str | None) -> str | None:
        while link is not None and link not in shaped:
            link = parent.get(link)
        return link

    trunk = {carrier(robot.frames[k]) for k in ("pelvis", "torso", "head")}
    part = {carrier(robot.frames[f"{side}_{kind}"]): "hands" if kind == "hand" else "feet"
            for side in ("left", "right") for kind in ("hand", "foot")}
    return tuple("body" if s.link in trunk else part.get(s.link, "body") for s in shapes)


def human_floor_frames(motion: Motion, first: int, last: int) -> dict[str, np.ndarray]:
    """Per body part (`PARTS`), (T,) whether the human touches the floor with it in frames first..last-1."""
    out = {}
    for part, names in HUMAN_PART_KEYPOINTS.items():
        near = [motion.kp(k)[first:last, 2] < CONTACT_HEIGHT_BY_KEYPOINT.get(k, CONTACT_HEIGHT_M)
                for k in names if motion.has(k)]
        out[part] = np.any(near, axis=0) if near else np.zeros(last - first, dtype=bool)
    return out


def floor_contact(robot: Robot, shape_low: np.ndarray, human: Mapping[str, np.ndarray], dt: float
                  ) -> dict[str, FloorContact]:
    """Per body part, the robot's and the human's frames on the floor and the robot's fastest speed into it, from
    the lowest point of each shape (T, S) m and the human's contact frames (`human_floor_frames`)."""
    parts = np.array(robot_parts(robot))
    touching = shape_low <= FLOOR_CONTACT_M  # (T, S)
    arriving = touching[1:] & ~touching[:-1]
    speed = np.where(arriving, (shape_low[:-1] - shape_low[1:]) / dt, 0.0)  # (T - 1, S) m/s
    out = {}
    for part in PARTS:
        mine = parts == part
        robot_on = touching[:, mine].any(axis=1)
        out[part] = FloorContact(int(robot_on.sum()), int(human[part].sum()), int((robot_on & human[part]).sum()),
                                 float(speed[:, mine].max(initial=0.0)))
    return out


def quality_report(robot: Robot, errors: KeypointErrors, q: np.ndarray, dt: float, shape_low: np.ndarray,
                   ik_seconds: float, collisions: SelfCollisionCheck | None, contact: Mapping[str, FloorContact],
                   max_floor_approach_speed: float, held: tuple[HeldSpan, ...] = ()) -> QualityReport:
    """The report of joint trajectories q (T, n) rad at time step dt (s), with the task-frame `errors`, the lowest
    point of each shape (T, S) m, the IK's wall time (s), the self-collision check (None when not done), the floor
    contact per part, the IK's approach-speed limit (m/s) and the spans held at joint limits."""
    margin = np.minimum(q - robot.lower, robot.upper - q)  # (T, n) rad
    speed = np.abs(np.diff(q, axis=0)) / dt if len(q) > 1 else np.zeros((1, robot.n))  # (T - 1, n) rad/s
    ratio = speed.max(axis=0) / robot.speed_limit
    T = len(q)
    lowest = shape_low.min(axis=1)
    return QualityReport(
        frames=T, dt_s=dt, keypoint_error=errors,
        joint_limit_violations=int((margin < -1e-9).sum()),
        joint_limit_margin_min_rad={n: float(margin[:, j].min()) for j, n in enumerate(robot.joint_names)},
        peak_speed_over_limit={n: float(ratio[j]) for j, n in enumerate(robot.joint_names)},
        speed_limit_violations=int((speed > robot.speed_limit * (1 + 1e-6)).sum()),
        floor_penetration_max_m=float(max(0.0, -lowest.min())),
        floor_penetration_frames=int((lowest < -FLOOR_CONTACT_M).sum()), lowest_point_m=float(lowest.min()),
        ik_seconds=ik_seconds, ik_frames_per_second=T / ik_seconds if ik_seconds > 0 else None,
        self_collisions=None if collisions is None else collisions.pairs,
        self_collision_frames=None if collisions is None else collisions.frames,
        floor_contact=dict(contact), max_floor_approach_speed=max_floor_approach_speed, held_at_limits=tuple(held))
