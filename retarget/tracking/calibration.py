"""From pixels to metres: scale bar, homography of the fall plane, lens calibration and undistortion."""

from __future__ import annotations

import cv2
import numpy as np

from retarget.tracking.track import Track, TrackingError
from retarget.tracking.trackers import _u8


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
