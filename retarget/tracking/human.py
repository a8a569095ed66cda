"""A human fall from tracked side-view video, as a `Motion` (a seed for retargeting)."""

from __future__ import annotations

import numpy as np

from retarget.tracking.track import Track, TrackingError

SIDE_POINTS = ("head", "shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe")
HALF_WIDTH_M = {"shoulder": 0.18, "elbow": 0.2, "wrist": 0.2, "hip": 0.1, "knee": 0.1, "ankle": 0.1, "toe": 0.1}


def motion_from_track(track: Track, positions_m: np.ndarray, *, facing: str = "right", source: str = ""):
    """A planar human motion from a side view: points named as `SIDE_POINTS` (the visible side), positions
    (T, P, 2) m (x right, y up). Both sides of the body take the visible side's path, apart by a typical half
    width; the floor goes to z = 0 (lowest ankle/toe, 5th percentile). The motion is sampled evenly at the track's
    median frame interval from its first frame time (the track's times may be uneven); frames where a point is
    invalid are bridged linearly in time. Returns a `retarget.mocap.motion.Motion` for the retargeter."""
    from retarget.mocap.motion import Motion, floor_height

    missing = [p for p in SIDE_POINTS if p not in track.names and p != "toe"]
    if missing:
        raise TrackingError(f"a human seed needs the points {', '.join(SIDE_POINTS)} (toe optional); missing: "
                            f"{', '.join(missing)}", fix="track them with --point NAME=X,Y")
    sign = 1.0 if facing == "right" else -1.0
    dt = float(np.median(np.diff(track.times)))
    T = int(round((track.times[-1] - track.times[0]) / dt)) + 1
    grid = track.times[0] + np.arange(T) * dt

    def path(name: str) -> np.ndarray:
        p = positions_m[:, track.names.index(name)]
        out = np.empty((T, 3))
        for d, src in ((0, 0), (2, 1)):
            ok = np.isfinite(p[:, src])
            out[:, d] = np.interp(grid, track.times[ok], p[ok, src]) * (sign if d == 0 else 1.0)
        out[:, 1] = 0.0
        return out

    pts = {n: path(n) for n in SIDE_POINTS if n in track.names}
    names, cols = [], []
    for side, s in (("l", 1.0), ("r", -1.0)):
        for n in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe"):
            if n in pts:
                p = pts[n].copy()
                p[:, 1] = s * HALF_WIDTH_M[n]
                names.append(f"{side}_{n}")
                cols.append(p)
    pelvis = 0.5 * (cols[names.index("l_hip")] + cols[names.index("r_hip")])
    neck = 0.5 * (cols[names.index("l_shoulder")] + cols[names.index("r_shoulder")])
    chest = pelvis + 0.7 * (neck - pelvis)
    names += ["pelvis", "chest", "neck", "head"]
    cols += [pelvis, chest, neck, pts["head"]]
    pos = np.stack(cols, axis=1)
    kps = {n: i for i, n in enumerate(names)}
    pos[..., 2] -= floor_height(pos, kps)
    parents = np.full(len(names), -1)
    return Motion(tuple(names), parents, dt, pos, kps,
                  {"file": source, "format": "video-track", "units": "m", "up_axis": "image", "facing": facing,
                   "first_frame": 0, "mapping": {n: n for n in names}})
