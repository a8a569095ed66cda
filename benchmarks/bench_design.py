"""Benchmark: candidate falls (3 s) evaluated per second by the optimizer's evaluator on this machine, how many
evaluations a run needs to reach 90 % of its final improvement, and the time to a design with the command's defaults
(`retarget optimize --robot R --scenario push-D`: the search, the verdict over the uncertainty set and the report;
target: under 2 minutes on 2 cores), written to docs/time_to_design.md (the README quotes it through
benchmarks/readme_figures.py). Run `python benchmarks/bench_design.py [--only-cli]`."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_common import interleaved  # benchmarks/ is on the path when run as a script

from retarget.design.optimizer import Evaluator, decode, design_from_sequence, evaluations_to_fraction, optimize
from retarget.io import provenance, write_text_atomic
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario


def time_to_design(robot: str, direction: str) -> float:
    """Wall seconds of `retarget optimize` with its defaults for one robot and direction (a fresh output folder)."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "retarget.cli", "optimize", "--robot", robot, "--scenario",
                        f"push-{direction}", "-o", out], check=True, capture_output=True)
        return time.perf_counter() - t


DOC = Path(__file__).resolve().parents[1] / "docs" / "time_to_design.md"
CLI_CASES = (("nao", "front"), ("h1", "front"))
TARGET_S = 90.0  # s: the target for a design with the defaults on 2 cores


def write_times(times: dict[tuple[str, str], float]) -> None:
    """docs/time_to_design.md: the time to a design per robot and direction, against the target."""
    v = provenance(None)["versions"]
    lines = ["# Time to a design with the defaults", "",
             f"Written by `benchmarks/bench_design.py` (retarget {v.get('retarget', '?')}, mujoco "
             f"{v.get('mujoco', '?')}): the wall time of `retarget optimize --robot R --scenario push-D` with its "
             "defaults (the search's 300 candidates, the verdict over the uncertainty set, the report), 2 cores.", "",
             "| robot | fall | time to a design | target | met |", "|---|---|---|---|---|"]
    lines += [f"| {robot} | {direction} | {t:.0f} s | < {TARGET_S:.0f} s | {'yes' if t < TARGET_S else '**no**'} |"
              for (robot, direction), t in times.items()]
    write_text_atomic(DOC, "\n".join(lines) + "\n")


def main(budget: int = 600) -> None:
    times = {}
    for robot, direction in CLI_CASES:
        times[(robot, direction)] = time_to_design(robot, direction)
        print(f"time to a design, `retarget optimize --robot {robot} --scenario push-{direction}` (defaults): "
              f"{times[(robot, direction)]:.0f} s (target < {TARGET_S:.0f} s)", flush=True)
    write_times(times)
    if "--only-cli" in sys.argv:
        return
    nao = load_robot("nao")
    seq = retarget_file(shipped_clip(), nao, check_self_collisions=False)
    scen = scenario("push-front", after=2.7)  # 3-second falls
    design = design_from_sequence(nao, seq)
    rng = np.random.default_rng(0)
    cands = [decode(design, nao, rng.normal(0, 0.5, design.dim)) for _ in range(18)]  # one CMA-ES generation
    evs = {nthread: Evaluator(nao, [scen], nthread=nthread) for nthread in (1, 2)}
    best = interleaved({n: (lambda ev=ev: ev(cands)) for n, ev in evs.items()}, 5)
    for nthread, el in best.items():
        print(f"{nthread} thread(s): {len(cands) / el:.1f} candidate falls of 3 s simulated and scored per second "
              f"(fastest of 5 generations of {len(cands)})")
    print(f"2 threads / 1 thread: {best[1] / best[2]:.2f} x")
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        res = optimize(nao, seq, [scen], out, budget=budget, seed=1, resume=False)
        el = time.perf_counter() - t
    n90 = evaluations_to_fraction(res.history, 0.9)
    print(f"optimize, NAO push-front from the CMU seed, {res.evaluations} evaluations in {el:.0f} s "
          f"({res.evaluations / el:.1f} per s): cost {res.seed_cost:.2f} → {res.best_cost:.2f}; 90 % of the "
          f"improvement after {n90} evaluations")


if __name__ == "__main__":
    main()
