"""Frames in: video files through OpenCV (MP4, AVI, ...), folders of images (PNG/TIFF, 8 or 16 bit), and Photron
MRAW/CIH recordings through pyMRAW (the optional extra `retarget[highspeed]`; checked on files pyMRAW writes, not
yet on a camera's), streamed one frame at a time (MRAW memory-mapped) so memory stays flat however long it is.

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
PHOTRON_SUFFIXES = (".cih", ".cihx", ".mraw")


class VideoError(RetargetError):
    """A recording that cannot be read."""


@dataclass(frozen=True)
class VideoInfo:
    """What a recording holds: frames, size (px), capture rate (frames/s) and where the rate came from."""

    path: Path
    kind: str  # "video", "images" or "photron"
    n_frames: int
    width: int
    height: int
    fps: float
    fps_source: str  # "override", "metadata" (the camera's record rate), or "container" (playback rate: check it)
    bit_depth: int


def _image_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)


def _photron(path: Path):
    """(frames memmap (N, H, W), info dict) of a Photron MRAW recording, through pyMRAW (optional extra)."""
    try:
        import pyMRAW
    except ImportError:
        raise VideoError("Photron MRAW needs the optional reader", file=path,
                         fix="pip install 'retarget[highspeed]' (pyMRAW)") from None
    cih = path
    if path.suffix.lower() == ".mraw":
        cih = next((path.with_suffix(s) for s in (".cihx", ".cih") if path.with_suffix(s).is_file()), None)
        if cih is None:
            raise VideoError("an MRAW file needs its .cih/.cihx beside it", file=path)
    try:
        return pyMRAW.load_video(str(cih))
    except Exception as exc:  # pyMRAW raises plain exceptions for malformed files
        raise VideoError(f"cannot read the Photron recording: {exc}", file=cih) from None


def probe(path: str | Path, fps: float | None = None) -> VideoInfo:
    """Open a recording and describe it; raises `VideoError` naming the file and the fix."""
    path = Path(path)
    if fps is not None and not fps > 0:
        raise VideoError(f"--fps must be positive, got {fps}", file=path)
    if path.suffix.lower() in PHOTRON_SUFFIXES and path.is_file():
        video, info = _photron(path)
        rate = float(info.get("Record Rate(fps)", 0))
        depth = int(info.get("EffectiveBit Depth", info.get("Color Bit", 16)))
        n, h, w = video.shape[:3]
        if fps is None and not rate > 0:
            raise VideoError("the recording gives no record rate", file=path, fix="give it with --fps")
        return VideoInfo(path, "photron", n, w, h, float(fps or rate), "override" if fps else "metadata", depth)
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
    if info.kind == "photron":
        video, _ = _photron(info.path)
        scale = float(2 ** info.bit_depth - 1)
        for k in range(info.n_frames):
            yield k, k / info.fps, np.asarray(video[k], dtype=np.float32) / scale
        return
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
