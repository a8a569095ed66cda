"""The retargeting quality report: keypoint errors after scaling, joint-limit margins, peak joint speeds."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import pinocchio_model

TASK_FRAMES = ("pelvis", "head", "left_hand", "right_hand", "left_foot", "right_foot")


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
