"""Benchmark: BVH read speed and retargeting frames per second (per robot and IK backend), and how memory grows
with clip length. Prints its figures; run `python benchmarks/bench_retarget.py`."""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

from retarget.mocap.bvh import forward_kinematics, read_bvh
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget, retarget_fall
from retarget.retargeting.quality import QualityReport
from retarget.robots.model import load_robot

SHARED = Path(__file__).resolve().parents[2] / "shared" / "data" / "bvh"


def tiled_bvh(frames: int, folder: Path) -> Path:
    """The shipped CMU clip repeated to `frames` frames (a long file of real rows)."""
    text = shipped_clip().read_text()
    head, rows = text.split("Frame Time:", 1)
    ft, *body = rows.splitlines()
    body = [r for r in body if r.strip()]
    out = [r for _ in range(frames // len(body) + 1) for r in body][:frames]
    path = folder / f"tiled_{frames}.bvh"
    header = head.replace("Frames: 125", f"Frames: {frames}")
    path.write_text(header + "Frame Time:" + ft + "\n" + "\n".join(out) + "\n")
    return path


def best_of(fn, n: int = 5) -> float:
    return min(_time(fn) for _ in range(n))


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = tiled_bvh(5000, Path(tmp))
        parse = best_of(lambda: read_bvh(path))
        data = read_bvh(path)
        fk = best_of(lambda: forward_kinematics(data))
        load = best_of(lambda: load_motion(path), 3)
        print(f"BVH read, 5000 frames x 31 joints: parse {parse * 1000:.1f} ms, FK {fk * 1000:.1f} ms, "
              f"load_motion (parse + FK + units/up/floor) {load * 1000:.1f} ms (target < 500 ms)")

    clip = SHARED / "lafan1_fallAndGetUp1_subject4.bvh"
    motion = load_motion(clip if clip.is_file() else shipped_clip())
    print(f"clip for retargeting: {Path(motion.source['file']).name}, {motion.n_frames} frames")
    first, last = 0, min(motion.n_frames, 2000)
    for robot_name in ("nao", "h1"):
        robot = load_robot(robot_name)
        for backend in ("placo", "pink"):
            n = last - first if backend == "placo" else 500
            runs = [retarget(motion, robot, first, first + n, backend=backend, check_self_collisions=False)
                    for _ in range(3 if backend == "placo" else 1)]
            ik = statistics.median(QualityReport.from_dict(r.diagnostics).ik_frames_per_second for r in runs)
            t = best_of(lambda robot=robot, backend=backend, n=n: retarget(
                motion, robot, first, first + n, backend=backend, check_self_collisions=False), 1)
            print(f"{robot_name:>4} {backend:>5}: IK {ik:8.0f} frames/s; whole retarget (targets, IK, floor, quality "
                  f"report) {n / t:7.0f} frames/s over {n} frames")
    robot = load_robot("nao")
    fall = retarget_fall(motion, robot)  # the clip's first fall
    n = fall.last - fall.first
    t = best_of(lambda: retarget(motion, robot, fall.first, fall.last, check_self_collisions=True), 3)
    print(f"nao placo with the self-collision check, one fall ({n} frames): {n / t:.0f} frames/s")

    peaks = {}
    for n in (500, 1000, 2000):
        tracemalloc.start()
        retarget(motion, robot, 0, n, check_self_collisions=False)
        peaks[n] = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    slope_low = (peaks[1000] - peaks[500]) / 500
    slope_high = (peaks[2000] - peaks[1000]) / 1000
    print("peak Python memory of retargeting: " + ", ".join(f"{n} frames {p:.1f} MB" for n, p in peaks.items())
          + f"; {slope_high * 1000:.2f} MB per 1000 frames from 1000 to 2000 frames, {slope_low * 1000:.2f} from 500 "
          f"to 1000 (ratio {slope_high / max(slope_low, 1e-12):.2f}: linear growth is 1)")


if __name__ == "__main__":
    sys.exit(main())
