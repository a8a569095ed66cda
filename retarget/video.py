"""Frames in: video files through OpenCV (MP4, AVI, ...) and folders of images (PNG/TIFF, 8 or 16 bit), streamed
one frame at a time so memory stays flat however long the recording is.

Frame rate: exported high-speed video usually carries the playback rate in its container, not the capture rate,
so `fps=` (the CLI's --fps) overrides; a folder of images has no rate at all and needs it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from retarget.errors import RetargetError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg")


class VideoError(RetargetError):
    """A recording that cannot be read."""


@dataclass(frozen=True)
class VideoInfo:
    """What a recording holds: frames, size (px), capture rate (frames/s) and where the rate came from."""

    path: Path
    kind: str  # "video" or "images"
    n_frames: int
    width: int
    height: int
    fps: float
    fps_source: str  # "override", "container" (playback rate, check it) or "none"
    bit_depth: int


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


def probe(path: str | Path, fps: float | None = None) -> VideoInfo:
    """Open a recording and describe it; raises `VideoError` naming the file and the fix."""
    path = Path(path)
    if fps is not None and not fps > 0:
        raise VideoError(f"--fps must be positive, got {fps}", file=path)
    if path.is_dir():
        files = _image_files(path)
        if not files:
            raise VideoError("the folder holds no images", file=path, fix=f"use {', '.join(IMAGE_SUFFIXES)} files")
        first = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED)
        if first is None:
            raise VideoError("cannot read the first image", file=files[0])
        if fps is None:
            raise VideoError("a folder of images carries no frame rate", file=path,
                             fix="give the capture rate with --fps (e.g. --fps 500)")
        depth = 16 if first.dtype == np.uint16 else 8
        return VideoInfo(path, "images", len(files), first.shape[1], first.shape[0], float(fps), "override", depth)
    if not path.is_file():
        raise VideoError("file not found", file=path)
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise VideoError("OpenCV cannot read this file", file=path,
                             fix="convert it to MP4/AVI, or export the frames as PNG/TIFF images into a folder")
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        rate = float(cap.get(cv2.CAP_PROP_FPS))
        ok, _ = cap.read()
        if not ok:
            raise VideoError("the file holds no readable frame", file=path)
    finally:
        cap.release()
    if fps is not None:
        return VideoInfo(path, "video", n, w, h, float(fps), "override", 8)
    if not rate > 0:
        raise VideoError("the container gives no frame rate", file=path, fix="give the capture rate with --fps")
    return VideoInfo(path, "video", n, w, h, rate, "container", 8)


def to_gray_float(frame: np.ndarray) -> np.ndarray:
    """(H, W) float32 intensities in [0, 1] from an 8- or 16-bit grey or colour frame."""
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    scale = 65535.0 if frame.dtype == np.uint16 else 255.0
    return frame.astype(np.float32) / scale


def frames(path: str | Path, fps: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
    """Stream (index, time s, grey float32 frame) from a video file or an image folder."""
    info = probe(path, fps)
    if info.kind == "images":
        for k, f in enumerate(_image_files(info.path)):
            img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise VideoError(f"cannot read frame {k}", file=f)
            yield k, k / info.fps, to_gray_float(img)
        return
    cap = cv2.VideoCapture(str(info.path))
    try:
        k = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            yield k, k / info.fps, to_gray_float(img)
            k += 1
    finally:
        cap.release()
