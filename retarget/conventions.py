"""Conventions of the whole package, in one place: quaternion order, roll-pitch-yaw, the geometry of
primitive collision shapes, and the one-row offset between recorded sensors and recorded states."""

from __future__ import annotations

from functools import lru_cache

import numpy as np


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """(..., 4) w-x-y-z → x-y-z-w."""
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """(..., 4) x-y-z-w → w-x-y-z."""
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def shape_top_z(T_world_link: np.ndarray, shape) -> float:
    """Highest world z (m) of a primitive shape on a link at pose `T_world_link` (4, 4)."""
    from scipy.spatial.transform import Rotation

    R = T_world_link[:3, :3] @ Rotation.from_euler("xyz", shape.rpy).as_matrix()
    c = T_world_link[:3, :3] @ np.array(shape.xyz) + T_world_link[:3, 3]
    if shape.kind == "sphere":
        return float(c[2] + shape.size[0])
    if shape.kind == "box":
        return float(c[2] + 0.5 * np.abs(R[2, :]) @ np.array(shape.size))
    r, h = shape.size
    az = abs(R[2, 2])
    return float(c[2] + 0.5 * h * az + r * np.sqrt(max(0.0, 1 - az * az)))


@lru_cache(maxsize=256)
def _rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy).as_matrix()
