"""What the benchmarks share: timing helpers and the checkout's commit. Each benchmark imports it from its own folder
(the script's folder is on the path when it runs as `python benchmarks/bench_X.py`); no benchmark imports another or
the tests."""

from __future__ import annotations

import statistics
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def commit() -> str:
    """The checkout's commit, with '+ uncommitted changes' where the working tree differs from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return head + (" + uncommitted changes" if dirty else "")


def timed(fn, n: int) -> float:
    """Median wall time (s) of n calls."""
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def interleaved(fns: dict, n: int) -> dict:
    """Fastest wall time (s) of each function over n rounds that call them in turn: on a machine whose speed
    drifts (a shared virtual machine), the ratio of two such minima is steadier than that of two medians
    taken one after the other."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(n):
        for k, fn in fns.items():
            t = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t)
    return best
