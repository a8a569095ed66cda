"""Tracked points: the `Track` of a recording (pixel positions per frame, validity, quality) and its folder."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from retarget.errors import RetargetError

if TYPE_CHECKING:
    from retarget.tracking.calibration import Calibration


class TrackingError(RetargetError):
    """Points that cannot be tracked (outside the image, no frames)."""


@dataclass
class Track:
    """Tracked points: times (T,) s, the capture time of each frame (possibly uneven); pos (T, P, 2) px (x right,
    y down), NaN where invalid; quality (T, P) in [-1, 1]; valid (T, P) bool; meta: how they were tracked;
    `calibration` maps pixels to metres once set; video: the recording's description (`VideoInfo.as_dict()`)."""

    names: tuple[str, ...]
    times: np.ndarray
    pos: np.ndarray
    quality: np.ndarray
    valid: np.ndarray
    meta: dict = field(default_factory=dict)
    calibration: Calibration | None = None
    video: dict = field(default_factory=dict)


def read_track_dir(folder) -> tuple[Track, np.ndarray]:
    """A track written by `retarget track` (track.json and one CSV per point, calibrated): the Track and its
    positions (T, P, 2) m."""
    import csv
    from pathlib import Path

    from retarget.io import read_json
    from retarget.tracking.calibration import calibration_from_dict

    folder = Path(folder)
    summary = read_json(folder / "track.json", "track summary")
    names = tuple(summary.get("points", ()))
    cols = []
    for n in names:
        with open(folder / f"{n}.csv") as f:
            rows = list(csv.DictReader(f))
        if not rows or "x_m" not in rows[0]:
            raise TrackingError("the track is not calibrated", file=folder / f"{n}.csv",
                                fix="track with --scale-bar so positions are in metres")
        cols.append(rows)
    times = np.array([float(r["time_s"]) for r in cols[0]])
    px = np.array([[[float(r["x_px"]), float(r["y_px"])] for r in rows] for rows in cols]).transpose(1, 0, 2)
    valid = np.array([[r["valid"] == "1" for r in rows] for rows in cols]).T
    m = np.array([[[float(r["x_m"]), float(r["y_m"])] for r in rows] for rows in cols]).transpose(1, 0, 2)
    m[~valid] = np.nan
    q = np.array([[float(r["quality"]) for r in rows] for rows in cols]).T
    cal = summary.get("calibration")
    return Track(names, times, px, q, valid, summary.get("tracking", {}), cal and calibration_from_dict(cal),
                 summary.get("video", {})), m
