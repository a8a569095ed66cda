"""A recording in, a `Track` out: the reader, the points (given, or found as round or ArUco markers), the tracker,
the lens correction and the calibration, as `retarget track` runs them."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from retarget.tracking.calibration import Calibration, undistort
from retarget.tracking.readers import open_video
from retarget.tracking.track import Track, TrackingError
from retarget.tracking.trackers import find_round_markers, track_aruco, track_lk, track_points

TRACKERS = ("template", "lk", "aruco")


def track_video(video: str | Path, points: dict[str, tuple[float, float]] | None = None, *,
                fps: float | None = None, tracker: str | None = None, aruco_ids: tuple[int, ...] = (),
                aruco_dict: str = "4X4_50", detect_round: int | None = None, template_half: int = 12,
                min_quality: float = 0.7, marker: str = "auto", marker_radius: float | None = None,
                camera: str | Path | dict | None = None, calibration: Calibration | None = None,
                progress: Callable[[int, int], None] | None = None) -> Track:
    """Track points through a recording (any format `open_video` reads; `fps` frames/s overrides its times).

    points: name → (x, y) px in the first frame; `detect_round` adds that many bright round markers found in the
    first frame (m0, m1, ...). tracker: "template" (the default: key-frame templates, marker-centred on round
    markers as `marker` says, see `track_points`), "lk" (Lucas-Kanade from the key frame) or "aruco" (the markers
    `aruco_ids` of `aruco_dict`; the default when ids are given). camera: a lens calibration (from
    `calibrate_camera`, or its JSON file) to undistort the positions with; calibration: pixels → metres, kept on
    the track. progress(done, total) is called after every frame. The track's `video` describes the recording
    (`VideoInfo.as_dict()`: where its times come from, camera, rates, ...)."""
    tracker = tracker or ("aruco" if aruco_ids else "template")
    if tracker not in TRACKERS:
        raise TrackingError(f"unknown tracker {tracker!r}", fix=f"use one of {', '.join(TRACKERS)}")
    if tracker == "aruco" and not aruco_ids:
        raise TrackingError("the aruco tracker needs the ids of the markers to track",
                            fix="give --aruco-id ID (repeat for several)")
    reader = open_video(video, fps)
    pts = dict(points or {})
    if detect_round:
        first = reader.frames()
        pts.update(find_round_markers(next(first)[2], detect_round))
        first.close()
    if not pts and tracker != "aruco":
        raise TrackingError("no point to track", fix="give --point NAME=X,Y, --points FILE.json, --detect-round N "
                                                     "or --aruco-id ID")

    def stream() -> Iterator[tuple[int, float, np.ndarray]]:
        for item in reader.frames():
            yield item
            if progress:
                progress(item[0] + 1, reader.info.n_frames)

    if tracker == "aruco":
        tr = track_aruco(stream(), list(aruco_ids), aruco_dict)
    elif tracker == "lk":
        tr = track_lk(stream(), pts)
    else:
        tr = track_points(stream(), pts, template_half=template_half, min_quality=min_quality, marker=marker,
                          marker_radius=marker_radius)
    if camera is not None:
        if not isinstance(camera, dict):
            from retarget.io import read_json

            camera = read_json(camera, "camera calibration")
        tr = undistort(tr, camera)
    tr.calibration = calibration
    tr.video = reader.info.as_dict()
    return tr
