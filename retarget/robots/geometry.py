"""Robot geometry checks shared by the retargeter and the simulator: the lowest point of the collision shapes
over a trajectory, and self-collisions (pairs of shapes overlapping)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from retarget.conventions import rpy_matrix
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import build_spec
from retarget.robots.pinocchio_model import pinocchio_model


def _shape_points(robot: Robot) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Per link with shapes: (link, local sample points (K, 3), radius per point (K,)) bounding its shapes."""
    out = []
    for link, (_, shapes) in robot.links.items():
        pts, rad = [], []
        for s in shapes:
            R = rpy_matrix(s.rpy)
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


@dataclass(frozen=True)
class SelfCollision:
    """Two links (not adjacent) whose shapes overlap along a trajectory: link names in sorted order, the number of
    frames where they do, and the first such frame (index into the trajectory)."""

    bodies: tuple[str, str]
    frames: int
    first_frame: int


def self_collisions(robot: Robot, base_pos: np.ndarray, base_quat: np.ndarray, q: np.ndarray,
                    tolerance: float = 0.005) -> list[SelfCollision]:
    """Link pairs (not adjacent) whose shapes overlap by more than `tolerance` (m) along a trajectory of base
    positions (T, 3) m, base quaternions w-x-y-z (T, 4) and joints (T, n) rad, in sorted order of the pairs."""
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
    return [SelfCollision(k, len(v), min(v)) for k, v in sorted(hits.items())]
