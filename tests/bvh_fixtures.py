"""Synthetic BVH files with known answers, written by the tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")


def elementary(axis: str, deg: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation about one axis (written out, independent of the reader's scipy use)."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[:, i, i] = 1
    R[:, j, j], R[:, j, k], R[:, k, j], R[:, k, k] = c, -s, s, c
    return R


def chain_bvh(path: Path, order: str, *, frames: int = 20, seed: int = 0, root_rot_first: bool = False,
              six_channel_child: bool = False) -> dict[str, np.ndarray]:
    """A root + 3-joint chain + End Site with rotation `order` on every joint; random motion.
    Returns the true global positions (T, 5, 3) in file units, written independently of the reader."""
    rng = np.random.default_rng(seed)
    offsets = np.array([[0, 0, 0], [0.1, 0.9, 0.2], [0.0, 0.5, -0.3], [0.4, 0.0, 0.1], [0.0, 0.2, 0.25]])
    root_pos = rng.uniform(-2, 2, (frames, 3))
    angles = rng.uniform(-170, 170, (frames, 4, 3))  # per joint, in channel order
    child_pos = rng.uniform(-0.5, 0.5, (frames, 3))
    rot = "".join(f"{a}rotation " for a in order).strip()
    pos = "Xposition Yposition Zposition"
    root_ch = f"{rot} {pos}" if root_rot_first else f"{pos} {rot}"
    mid_ch = f"6 {pos} {rot}" if six_channel_child else f"3 {rot}"
    off = [" ".join(repr(float(v)) for v in o) for o in offsets]
    text = ["HIERARCHY", "ROOT Root", "{", "  OFFSET 7 8 9", f"  CHANNELS 6 {root_ch}",
            "  JOINT A", "  {", f"    OFFSET {off[1]}", f"    CHANNELS 3 {rot}",
            "    JOINT B", "    {", f"      OFFSET {off[2]}", f"      CHANNELS {mid_ch}",
            "      JOINT C", "      {", f"        OFFSET {off[3]}", f"        CHANNELS 3 {rot}",
            "        End Site", "        {", f"          OFFSET {off[4]}", "        }",
            "      }", "    }", "  }", "}", "MOTION", f"Frames: {frames}", "Frame Time: 0.01"]
    rows = []
    for t in range(frames):
        r = [*(list(angles[t, 0]) + list(root_pos[t]) if root_rot_first else list(root_pos[t]) + list(angles[t, 0]))]
        r += list(angles[t, 1])
        r += (list(child_pos[t]) + list(angles[t, 2])) if six_channel_child else list(angles[t, 2])
        r += list(angles[t, 3])
        rows.append(" ".join(repr(float(v)) for v in r))
    path.write_text("\r\n".join(text + rows) + "\r\n")
    # the truth
    T = frames
    R_local = []
    for j in range(4):
        R = np.broadcast_to(np.eye(3), (T, 3, 3)).copy()
        for k, axis in enumerate(order):
            R = R @ elementary(axis, angles[:, j, k])
        R_local.append(R)
    P = np.zeros((T, 5, 3))
    G = [None] * 5
    P[:, 0], G[0] = root_pos, R_local[0]
    for j in (1, 2, 3, 4):
        t_local = child_pos if (j == 2 and six_channel_child) else np.broadcast_to(offsets[j], (T, 3))
        P[:, j] = P[:, j - 1] + np.einsum("tij,tj->ti", G[j - 1], t_local)
        G[j] = G[j - 1] @ R_local[j] if j < 4 else G[j - 1]
    return {"positions": P}
