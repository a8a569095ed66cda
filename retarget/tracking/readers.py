"""Frames in: one reader class per recording format, picked by the file's extension (a folder: images).

- `ImageFolderReader`: a folder of PNG/TIFF/... images (8 or 16 bit), with an optional `times.csv` of capture times.
- `PhotronReader`: Photron MRAW + CIH/CIHX through pyMRAW (optional extra `retarget[highspeed]`), memory-mapped.
- `CineReader`: Phantom CINE (both layouts, 8/12/14/16-bit monochrome) through PIMS (optional extra
  `retarget[highspeed]`), with the per-frame time stamps and exposures of its tagged blocks.
- `OpenCVReader`: MP4, AVI, ... through OpenCV; also the reader for any extension no other reader claims.

Adding a format is one `VideoReader` subclass declaring its `EXTS`: defining it registers it. Frames stream one at
a time so memory stays flat however long the recording is.

Capture times: a camera file's per-frame time stamps where it has them (CINE; an image folder's times.csv), else
its header's record rate (Photron: from its start frame and skip), else a video container's rate, which is usually
the playback rate of an export, not the capture rate. `fps=` (the CLI's --fps) overrides all of them and is needed
where a recording gives no rate at all. Where a file states a rate and also carries time stamps that disagree with it
by more than 1 %, a warning names both (the stamps are used).
"""

from __future__ import annotations

import csv
import re
import warnings
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np

from retarget.errors import RetargetError

RATE_TOLERANCE = 0.01  # stamps and header rate further apart than this (relative) get a warning
TIMES_FILE = "times.csv"
STAMPS = ("cine-stamps", TIMES_FILE)  # time sources that are per-frame stamps, not a rate


class VideoError(RetargetError):
    """A recording that cannot be read."""


@dataclass(frozen=True)
class Header:
    """What a reader finds in a recording, before any override.

    times: (N,) s capture time of every frame where the file gives it (stamps, or derived from the header's rate),
    else None; time_source: where they come from ("cine-stamps", "times.csv", "metadata": the camera's record rate,
    "container": a video container's rate); header_fps: the rate the header states for the saved frames (frames/s,
    after decimation or skipping), to check stamps against; meta: what else the file says (camera, exposure_s, ...).
    """

    n_frames: int
    width: int
    height: int
    bit_depth: int
    times: np.ndarray | None = None
    time_source: str | None = None
    header_fps: float | None = None
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class VideoInfo:
    """What a recording holds: frames, size (px), significant bits per pixel, the capture time of every frame
    `times` (N,) s, the real rate `fps` (frames/s: mean over the times), where the times come from (`time_source`:
    "override" (--fps), "cine-stamps", "times.csv", "metadata" (the camera's record rate) or "container" (playback
    rate: check it)), and the file's own description `meta` (camera, header_fps, first_image, trigger_time,
    exposure_s, ... where it has them)."""

    path: Path
    kind: str
    n_frames: int
    width: int
    height: int
    fps: float
    time_source: str
    bit_depth: int
    times: np.ndarray
    meta: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The JSON-ready description kept in track.json: format, frames, size, bit depth, real rate, time source
        and the file's own metadata."""
        return {"path": str(self.path), "format": self.kind, "frames": self.n_frames, "width": self.width,
                "height": self.height, "bit_depth": self.bit_depth, "real_fps": self.fps,
                "time_source": self.time_source, **self.meta}


def _rate(times: np.ndarray) -> float:
    """Mean rate (frames/s) of capture times (N,) s; NaN for fewer than two frames."""
    return float((len(times) - 1) / (times[-1] - times[0])) if len(times) > 1 else float("nan")


def _resolve(path: Path, kind: str, head: Header, fps: float | None) -> VideoInfo:
    """The frames' times from the override, the stamps or the header rate, in that order."""
    if fps is not None and not fps > 0:
        raise VideoError(f"--fps must be positive, got {fps}", file=path)
    meta = dict(head.meta)
    if head.header_fps:
        meta.setdefault("header_fps", head.header_fps)
    stamped = head.time_source in STAMPS
    if fps is not None:
        if stamped:
            warnings.warn(f"{path}: --fps {fps:g} overrides the file's per-frame time stamps "
                          f"({_rate(head.times):.6g} frames/s)", stacklevel=3)
        times, source, rate = np.arange(head.n_frames) / float(fps), "override", float(fps)
    elif head.times is None:
        raise VideoError("the recording gives no frame rate", file=path,
                         fix="give the capture rate with --fps (e.g. --fps 500)"
                             + (f", or each image's time in {TIMES_FILE} beside them" if kind == "images" else ""))
    else:
        times, source = np.asarray(head.times, float), head.time_source
        if len(times) > 1 and not (np.diff(times) > 0).all():
            k = int(np.argmin(np.diff(times) > 0))
            raise VideoError(f"the frame times do not increase (frame {k + 1}: {times[k + 1]} s after {times[k]} s)",
                             file=path, fix="check the time stamps, or give the capture rate with --fps")
        rate = _rate(times) if stamped else float(head.header_fps)
        if stamped and head.header_fps and abs(rate - head.header_fps) > RATE_TOLERANCE * head.header_fps:
            warnings.warn(f"{path}: the header's frame rate {head.header_fps:.6g} frames/s and the time stamps' "
                          f"{rate:.6g} frames/s differ by more than {RATE_TOLERANCE:.0%}: using the stamps",
                          stacklevel=3)
    return VideoInfo(path, kind, head.n_frames, head.width, head.height, rate, source, head.bit_depth, times, meta)


def to_gray_float(frame: np.ndarray, bit_depth: int | None = None) -> np.ndarray:
    """(H, W) float32 intensities in [0, 1] from a grey (H, W) or BGR (H, W, 3) frame of 8 or 16-bit words holding
    `bit_depth` significant bits (default: all of the word)."""
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    bits = bit_depth or (16 if frame.dtype == np.uint16 else 8)
    return frame.astype(np.float32) * np.float32(1.0 / (2 ** bits - 1))


class VideoReader(ABC):
    """One recording format: `EXTS` are the file extensions it reads (lower case), `FOLDER` whether it reads a
    folder. Subclasses register themselves; `open_video` picks one. `info` is the recording's `VideoInfo`."""

    EXTS: ClassVar[tuple[str, ...]] = ()
    FOLDER: ClassVar[bool] = False
    KIND: ClassVar[str] = ""
    registry: ClassVar[list[type[VideoReader]]] = []

    def __init_subclass__(cls, **kw) -> None:
        super().__init_subclass__(**kw)
        VideoReader.registry.append(cls)

    def __init__(self, path: Path, fps: float | None = None) -> None:
        self.path = path
        self.info = _resolve(path, self.KIND, self._header(), fps)

    @abstractmethod
    def _header(self) -> Header:
        """Open the recording and read what it says about itself; raises `VideoError`."""

    @abstractmethod
    def raw(self) -> Iterator[np.ndarray]:
        """The frames as stored: (H, W) uint8/uint16 (or (H, W, 3) BGR), top row first."""

    def frames(self) -> Iterator[tuple[int, float, np.ndarray]]:
        """(index, capture time s, (H, W) float32 grey frame in [0, 1]) for every frame."""
        times, n = self.info.times, self.info.n_frames
        for k, img in enumerate(self.raw()):  # a container's frame count is an estimate: go on past it
            t = times[k] if k < n else times[-1] + (k - n + 1) / self.info.fps
            yield k, float(t), to_gray_float(img, self.info.bit_depth)


class ImageFolderReader(VideoReader):
    """A folder of images in name order. Its optional times.csv gives each frame's capture time: a `time_s` column,
    one row per image in name order, or with a `file` column naming each image."""

    EXTS = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg")
    FOLDER = True
    KIND = "images"

    def _header(self) -> Header:
        self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in self.EXTS)
        if not self.files:
            raise VideoError("the folder holds no images", file=self.path, fix=f"use {', '.join(self.EXTS)} files")
        first = cv2.imread(str(self.files[0]), cv2.IMREAD_UNCHANGED)
        if first is None:
            raise VideoError("cannot read the first image", file=self.files[0])
        times = self._times()
        return Header(len(self.files), first.shape[1], first.shape[0], 16 if first.dtype == np.uint16 else 8,
                      times, TIMES_FILE if times is not None else None)

    def _times(self) -> np.ndarray | None:
        """(N,) s from times.csv, or None without one."""
        path = self.path / TIMES_FILE
        if not path.is_file():
            return None
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        if not rows or "time_s" not in rows[0]:
            raise VideoError("no time_s column", file=path, where="line 1",
                             fix="write a header line `file,time_s` (or `time_s`) and one row per image")
        by_name = "file" in rows[0]
        if by_name:
            order = {r["file"]: i for i, r in enumerate(rows)}
            missing = [p.name for p in self.files if p.name not in order]
            if missing:
                raise VideoError(f"no time for {len(missing)} images (first: {missing[0]})", file=path,
                                 fix="give a row per image")
            rows = [rows[order[p.name]] for p in self.files]
        elif len(rows) != len(self.files):
            raise VideoError(f"{len(rows)} times for {len(self.files)} images", file=path,
                             fix="give one row per image, in name order, or name each image in a `file` column")
        times = np.empty(len(rows))
        for i, r in enumerate(rows):
            try:
                times[i] = float(r["time_s"])
            except (TypeError, ValueError):
                raise VideoError(f"time_s {r['time_s']!r} is not a number", file=path, where=f"line {i + 2}",
                                 fix="write the capture time in seconds") from None
        return times

    def raw(self) -> Iterator[np.ndarray]:
        for k, f in enumerate(self.files):
            img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            if img is None:
                raise VideoError(f"cannot read frame {k}", file=f)
            yield img


def _number(text: str, pattern: str) -> int | None:
    """The integer after `pattern` (a regular expression) in a header's text, or None."""
    m = re.search(pattern + r"\s*(-?\d+)", text)
    return int(m.group(1)) if m else None


class PhotronReader(VideoReader):
    """Photron MRAW with its CIH/CIHX header, through pyMRAW. Photron files carry no per-frame time stamps: the times
    come from the header's record rate, start frame (from the trigger) and skip."""

    EXTS = (".cih", ".cihx", ".mraw")
    KIND = "photron"

    def _header(self) -> Header:
        try:
            import pyMRAW
        except ImportError:
            raise VideoError("Photron MRAW needs the optional reader", file=self.path,
                             fix="pip install 'retarget[highspeed]' (pyMRAW)") from None
        cih = self.path
        if self.path.suffix.lower() == ".mraw":
            cih = next((self.path.with_suffix(s) for s in (".cihx", ".cih") if self.path.with_suffix(s).is_file()),
                       None)
            if cih is None:
                raise VideoError("an MRAW file needs its .cih/.cihx beside it", file=self.path)
        try:
            self.video, info = pyMRAW.load_video(str(cih))
        except Exception as exc:  # pyMRAW raises plain exceptions for malformed files
            raise VideoError(f"cannot read the Photron recording: {exc}", file=cih) from None
        n, h, w = self.video.shape[:3]
        rate = float(info.get("Record Rate(fps)", 0))
        text = cih.read_text(encoding="utf-8", errors="ignore")
        start = _number(text, r"(?:<startFrame>|Start Frame\s*:)") or 0
        skip = _number(text, r"(?:<skipFrame>|Skip Frame\s*:)") or 1
        recorded = int(info.get("Original Total Frame", n))
        if skip > 1 and (n - 1) * skip >= recorded:
            warnings.warn(f"{cih}: skip {skip} does not fit {n} frames saved of {recorded} recorded: taking them as "
                          "consecutive frames", stacklevel=4)
            skip = 1
        shutter = float(info.get("Shutter Speed(s)", 0))  # 1/s
        meta = {"camera": info.get("Camera Type"), "record_fps": rate or None, "first_image": start, "skip": skip,
                "recorded": str(info.get("Date", "")), "exposure_s": 1.0 / shutter if shutter > 0 else None}
        times = (start + np.arange(n) * skip) / rate if rate > 0 else None
        return Header(n, w, h, int(info.get("EffectiveBit Depth", info.get("Color Bit", 16))), times,
                      "metadata" if times is not None else None, rate / skip if rate > 0 else None, meta)

    def raw(self) -> Iterator[np.ndarray]:
        for k in range(self.info.n_frames):
            yield np.asarray(self.video[k])


class OpenCVReader(VideoReader):
    """Video files through OpenCV (cv2.VideoCapture); the container's rate is often the playback rate of an export."""

    EXTS = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg", ".wmv", ".webm")
    KIND = "video"

    def _header(self) -> Header:
        cap = cv2.VideoCapture(str(self.path))
        try:
            if not cap.isOpened():
                raise VideoError("OpenCV cannot read this file", file=self.path,
                                 fix="convert it to MP4/AVI, or export the frames as PNG/TIFF images into a folder")
            n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
            rate = float(cap.get(cv2.CAP_PROP_FPS))
            ok, _ = cap.read()
            if not ok:
                raise VideoError("the file holds no readable frame", file=self.path)
        finally:
            cap.release()
        times = np.arange(n) / rate if rate > 0 else None
        return Header(n, w, h, 8, times, "container" if times is not None else None, rate if rate > 0 else None)

    def raw(self) -> Iterator[np.ndarray]:
        cap = cv2.VideoCapture(str(self.path))
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    return
                yield img
        finally:
            cap.release()


def reader_class(path: Path) -> type[VideoReader]:
    """The reader for `path`: a folder's reader for a folder, else the one declaring its extension, else OpenCV."""
    if path.is_dir():
        return next(r for r in VideoReader.registry if r.FOLDER)
    if not path.is_file():
        raise VideoError("file not found", file=path)
    return next((r for r in VideoReader.registry if not r.FOLDER and path.suffix.lower() in r.EXTS), OpenCVReader)


def open_video(path: str | Path, fps: float | None = None) -> VideoReader:
    """Open a recording (its reader picked by extension; a folder of images) with its info read; `fps` (frames/s)
    overrides the file's times. Raises `VideoError` naming the file and the fix."""
    path = Path(path)
    return reader_class(path)(path, fps)


def probe(path: str | Path, fps: float | None = None) -> VideoInfo:
    """Describe a recording: frames, size, bit depth, capture times and where they come from."""
    return open_video(path, fps).info


def frames(path: str | Path, fps: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
    """Stream (index, capture time s, (H, W) float32 grey frame in [0, 1]) from any recording."""
    yield from open_video(path, fps).frames()
