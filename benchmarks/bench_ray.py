"""Benchmark: the Ray backend against the local threads on the same cores. Run `python benchmarks/bench_ray.py`.

1. Throughput: candidate falls (2 s at 1 ms, the search's scenario) rolled out and scored per second by one
   `Evaluator`, locally on N mujoco.rollout threads and on a Ray of N CPUs (batches of `--batch` candidates), for
   N = 1 and 2; the ratio ray / local is Ray's cost (below 1) or gain (above 1: the workers also score in
   parallel, where the local path scores in this process alone).
2. A sweep of 8 small cells (`--budget` evaluations of 1 s falls each, seeds 1..8) on Ray with 1 and 2 CPUs: its
   wall time and the parallel efficiency T1 / (2 T2) (1.0 is linear).

Ray starts here for each N (`ray.init(address="local", num_cpus=N)`), its workers warmed up first (their imports
and models built once, as on a cluster that runs hundreds of cells).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import ray
from bench_sim import interleaved  # benchmarks/ is on the path when run as a script

from retarget.design.backends import RayBackend
from retarget.design.optimizer import Evaluator, decode, design_from_sequence
from retarget.design.strategies import strategy_seeds
from retarget.design.sweep import load_spec, run_sweep
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario

SWEEP = """robots = ["nao"]
seeds = ["crouch"]
[[scenarios]]
name = "push-front"
after = 1.0
timestep = 0.002
[settings]
budget = {budget}
popsize = 8
seed = [1, 2, 3, 4, 5, 6, 7, 8]
"""


def throughput(cpus: int, n_candidates: int, batch: int, rounds: int) -> tuple[float, float]:
    """Candidates per second, local (`cpus` threads) and Ray (the running Ray, `batch` per task)."""
    nao = load_robot("nao")
    design = design_from_sequence(nao, strategy_seeds(nao, "front")["crouch"])
    rng = np.random.default_rng(0)
    cands = [decode(design, nao, rng.normal(0.0, 0.3, design.dim)) for _ in range(n_candidates)]
    scen = scenario("push-front", after=2.0, timestep=0.001)
    local = Evaluator(nao, [scen], nthread=cpus)
    on_ray = Evaluator(nao, [scen], backend=RayBackend(batch=batch))
    on_ray(cands[:batch * cpus])  # warm up: every worker imports, loads the robot, builds its trigger state
    assert local(cands[:4]) == on_ray(cands[:4])  # the same bits
    best = interleaved({"local": lambda: local(cands), "ray": lambda: on_ray(cands)}, rounds)
    return n_candidates / best["local"], n_candidates / best["ray"]


def sweep_seconds(budget: int, repeats: int) -> float:
    """Fastest wall time (s) of the 8-cell sweep on the running Ray, each time in a fresh folder."""
    best = float("inf")
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            spec_file = Path(tmp) / "sweep.toml"
            spec_file.write_text(SWEEP.format(budget=budget))
            t = time.perf_counter()
            results = run_sweep(load_spec(spec_file), Path(tmp) / "out", RayBackend())
            best = min(best, time.perf_counter() - t)
            assert all(r.status == "done" for r in results), [r.message for r in results]
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=int, default=64, help="candidates per evaluator call")
    ap.add_argument("--batch", type=int, default=16, help="candidates per Ray task")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (the fastest counts)")
    ap.add_argument("--budget", type=int, default=32, help="evaluations per sweep cell")
    ap.add_argument("--repeats", type=int, default=2, help="sweeps per CPU count (the fastest counts)")
    args = ap.parse_args()
    sweeps = {}
    for cpus in (1, 2):
        ray.init(address="local", num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        try:
            local, on_ray = throughput(cpus, args.candidates, args.batch, args.rounds)
            print(f"{cpus} core(s): local {local:.2f}, Ray {on_ray:.2f} candidate falls of 2 s at 1 ms per second "
                  f"(batches of {args.batch}); Ray / local {on_ray / local:.3f}; "
                  f"{1e3 / local * cpus:.0f} ms of one core per candidate (local)")
            sweeps[cpus] = sweep_seconds(args.budget, args.repeats)
            print(f"sweep of 8 cells × {args.budget + 1} evaluations on {cpus} Ray worker(s): {sweeps[cpus]:.1f} s")
        finally:
            ray.shutdown()
    print(f"parallel efficiency of the sweep, 1 → 2 workers: T1 / (2 T2) = {sweeps[1] / (2 * sweeps[2]):.3f}")


if __name__ == "__main__":
    main()
