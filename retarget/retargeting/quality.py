"""The retargeting quality report: keypoint errors after scaling, joint-limit margins, peak joint speeds against
the limits, the floor lift, self-collisions and the IK's timing.

A sequence file keeps the report as its "diagnostics" JSON object (`QualityReport.as_dict`); read it back with
`QualityReport.from_dict`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from retarget.errors import RetargetError
from retarget.retargeting.ik import FrameTargets
from retarget.robots.geometry import SelfCollision
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pinocchio_model

TASK_FRAMES = ("pelvis", "head", "left_hand", "right_hand", "left_foot", "right_foot")


@dataclass(frozen=True)
class KeypointErrors:
    """Distances (m) between the robot's task frames (`TASK_FRAMES`) and their targets, after the IK and before
    the floor lift: mean and max over the frames per time step ((T,) each, rounded to 1e-5 m), the worst and the
    mean over the whole clip, and the worst per task frame."""

    per_frame_mean: tuple[float, ...]
    per_frame_max: tuple[float, ...]
    worst: float
    mean: float
    worst_by_frame: Mapping[str, float]

    @property
    def worst_frame(self) -> str:
        """The task frame with the largest error."""
        return max(self.worst_by_frame, key=self.worst_by_frame.get)


@dataclass(frozen=True)
class QualityReport:
    """How well a retargeted sequence follows the human and respects the robot.

    frames: T; dt_s: time step (s); keypoint_error: see `KeypointErrors`; joint_limit_violations: (frame, joint)
    samples beyond a limit by more than 1e-9 rad; joint_limit_margin_min_rad: per joint, the smallest distance to a
    limit (rad); peak_speed_over_limit: per joint, peak speed / speed limit; speed_limit_violations: (step, joint)
    samples faster than the limit (1e-6 relative tolerance); floor_lift_max_m, floor_lift_frames: how far and in how
    many frames the robot was lifted so no shape is below the floor; lowest_point_after_lift_m: the lowest shape
    point after the lift (m); ik_seconds: the IK's wall time (s), ik_frames_per_second (None when too fast to
    time); self_collisions: overlapping link pairs, None when not checked."""

    frames: int
    dt_s: float
    keypoint_error: KeypointErrors
    joint_limit_violations: int
    joint_limit_margin_min_rad: Mapping[str, float]
    peak_speed_over_limit: Mapping[str, float]
    speed_limit_violations: int
    floor_lift_max_m: float
    floor_lift_frames: int
    lowest_point_after_lift_m: float
    ik_seconds: float
    ik_frames_per_second: float | None
    self_collisions: tuple[SelfCollision, ...] | None = None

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
            "floor_lift_max_m": self.floor_lift_max_m, "floor_lift_frames": self.floor_lift_frames,
            "lowest_point_after_lift_m": self.lowest_point_after_lift_m,
            "ik_seconds": self.ik_seconds, "ik_frames_per_second": self.ik_frames_per_second,
        }
        if self.self_collisions is not None:
            out["self_collisions"] = [{"bodies": list(c.bodies), "frames": c.frames, "first_frame": c.first_frame}
                                      for c in self.self_collisions]
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], file: str | Path | None = None) -> QualityReport:
        """The report of a sequence file's "diagnostics" object; a missing or malformed field gets a
        `RetargetError` naming it."""
        try:
            e, sc, fps = d["keypoint_error_m"], d.get("self_collisions"), d["ik_frames_per_second"]
            return cls(
                frames=int(d["frames"]), dt_s=float(d["dt_s"]),
                keypoint_error=KeypointErrors(tuple(e["per_frame_mean"]), tuple(e["per_frame_max"]),
                                              float(e["worst"]), float(e["mean"]), dict(e["worst_by_frame"])),
                joint_limit_violations=int(d["joint_limit_violations"]),
                joint_limit_margin_min_rad=dict(d["joint_limit_margin_min_rad"]),
                peak_speed_over_limit=dict(d["peak_speed_over_limit"]),
                speed_limit_violations=int(d["speed_limit_violations"]),
                floor_lift_max_m=float(d["floor_lift_max_m"]), floor_lift_frames=int(d["floor_lift_frames"]),
                lowest_point_after_lift_m=float(d["lowest_point_after_lift_m"]), ik_seconds=float(d["ik_seconds"]),
                ik_frames_per_second=None if fps is None else float(fps),
                self_collisions=None if sc is None else tuple(
                    SelfCollision((c["bodies"][0], c["bodies"][1]), int(c["frames"]), int(c["first_frame"]))
                    for c in sc))
        except KeyError as exc:
            raise RetargetError(f"the quality report lacks field {exc.args[0]!r}", file=file, where="diagnostics",
                                fix="retarget the fall again (retarget seed) to write a complete report") from None
        except (TypeError, ValueError, IndexError) as exc:
            raise RetargetError(f"invalid quality report: {exc}", file=file, where="diagnostics",
                                fix="retarget the fall again (retarget seed)") from None

    def summary_lines(self) -> list[str]:
        """The report in a few lines of text (mm, rad, × the speed limit)."""
        e = self.keypoint_error
        speed = self.peak_speed_over_limit
        fastest = max(speed, key=speed.get)
        return [
            f"keypoint error after scaling: mean {e.mean * 1000:.1f} mm, worst {e.worst * 1000:.1f} mm "
            f"({e.worst_frame})",
            f"joint-limit violations: {self.joint_limit_violations}; smallest margin "
            f"{min(self.joint_limit_margin_min_rad.values()):.4f} rad",
            f"peak joint speed: {speed[fastest]:.2f} × limit ({fastest}); speed-limit violations: "
            f"{self.speed_limit_violations}",
            f"floor: robot lifted by up to {self.floor_lift_max_m * 1000:.1f} mm in {self.floor_lift_frames} "
            f"frames; lowest point {self.lowest_point_after_lift_m * 1000:.1f} mm",
            "self-collisions: " + (", ".join(f"{'–'.join(c.bodies)} ({c.frames} frames)"
                                             for c in self.self_collisions or ()) or "none"),
        ]


def keypoint_errors(robot: Robot, targets: FrameTargets, qpins: np.ndarray) -> KeypointErrors:
    """Task-frame errors of Pinocchio configurations (T, nq) against a clip's targets (T, ...)."""
    model = pinocchio_model(robot)
    data = model.createData()
    ids = [model.getFrameId(robot.frames[k], pin.FrameType.BODY) for k in TASK_FRAMES]
    err = np.zeros((len(qpins), len(TASK_FRAMES)))  # (T, frames) m
    for t, qp in enumerate(qpins):
        pin.framesForwardKinematics(model, data, qp)
        for k, (name, fid) in enumerate(zip(TASK_FRAMES, ids)):
            err[t, k] = np.linalg.norm(data.oMf[fid].translation - targets.position(name)[t])
    return KeypointErrors(tuple(err.mean(axis=1).round(5).tolist()), tuple(err.max(axis=1).round(5).tolist()),
                          float(err.max()), float(err.mean()),
                          {n: float(err[:, k].max()) for k, n in enumerate(TASK_FRAMES)})


def quality_report(robot: Robot, errors: KeypointErrors, q: np.ndarray, dt: float, lift: np.ndarray,
                   lowest: np.ndarray, ik_seconds: float,
                   self_collisions: list[SelfCollision] | None) -> QualityReport:
    """The report of joint trajectories q (T, n) rad at time step dt (s), with the task-frame `errors`, the floor
    lift (T,) m and the lowest shape point (T,) m before it, the IK's wall time (s) and the self-collisions (None
    when not checked)."""
    margin = np.minimum(q - robot.lower, robot.upper - q)  # (T, n) rad
    speed = np.abs(np.diff(q, axis=0)) / dt if len(q) > 1 else np.zeros((1, robot.n))  # (T - 1, n) rad/s
    ratio = speed.max(axis=0) / robot.speed_limit
    T = len(q)
    return QualityReport(
        frames=T, dt_s=dt, keypoint_error=errors,
        joint_limit_violations=int((margin < -1e-9).sum()),
        joint_limit_margin_min_rad={n: float(margin[:, j].min()) for j, n in enumerate(robot.joint_names)},
        peak_speed_over_limit={n: float(ratio[j]) for j, n in enumerate(robot.joint_names)},
        speed_limit_violations=int((speed > robot.speed_limit * (1 + 1e-6)).sum()),
        floor_lift_max_m=float(lift.max()), floor_lift_frames=int((lift > 0).sum()),
        lowest_point_after_lift_m=float(lowest.min() + lift[np.argmin(lowest)]),
        ik_seconds=ik_seconds, ik_frames_per_second=T / ik_seconds if ik_seconds > 0 else None,
        self_collisions=None if self_collisions is None else tuple(self_collisions))
