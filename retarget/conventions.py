"""Conventions of the whole package, in one place.

- Quaternions are w-x-y-z everywhere (MuJoCo's order); scipy and Pinocchio use x-y-z-w: convert only here.
- Roll-pitch-yaw (URDF `rpy`) is the fixed-axis x-y-z sequence: R = Rz(yaw) Ry(pitch) Rx(roll).
- Collision shapes are URDF shapes: box (size x, y, z m), sphere (radius m), cylinder and capsule (radius, length m,
  along the shape's z axis; a capsule's length is its cylinder's, between the centres of its end hemispheres), and
  mesh, collided as its convex hull (`Shape.hull`, vertices in the shape's frame); their extent along the world
  vertical is computed here for every consumer.
- Recorded simulation rows (`retarget.sim.result.SimResult`): row k holds the state after step k and the sensors
  computed at the start of step k, i.e. at the state of row k - 1 (as `mujoco.rollout` records them). The state
  row that a sensor row describes is `state_row(k)`.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

SHAPE_KINDS = ("box", "sphere", "cylinder", "capsule", "mesh")


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """(..., 4) w-x-y-z → x-y-z-w."""
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """(..., 4) x-y-z-w → w-x-y-z."""
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def quat_wxyz(rot: Rotation) -> np.ndarray:
    """(4,) or (N, 4) w-x-y-z quaternion of a scipy rotation."""
    return quat_xyzw_to_wxyz(rot.as_quat())


def rotation_from_wxyz(q: np.ndarray) -> Rotation:
    """The scipy rotation of (4,) or (N, 4) w-x-y-z quaternions."""
    return Rotation.from_quat(quat_wxyz_to_xyzw(np.asarray(q, dtype=float)))


@lru_cache(maxsize=256)
def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """(3, 3) rotation of a URDF roll-pitch-yaw (rad). Cached: treat the result as read-only."""
    return Rotation.from_euler("xyz", rpy).as_matrix()


def rpy_quat_wxyz(rpy: tuple[float, float, float]) -> np.ndarray:
    """(4,) w-x-y-z quaternion of a URDF roll-pitch-yaw (rad)."""
    return quat_wxyz(Rotation.from_euler("xyz", rpy))


def z_to_axis_quat_wxyz(axis: np.ndarray) -> np.ndarray:
    """(4,) w-x-y-z quaternion that turns +z onto `axis` (3,)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    rot, _ = Rotation.align_vectors([axis], [[0.0, 0.0, 1.0]])
    return quat_wxyz(rot)


def up_row(quat_wxyz: np.ndarray) -> np.ndarray:
    """(T, 3) the z row of the rotation matrices of (T, 4) w-x-y-z quaternions: the world-vertical component of
    each body axis."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=float).T
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)


def shape_vertical_extent(shape, up_shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T,) lowest and (T,) highest offsets (m) along the world vertical of a shape's points from the shape's origin,
    for world rotations of the shape whose z rows are `up_shape` (T, 3) (the vertical in the shape's frame)."""
    up_shape = np.atleast_2d(up_shape)
    if shape.kind == "mesh":
        heights = up_shape @ shape.hull.T  # (T, K)
        return heights.min(axis=1), heights.max(axis=1)
    if shape.kind == "sphere":
        half = np.full(len(up_shape), shape.size[0])
    elif shape.kind == "box":
        half = 0.5 * np.abs(up_shape) @ np.asarray(shape.size)
    elif shape.kind in ("cylinder", "capsule"):
        r, h = shape.size
        az = np.abs(up_shape[:, 2])
        rim = r if shape.kind == "capsule" else r * np.sqrt(np.maximum(0.0, 1.0 - az * az))
        half = 0.5 * h * az + rim
    else:
        raise ValueError(f"unknown shape kind {shape.kind!r}: expected one of {SHAPE_KINDS}")
    return -half, half


def shape_top_z(T_world_link: np.ndarray, shape) -> float:
    """Highest world z (m) of a shape on a link at pose `T_world_link` (4, 4)."""
    R = T_world_link[:3, :3] @ rpy_matrix(shape.rpy)
    c = T_world_link[:3, :3] @ np.array(shape.xyz) + T_world_link[:3, 3]
    return float(c[2] + shape_vertical_extent(shape, R[2])[1][0])


def shape_lowest_z(shape, link_pos: np.ndarray, link_quat_wxyz: np.ndarray) -> np.ndarray:
    """(T,) lowest world z (m) of a shape on a link at positions (T, 3) and orientations (T, 4)."""
    up = up_row(link_quat_wxyz)
    origin_z = np.asarray(link_pos)[:, 2] + up @ np.asarray(shape.xyz)
    return origin_z + shape_vertical_extent(shape, up @ rpy_matrix(shape.rpy))[0]


def state_row(sensor_rows: np.ndarray) -> np.ndarray:
    """The recorded state rows whose instant the sensor rows describe (row k - 1; the initial state before row 0
    is not recorded, so row 0 maps to itself)."""
    return np.maximum(np.asarray(sensor_rows, dtype=int) - 1, 0)


# --- retargeting ---


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """(4,) or (N, 4) w-x-y-z quaternion of a rotation matrix (3, 3) or (N, 3, 3)."""
    return quat_wxyz(Rotation.from_matrix(R))
