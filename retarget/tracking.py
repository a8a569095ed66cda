"""Track points in video for measurement: fixed key-frame template matching with sub-pixel peak fitting.

Each point's template is cut from the key frame (the first) around its given pixel position; in every frame it
is searched for in a window around the predicted position (last position plus last velocity), with normalised
cross-correlation (`cv2.matchTemplate`, TM_CCOEFF_NORMED) and a parabolic fit through the peak and its neighbours
in x and y. The peak value is the frame's match quality; below `min_quality`, or on the window's edge, the frame
is marked invalid and no position is invented (NaN). After a loss the search window grows (re-acquisition) until
the point is found again.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field

import cv2
import numpy as np

from retarget.errors import RetargetError


class TrackingError(RetargetError):
    """Points that cannot be tracked (outside the image, no frames)."""


@dataclass
class Track:
    """Tracked points: times (T,) s; pos (T, P, 2) px (x right, y down), NaN where invalid; quality (T, P) in
    [-1, 1]; valid (T, P) bool. `calibration` maps pixels to metres once set."""

    names: tuple[str, ...]
    times: np.ndarray
    pos: np.ndarray
    quality: np.ndarray
    valid: np.ndarray
    meta: dict = field(default_factory=dict)
    calibration: dict | None = None


def _subpixel(r: np.ndarray, i: int, j: int) -> tuple[float, float]:
    """Parabolic peak offsets (dy, dx) in [-0.5, 0.5] around the integer peak (i, j) of r."""
    def fit(a: float, b: float, c: float) -> float:
        d = a - 2 * b + c
        return 0.0 if d >= 0 else float(np.clip(0.5 * (a - c) / d, -0.5, 0.5))

    return fit(r[i - 1, j], r[i, j], r[i + 1, j]), fit(r[i, j - 1], r[i, j], r[i, j + 1])


def track_points(frames: Iterable[tuple[int, float, np.ndarray]], points: dict[str, tuple[float, float]], *,
                 template_half: int = 12, search_half: int = 30, min_quality: float = 0.7,
                 reacquire: bool = True) -> Track:
    """Track `points` (name → (x, y) px in the first frame) through `frames` (index, time s, grey image)."""
    it = iter(frames)
    try:
        _, t0, key = next(it)
    except StopIteration:
        raise TrackingError("the recording holds no frames") from None
    H, W = key.shape
    names = tuple(points)
    th = template_half
    templates, offsets, last, vel = [], [], [], []
    for n in names:
        x, y = points[n]
        if not (th + 1 <= x < W - th - 1 and th + 1 <= y < H - th - 1):
            raise TrackingError(f"point {n!r} at ({x}, {y}) px is outside the image or too close to its edge "
                                f"({W} x {H} px, template half-size {th} px)",
                                fix="give a position inside the image, at least the template half-size from the edge")
        xi, yi = int(round(x)), int(round(y))
        templates.append(np.ascontiguousarray(key[yi - th:yi + th + 1, xi - th:xi + th + 1]))
        offsets.append(np.array([x - xi, y - yi]))  # the point inside its template, from the template centre
        last.append(np.array([float(x), float(y)]))
        vel.append(np.zeros(2))
    times, pos, qual = [t0], [np.array(last)], [np.ones(len(names))]
    lost = np.zeros(len(names), dtype=int)
    prev_t = t0
    for _, t, img in it:
        row, q = np.full((len(names), 2), np.nan), np.zeros(len(names))
        dt = t - prev_t
        for p in range(len(names)):
            grow = min(4, 1 + lost[p]) if reacquire and lost[p] else 1
            sh = search_half * grow
            guess = last[p] + vel[p] * dt * (1 + lost[p])
            cx, cy = int(round(guess[0])), int(round(guess[1]))
            x0, x1 = max(0, cx - sh - th), min(W, cx + sh + th + 1)
            y0, y1 = max(0, cy - sh - th), min(H, cy + sh + th + 1)
            if x1 - x0 < 2 * th + 3 or y1 - y0 < 2 * th + 3:
                lost[p] += 1
                continue
            r = cv2.matchTemplate(img[y0:y1, x0:x1], templates[p], cv2.TM_CCOEFF_NORMED)
            i, j = np.unravel_index(int(np.argmax(r)), r.shape)
            q[p] = float(r[i, j])
            if q[p] < min_quality or not (0 < i < r.shape[0] - 1 and 0 < j < r.shape[1] - 1):
                lost[p] += 1
                continue
            dy, dx = _subpixel(r, i, j)
            new = np.array([x0 + j + dx + th, y0 + i + dy + th]) + offsets[p]
            vel[p] = (new - last[p]) / (dt * (1 + lost[p])) if dt > 0 else vel[p]
            last[p], lost[p] = new, 0
            row[p] = new
        times.append(t)
        pos.append(row)
        qual.append(q)
        prev_t = t
    pos_a = np.array(pos)
    valid = ~np.isnan(pos_a[..., 0])
    for p, n in enumerate(names):
        bad = int((~valid[:, p]).sum())
        if bad:
            warnings.warn(f"point {n!r}: {bad} of {len(times)} frames invalid (match quality below {min_quality} "
                          "or lost): they are marked, not filled in", stacklevel=2)
    return Track(names, np.array(times), pos_a, np.array(qual), valid,
                 {"method": "template", "template_half_px": th, "search_half_px": search_half,
                  "min_quality": min_quality, "reacquire": reacquire, "key_frame": 0})


def scale_bar(p1: tuple[float, float], p2: tuple[float, float], length_m: float) -> dict:
    """A calibration from two image points (px) a known distance apart (m): metres per pixel."""
    d = float(np.hypot(p2[0] - p1[0], p2[1] - p1[1]))
    if d <= 0 or not length_m > 0:
        raise TrackingError("a scale bar needs two different points and a positive length")
    return {"kind": "scale_bar", "points_px": [list(p1), list(p2)], "length_m": length_m, "m_per_px": length_m / d}


def homography(image_px: np.ndarray, world_m: np.ndarray) -> dict:
    """A planar calibration from four or more image points (N, 2) px and their plane positions (N, 2) m."""
    image_px, world_m = np.asarray(image_px, float), np.asarray(world_m, float)
    if len(image_px) < 4 or image_px.shape != world_m.shape:
        raise TrackingError("a homography needs at least 4 matching image and world points")
    Hm, _ = cv2.findHomography(image_px, world_m)
    if Hm is None:
        raise TrackingError("the points do not define a homography (are 3 of them on a line?)")
    return {"kind": "homography", "H": Hm.tolist()}


def to_metres(track: Track, calibration: dict) -> np.ndarray:
    """(T, P, 2) positions in metres, x right and y up (image y is down), NaN where invalid."""
    if calibration["kind"] == "scale_bar":
        m = calibration["m_per_px"]
        out = track.pos * m
        out[..., 1] *= -1
        return out
    Hm = np.asarray(calibration["H"])
    flat = track.pos.reshape(-1, 2)
    pts = cv2.perspectiveTransform(flat[None].astype(np.float64), Hm)[0] if np.isfinite(flat).any() else flat
    return np.where(np.isfinite(flat), pts, np.nan).reshape(track.pos.shape)


SIDE_POINTS = ("head", "shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe")
HALF_WIDTH_M = {"shoulder": 0.18, "elbow": 0.2, "wrist": 0.2, "hip": 0.1, "knee": 0.1, "ankle": 0.1, "toe": 0.1}


def motion_from_track(track: Track, positions_m: np.ndarray, *, facing: str = "right", source: str = ""):
    """A planar human motion from a side view: points named as `SIDE_POINTS` (the visible side), positions
    (T, P, 2) m (x right, y up). Both sides of the body take the visible side's path, apart by a typical half
    width; the floor goes to z = 0 (lowest ankle/toe, 5th percentile). Frames where a point is invalid are
    bridged linearly. Returns a `retarget.motion.Motion` for the retargeter."""
    from retarget.motion import Motion, floor_height

    missing = [p for p in SIDE_POINTS if p not in track.names and p != "toe"]
    if missing:
        raise TrackingError(f"a human seed needs the points {', '.join(SIDE_POINTS)} (toe optional); missing: "
                            f"{', '.join(missing)}", fix="track them with --point NAME=X,Y")
    sign = 1.0 if facing == "right" else -1.0
    T = len(track.times)
    idx = np.arange(T)

    def path(name: str) -> np.ndarray:
        p = positions_m[:, track.names.index(name)]
        out = np.empty((T, 3))
        for d, src in ((0, 0), (2, 1)):
            ok = np.isfinite(p[:, src])
            out[:, d] = np.interp(idx, idx[ok], p[ok, src]) * (sign if d == 0 else 1.0)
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
    return Motion(tuple(names), parents, float(np.median(np.diff(track.times))), pos, kps,
                  {"file": source, "format": "video-track", "units": "m", "up_axis": "image", "facing": facing,
                   "first_frame": 0, "mapping": {n: n for n in names}})


def read_track_dir(folder) -> tuple[Track, np.ndarray]:
    """A track written by `retarget track` (track.json and one CSV per point, calibrated): the Track and its
    positions (T, P, 2) m."""
    import csv
    from pathlib import Path

    from retarget.io import read_json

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
    return Track(names, times, px, q, valid, summary.get("tracking", {}), summary.get("calibration")), m


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255.0, 0, 255).astype(np.uint8)


def _aruco_detector(dictionary: str):
    name = f"DICT_{dictionary}" if not dictionary.startswith("DICT_") else dictionary
    if not hasattr(cv2.aruco, name):
        raise TrackingError(f"unknown ArUco dictionary {dictionary!r}", fix="e.g. 4X4_50, 5X5_100, 6X6_250")
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)),
                                   cv2.aruco.DetectorParameters())


def _aruco_centres(img: np.ndarray, detector) -> dict[int, np.ndarray]:
    """Marker id → centre (2,) px: the mean of its four corners refined to sub-pixel."""
    u8 = _u8(img)
    corners, ids, _ = detector.detectMarkers(u8)
    out = {}
    if ids is None:
        return out
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    for c, i in zip(corners, ids.ravel()):
        c = cv2.cornerSubPix(u8, c.reshape(-1, 1, 2).astype(np.float32), (5, 5), (-1, -1), crit)
        out[int(i)] = c.reshape(4, 2).mean(axis=0)
    return out


def find_aruco(img: np.ndarray, ids: list[int] | None = None, dictionary: str = "4X4_50") -> dict[str, tuple]:
    """Points named aruco<ID> at the markers found in an image (all, or the given ids)."""
    found = _aruco_centres(img, _aruco_detector(dictionary))
    missing = [i for i in (ids or []) if i not in found]
    if missing:
        raise TrackingError(f"ArUco markers {missing} not found in the first frame (found {sorted(found)})",
                            fix="check the ids and the dictionary (--aruco-dict)")
    return {f"aruco{i}": tuple(map(float, c)) for i, c in sorted(found.items()) if ids is None or i in ids}


def track_aruco(frames: Iterable[tuple[int, float, np.ndarray]], ids: list[int], dictionary: str = "4X4_50"
                ) -> Track:
    """Track ArUco markers by id: detected in every frame, centre from the sub-pixel corners; a frame where a
    marker is not found is invalid."""
    det = _aruco_detector(dictionary)
    times, pos = [], []
    for _, t, img in frames:
        c = _aruco_centres(img, det)
        times.append(t)
        pos.append([c.get(i, (np.nan, np.nan)) for i in ids])
    if not times:
        raise TrackingError("the recording holds no frames")
    pos_a = np.array(pos, dtype=float)
    valid = ~np.isnan(pos_a[..., 0])
    return Track(tuple(f"aruco{i}" for i in ids), np.array(times), pos_a, valid.astype(float), valid,
                 {"method": "aruco", "dictionary": dictionary, "ids": ids})


def track_lk(frames: Iterable[tuple[int, float, np.ndarray]], points: dict[str, tuple[float, float]], *,
             window: int = 21, max_error: float = 20.0) -> Track:
    """Lucas-Kanade from the key frame (the first): each frame is matched against the key frame itself (no
    drift), starting from the last position; a point whose flow fails or whose error exceeds `max_error` is
    invalid in that frame."""
    it = iter(frames)
    try:
        _, t0, key = next(it)
    except StopIteration:
        raise TrackingError("the recording holds no frames") from None
    names = tuple(points)
    p0 = np.array([points[n] for n in names], np.float32).reshape(-1, 1, 2)
    key8, last = _u8(key), p0.copy()
    times, pos, qual = [t0], [p0.reshape(-1, 2).astype(float)], [np.ones(len(names))]
    for _, t, img in it:
        p1, st, err = cv2.calcOpticalFlowPyrLK(key8, _u8(img), p0, last.copy(), winSize=(window, window),
                                               maxLevel=3, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
        ok = (st.ravel() == 1) & (err.ravel() < max_error)
        row = np.where(ok[:, None], p1.reshape(-1, 2), np.nan)
        last[ok] = p1[ok]
        times.append(t)
        pos.append(row)
        qual.append(np.where(ok, 1.0 - err.ravel() / max_error, 0.0))
    pos_a = np.array(pos)
    return Track(names, np.array(times), pos_a, np.array(qual), ~np.isnan(pos_a[..., 0]),
                 {"method": "lk", "window_px": window, "max_error": max_error, "key_frame": 0})


def find_round_markers(img: np.ndarray, n: int, *, min_radius: int = 3, max_radius: int = 40) -> dict[str, tuple]:
    """The n most contrasted bright round markers in an image, as points m0..m<n-1> (sub-pixel centroids)."""
    u8 = _u8(img)
    params = cv2.SimpleBlobDetector_Params()
    params.filterByColor, params.blobColor = True, 255
    params.filterByArea, params.minArea, params.maxArea = True, np.pi * min_radius ** 2, np.pi * max_radius ** 2
    params.filterByCircularity, params.minCircularity = True, 0.7
    params.filterByInertia = params.filterByConvexity = False  # small anti-aliased disks fail these
    keypoints = cv2.SimpleBlobDetector_create(params).detect(u8)
    if len(keypoints) < n:
        raise TrackingError(f"found {len(keypoints)} round markers, {n} asked for",
                            fix="give the points by hand (--point NAME=X,Y) or check contrast and size")
    keypoints = sorted(keypoints, key=lambda k: -float(img[int(k.pt[1]), int(k.pt[0])]))[:n]
    out = {}
    for i, k in enumerate(sorted(keypoints, key=lambda k: (k.pt[1], k.pt[0]))):
        r = int(max(3, k.size))
        x0, y0 = int(k.pt[0]) - r, int(k.pt[1]) - r
        patch = img[max(0, y0):y0 + 2 * r + 1, max(0, x0):x0 + 2 * r + 1].astype(float)
        w = np.clip(patch - np.median(patch), 0, None)
        yy, xx = np.mgrid[0:patch.shape[0], 0:patch.shape[1]]
        out[f"m{i}"] = (max(0, x0) + float((w * xx).sum() / w.sum()), max(0, y0) + float((w * yy).sum() / w.sum()))
    return out


def calibrate_camera(images: list[np.ndarray], board: tuple[int, int], square_m: float) -> dict:
    """Lens calibration from checkerboard images (grey float, any poses): `board` = inner corners (columns, rows),
    square size (m). Returns {"kind": "camera", "K", "dist", "rms_px", "image_size", "views"}."""
    cols, rows = board
    obj = np.zeros((cols * rows, 3), np.float32)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_m
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    objs, imgs = [], []
    size = None
    for img in images:
        u8 = _u8(img)
        size = u8.shape[::-1]
        ok, corners = cv2.findChessboardCorners(u8, (cols, rows))
        if ok:
            imgs.append(cv2.cornerSubPix(u8, corners, (7, 7), (-1, -1), crit))
            objs.append(obj)
    if len(imgs) < 3:
        raise TrackingError(f"the checkerboard ({cols} x {rows} inner corners) was found in {len(imgs)} images; "
                            "at least 3 are needed", fix="check --board (inner corners) and the images")
    rms, K, dist, _, _ = cv2.calibrateCamera(objs, imgs, size, None, None)
    return {"kind": "camera", "K": K.tolist(), "dist": dist.ravel().tolist(), "rms_px": float(rms),
            "image_size": list(size), "views": len(imgs)}


def calibrate_charuco(images: list[np.ndarray], squares: tuple[int, int], square_m: float, marker_m: float,
                      dictionary: str = "4X4_50") -> dict:
    """Lens calibration from ChArUco board images (squares = columns, rows of the board's squares; square and
    marker sizes in m): works with partial views of the board. Same result format as `calibrate_camera`."""
    name = f"DICT_{dictionary}" if not dictionary.startswith("DICT_") else dictionary
    if not hasattr(cv2.aruco, name):
        raise TrackingError(f"unknown ArUco dictionary {dictionary!r}", fix="e.g. 4X4_50, 5X5_100, 6X6_250")
    board = cv2.aruco.CharucoBoard(squares, square_m, marker_m, cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco,
                                                                                                          name)))
    detector = cv2.aruco.CharucoDetector(board)
    objs, imgs = [], []
    size = None
    for img in images:
        u8 = _u8(img)
        size = u8.shape[::-1]
        corners, ids, _, _ = detector.detectBoard(u8)
        if ids is not None and len(ids) >= 6:
            obj, pts = board.matchImagePoints(corners, ids)
            objs.append(obj)
            imgs.append(pts)
    if len(imgs) < 3:
        raise TrackingError(f"the ChArUco board was found in {len(imgs)} images; at least 3 are needed",
                            fix="check the board's squares, sizes and dictionary")
    rms, K, dist, _, _ = cv2.calibrateCamera(objs, imgs, size, None, None)
    return {"kind": "camera", "K": K.tolist(), "dist": dist.ravel().tolist(), "rms_px": float(rms),
            "image_size": list(size), "views": len(imgs), "board": "charuco"}


def undistort(track: Track, camera: dict) -> Track:
    """The track with its pixel positions corrected for lens distortion (same camera matrix)."""
    K, dist = np.asarray(camera["K"]), np.asarray(camera["dist"])
    flat = track.pos.reshape(-1, 1, 2)
    ok = np.isfinite(flat[:, 0, 0])
    out = np.full_like(flat, np.nan)
    if ok.any():
        out[ok] = cv2.undistortPoints(flat[ok].astype(np.float64), K, dist, P=K)
    meta = {**track.meta, "undistorted_with": {k: camera[k] for k in ("K", "dist", "rms_px")}}
    return Track(track.names, track.times, out.reshape(track.pos.shape), track.quality, track.valid, meta,
                 track.calibration)
