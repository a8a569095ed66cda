"""Benchmark: Phantom CINE decoding beside tracking, frames per second on one core, for the real 256 x 256 file
(../shared/data/video/phantom_cine_781.cine, 15 frames, 12-bit in 16-bit words) and a 1280 x 1024 version of it
(each frame tiled 5 x 4, written as a CINE file with the same headers and time stamps).

Decoding: the stored frames (`raw`, uint16) and the grey frames the trackers read (`frames`, float32 in [0, 1]).
Tracking: one point (on the needle: no round marker there, so the default tracker keeps its plain template) on
frames already in memory, and the whole `track_video` (decoding + tracking). The marker-centred tracker's speed at
1280 x 1024 is in bench_tracking.py. Run `python benchmarks/bench_cine.py` (needs PIMS: pip install
'retarget[highspeed]')."""

from __future__ import annotations

import struct
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from retarget.tracking.pipeline import track_video
from retarget.tracking.readers import open_video
from retarget.tracking.trackers import track_points

cv2.setNumThreads(1)
CINE = Path(__file__).resolve().parents[2] / "shared" / "data" / "video" / "phantom_cine_781.cine"
TILES = (4, 5)  # rows, columns: 256 x 256 → 1024 x 1280
POINT = (120.0, 240.0)  # on the needle, in the first tile
PASSES = 20


def tiled_cine(src: Path, dst: Path, tiles: tuple[int, int] = TILES) -> Path:
    """Write `src` with every frame tiled (rows, columns) times: the headers, SETUP and tagged blocks (time stamps)
    copied, the bitmap size and the image offsets rewritten, each image's annotation kept."""
    b = src.read_bytes()
    n, off_header, off_offsets = struct.unpack_from("<I", b, 20)[0], *struct.unpack_from("<III", b, 24)[::2]
    w, h = struct.unpack_from("<ii", b, off_header + 4)
    size = w * h * 2 * tiles[0] * tiles[1]
    head = bytearray(b[:off_offsets])
    struct.pack_into("<ii", head, off_header + 4, w * tiles[1], h * tiles[0])
    struct.pack_into("<I", head, off_header + 20, size)
    images, pos = [], off_offsets + 8 * n
    offsets = []
    for o in struct.unpack_from(f"<{n}Q", b, off_offsets):
        ann = struct.unpack_from("<I", b, o)[0]
        annotation = bytearray(b[o:o + ann])
        struct.pack_into("<I", annotation, ann - 4, size)  # the image size closes the annotation
        pixels = np.frombuffer(b, "<u2", w * h, o + ann).reshape(h, w)
        images.append(bytes(annotation) + np.tile(pixels, tiles).tobytes())
        offsets.append(pos)
        pos += len(images[-1])
    dst.write_bytes(bytes(head) + struct.pack(f"<{n}Q", *offsets) + b"".join(images))
    return dst


def rate(run, n_frames: int) -> float:
    """Frames per second of `run()` (which handles n_frames frames): the best of three."""
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - t)
    return n_frames / best


def main() -> None:
    if not CINE.is_file():
        sys.exit(f"{CINE} not found (the shared test data)")
    with tempfile.TemporaryDirectory() as tmp:
        big = tiled_cine(CINE, Path(tmp) / "tiled.cine")
        first = next(open_video(CINE).raw())
        assert np.array_equal(next(open_video(big).raw()), np.tile(first, TILES))
        for label, path in (("256 x 256", CINE), ("1280 x 1024", big)):
            info = open_video(path).info
            n = info.n_frames * PASSES
            raw = rate(lambda p=path: [sum(1 for _ in open_video(p).raw()) for _ in range(PASSES)], n)
            grey = rate(lambda p=path: [sum(1 for _ in open_video(p).frames()) for _ in range(PASSES)], n)
            clip = list(open_video(path).frames()) * PASSES
            clip = [(k, k / info.fps, img) for k, (_, _, img) in enumerate(clip)]
            tracking = rate(lambda c=clip: track_points(c, {"p": POINT}, template_half=8), len(clip))
            whole = rate(lambda p=path: [track_video(p, {"p": POINT}, template_half=8) for _ in range(PASSES)], n)
            print(f"CINE {label}, {info.bit_depth}-bit: decoding {raw:,.0f} frames/s (stored uint16), {grey:,.0f} "
                  f"frames/s (grey float32); tracking one point {tracking:,.0f} frames/s; track_video (decode + "
                  f"track) {whole:,.0f} frames/s")


if __name__ == "__main__":
    main()
