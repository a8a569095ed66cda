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

import cv2
import numpy as np

from retarget.tracking.track import Track, TrackingError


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
