"""Human motion: global joint positions in metres, world Z-up, floor at z = 0, plus canonical keypoints.

`load_motion` reads a BVH file (or a tracked-video motion saved by `save_motion`), detects units from the
skeleton's size (override with `units=`), turns a Y-up (or any-axis-up) source Z-up keeping it right-handed,
and puts the floor (lowest foot joint, 5th percentile over the clip) at z = 0. A clip of fewer than `MIN_FRAMES`
frames, or where a body point moves faster than `MAX_BODY_SPEED` (scaled to the skeleton's height) between two
frames (a spike, a swapped marker), is refused naming the frame.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from retarget.errors import RetargetError
from retarget.mocap.bvh import forward_kinematics, read_bvh
from retarget.mocap.skeleton import map_skeleton

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
HUMAN_HEIGHT_M = 1.7  # the size units are judged against
MIN_FRAMES = 2  # a fall is a movement: one pose cannot hold it
MAX_BODY_SPEED = 50.0  # m/s for a 1.7 m body, in proportion for others: a pitcher's hand reaches about 30 m/s
MOTION_FORMAT = "retarget-motion/1"


@dataclass(frozen=True)
class Motion:
    """A human motion. positions (T, J, 3) m; frame_time s; keypoints: canonical name → joint index."""

    names: tuple[str, ...]
    parents: np.ndarray  # (J,), -1 for the root
    frame_time: float
    positions: np.ndarray
    keypoints: Mapping[str, int]
    source: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = self.positions
        if p.ndim != 3 or p.shape[1:] != (len(self.names), 3):
            raise ValueError(f"positions must be (T, {len(self.names)}, 3), got {p.shape}")
        if not np.isfinite(p).all():
            raise ValueError("positions must be finite")
        if not self.frame_time > 0:
            raise ValueError("frame_time must be positive")

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def times(self) -> np.ndarray:
        """(T,) s from the first frame."""
        return np.arange(self.n_frames) * self.frame_time

    def kp(self, name: str) -> np.ndarray:
        """(T, 3) world positions (m) of a keypoint."""
        return self.positions[:, self.keypoints[name]]

    def has(self, name: str) -> bool:
        return name in self.keypoints

    @property
    def leg_length(self) -> float:
        """Mean hip–knee–ankle length (m) over both legs and all frames."""
        total = 0.0
        for s in "lr":
            h, k, a = self.kp(f"{s}_hip"), self.kp(f"{s}_knee"), self.kp(f"{s}_ankle")
            total += float(np.median(np.linalg.norm(h - k, axis=1) + np.linalg.norm(k - a, axis=1)))
        return total / 2

    def slice(self, start: int, stop: int) -> Motion:
        """Frames start..stop-1 as a new Motion (source records the offset)."""
        src = dict(self.source)
        src["first_frame"] = int(src.get("first_frame", 0)) + start
        return Motion(self.names, self.parents, self.frame_time, self.positions[start:stop], self.keypoints, src)


def _path_length(parents: np.ndarray, offsets: np.ndarray, a: int, b: int) -> float:
    """Sum of bone lengths on the tree path between joints a and b (file units)."""
    def chain(j: int) -> list[int]:
        out = [j]
        while parents[j] >= 0:
            j = int(parents[j])
            out.append(j)
        return out
    ca, cb = chain(a), chain(b)
    common = next(j for j in ca if j in cb)
    bones = ca[:ca.index(common)] + cb[:cb.index(common)]
    return float(sum(np.linalg.norm(offsets[j]) for j in bones))


def detect_units(parents: np.ndarray, offsets: np.ndarray, keypoints: Mapping[str, int],
                 file: str | Path | None = None) -> tuple[str, float]:
    """The unit whose reading of the skeleton gives the height closest to a human's; returns (unit, height
    in file units). Height ≈ 1.1 × (hip–ankle + pelvis–head) bone lengths."""
    leg = np.mean([_path_length(parents, offsets, keypoints[f"{s}_hip"], keypoints[f"{s}_ankle"]) for s in "lr"])
    spine = _path_length(parents, offsets, keypoints["pelvis"], keypoints["head"])
    height = 1.1 * (leg + spine)
    if height <= 0:
        raise RetargetError("the skeleton has zero size (its legs and spine have no length)", file=file,
                            where="HIERARCHY", fix="check the OFFSETs")
    unit = min(UNITS, key=lambda u: abs(np.log(height * UNITS[u] / HUMAN_HEIGHT_M)))
    return unit, float(height)


def up_rotation(up: str) -> np.ndarray:
    """(3, 3) right-handed rotation taking the source's up axis ('x','y','z', optionally '-') to +Z."""
    sign = -1.0 if up.startswith("-") else 1.0
    k = "xyz".index(up[-1])
    z = np.zeros(3)
    z[k] = sign
    x = np.zeros(3)
    x[(k + 1) % 3] = 1.0
    return np.array([x, np.cross(z, x), z])


def rest_positions(parents: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(J, 3) joint positions of the skeleton's rest pose (all rotations zero), file units."""
    pos = np.zeros_like(offsets)
    for j, p in enumerate(parents):
        pos[j] = offsets[j] + (pos[p] if p >= 0 else 0.0)
    return pos


def _dominant_axis(v: np.ndarray) -> tuple[str, float]:
    """The signed axis of vector v (3,) and the share of |v| it carries."""
    k = int(np.argmax(np.abs(v)))
    return ("-" if v[k] < 0 else "") + "xyz"[k], float(abs(v[k]) / (np.linalg.norm(v) + 1e-12))


def detect_up(parents: np.ndarray, offsets: np.ndarray, positions: np.ndarray, keypoints: Mapping[str, int]
              ) -> str:
    """The source's up axis (with sign). From the rest pose when it is an upright pose (head above the ankles
    by nearly the full leg + spine length: T-pose-like skeletons such as CMU's); otherwise (LAFAN1's rest pose
    points every bone along +X) the axis along which the head stands above the ankles over the motion."""
    rest = rest_positions(parents, offsets)

    def head_over_feet(p: np.ndarray) -> np.ndarray:
        return p[..., keypoints["head"], :] - 0.5 * (p[..., keypoints["l_ankle"], :] + p[..., keypoints["r_ankle"], :])

    span = np.mean([_path_length(parents, offsets, keypoints[f"{s}_hip"], keypoints[f"{s}_ankle"]) for s in "lr"])
    span += _path_length(parents, offsets, keypoints["pelvis"], keypoints["head"])
    v = head_over_feet(rest)
    axis, share = _dominant_axis(v)
    if np.linalg.norm(v) > 0.8 * span and share > 0.9:
        return axis
    return _dominant_axis(head_over_feet(positions).mean(axis=0))[0]


def floor_height(positions: np.ndarray, keypoints: Mapping[str, int]) -> float:
    """Floor z (m): 5th percentile over frames of the lowest foot joint (ankles and toes)."""
    feet = [keypoints[k] for k in ("l_ankle", "r_ankle", "l_toe", "r_toe") if k in keypoints]
    return float(np.percentile(positions[:, feet, 2].min(axis=1), 5))


def load_motion(path: str | Path, *, units: str = "auto", up: str = "auto", mapping: str | Path | None = None,
                fps: float | None = None) -> Motion:
    """Read a BVH file (or a `.motion.json` made by `save_motion`) into a Motion (m, Z-up, floor at 0)."""
    path = Path(path)
    if path.name.endswith(".motion.json"):
        return read_motion_json(path)
    data = read_bvh(path)
    sk = data.skeleton
    kps = map_skeleton(sk.names, mapping, source=path)
    pos, _ = forward_kinematics(data)
    if units == "auto":
        unit, height = detect_units(sk.parents, sk.offsets, kps, path)
    elif units in UNITS:
        unit, height = units, detect_units(sk.parents, sk.offsets, kps, path)[1]
    else:
        raise RetargetError(f"unknown units {units!r}", where="units", fix=f"use one of auto, {', '.join(UNITS)}")
    up_axis = detect_up(sk.parents, sk.offsets, pos, kps) if up == "auto" else up
    if up_axis not in ("x", "y", "z", "-x", "-y", "-z"):
        raise RetargetError(f"unknown up axis {up!r}", where="up", fix="use auto, x, y, z, -x, -y or -z")
    scale = UNITS[unit]
    pos = np.einsum("ij,tkj->tki", up_rotation(up_axis), pos) * scale
    z0 = floor_height(pos, kps)
    pos[..., 2] -= z0
    frame_time = 1.0 / fps if fps else data.frame_time
    check_plausible(pos, frame_time, sk.names, kps, height * scale, path, data.line_of)
    source = {"file": str(path), "format": "bvh", "units": unit, "scale_m_per_unit": scale, "up_axis": up_axis,
              "floor_offset_m": z0, "skeleton_height_m": height * scale, "file_frame_time_s": data.frame_time,
              "first_frame": 0, "mapping": {k: sk.names[v] for k, v in kps.items()}}
    return Motion(sk.names, sk.parents, frame_time, pos, kps, source)


def save_motion(motion: Motion, path: str | Path) -> None:
    """Write a Motion as JSON (format retarget-motion/1), atomically."""
    from retarget.io import write_json_atomic

    write_json_atomic(path, {
        "format": MOTION_FORMAT, "names": list(motion.names), "parents": motion.parents.tolist(),
        "frame_time": motion.frame_time, "keypoints": dict(motion.keypoints), "source": dict(motion.source),
        "positions": np.round(motion.positions, 9).tolist()})


def read_motion_json(path: Path) -> Motion:
    """Read a Motion written by `save_motion`."""
    from retarget.io import read_json

    d = read_json(path, "motion file")
    if not isinstance(d, dict) or d.get("format") != MOTION_FORMAT:
        raise RetargetError("not a motion file", file=path, fix=f'the format field must be "{MOTION_FORMAT}"')
    try:
        motion = Motion(tuple(d["names"]), np.array(d["parents"]), float(d["frame_time"]),
                        np.array(d["positions"], dtype=float), dict(d["keypoints"]), d.get("source", {}))
    except (KeyError, ValueError, TypeError) as exc:
        raise RetargetError(f"invalid motion file: {exc}", file=path) from None
    check_plausible(motion.positions, motion.frame_time, motion.names, motion.keypoints,
                    float(motion.source.get("skeleton_height_m", HUMAN_HEIGHT_M)), path, lambda k: f"positions[{k}]")
    return motion


def check_plausible(positions: np.ndarray, frame_time: float, names: tuple[str, ...], keypoints: Mapping[str, int],
                    height_m: float, file: Path, where: Callable[[int], str]) -> None:
    """Refuse a clip that cannot be a human fall: fewer than `MIN_FRAMES` frames, or a keypoint moving faster than
    `MAX_BODY_SPEED` × height_m / `HUMAN_HEIGHT_M` between two frames. positions (T, J, 3) m; frame_time s;
    height_m the skeleton's height (m); `where(k)` names frame k's place in the file."""
    if len(positions) < MIN_FRAMES:
        raise RetargetError(f"the clip has {len(positions)} frame(s): a fall needs at least {MIN_FRAMES}", file=file,
                            where=where(0), fix="give a clip of the whole fall")
    kp = sorted(set(keypoints.values()))
    speed = np.linalg.norm(np.diff(positions[:, kp], axis=0), axis=2) / frame_time  # (T - 1, K) m/s
    limit = MAX_BODY_SPEED * height_m / HUMAN_HEIGHT_M
    fast = np.argwhere(speed > limit)
    if len(fast):
        k, j = fast[0]  # the first frame that jumps
        name = next(n for n, i in keypoints.items() if i == kp[j])
        raise RetargetError(f"joint {names[kp[j]]!r} ({name}) moves {speed[k, j] * frame_time:.3g} m in one frame, "
                            f"{speed[k, j]:,.0f} m/s: no point of a {height_m:.2f} m body moves faster than "
                            f"{limit:.0f} m/s, so the data is bad (a spike or a swapped marker)", file=file,
                            where=where(int(k) + 1), fix="repair or delete that frame, or check the Frame Time")
