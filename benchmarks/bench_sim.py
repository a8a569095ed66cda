"""Benchmark: one NAO fall simulated and scored (x real time), batch throughput on 1 and 2 threads, the cost of the
damage sensors and scoring over a bare `mujoco.rollout` of the same model, and the search's falls per second on one
core with every step simulated and stopped at rest (`simulate_jobs`' `stop_at_rest`, the NAO and the H1, the
strategy seeds). Prints its figures and the ratios measured in the same run; run `python benchmarks/bench_sim.py`
(`--rest` for the last part only)."""

from __future__ import annotations

import sys

import mujoco
import mujoco.rollout
import numpy as np
from bench_common import interleaved, timed  # benchmarks/ is on the path when run as a script

from retarget.damage.score import score
from retarget.design.optimizer import DEFAULT_PARAMETERIZATION, decode, design_from_sequence
from retarget.design.strategies import strategy_seeds
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.robots.mujoco_model import build_spec
from retarget.sim.rollout import reaction_controls, run_to_trigger, simulate, simulate_batch
from retarget.sim.scenarios import scenario


def bare_model(robot) -> mujoco.MjModel:
    """The same model without any sensor and without energy computation."""
    spec = build_spec(robot)
    for s in list(spec.sensors):
        spec.delete(s)
    spec.option.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    return spec.compile()


SEARCH_SIGMA = 0.3  # the search's first step size (`retarget.design.optimizer.optimize`'s sigma0)


def candidates(robot, direction: str, kind: str) -> list:
    """The falls timed: "seeds", the eight strategy seeds; "search", eight candidates a search around the crouch seed
    samples first (its default design space, steps of SEARCH_SIGMA, a fixed random seed)."""
    seeds = strategy_seeds(robot, direction)
    if kind == "seeds":
        return list(seeds.values())
    design = design_from_sequence(robot, seeds["crouch"], parameterization=DEFAULT_PARAMETERIZATION,
                                  direction=direction)
    rng = np.random.default_rng(0)
    return [decode(design, robot, rng.normal(0.0, SEARCH_SIGMA, design.dim)) for _ in range(8)]


def falls_per_core(robot_name: str, direction: str, kind: str = "seeds", rounds: int = 3) -> float:
    """Prints the falls of `candidates` (push-`direction`, one trigger state) rolled out and scored per second on one
    thread, every step simulated and stopped at rest, the two run in turn (`interleaved`), and returns their ratio
    (stopped / every step, simulated and scored)."""
    robot = load_robot(robot_name)
    scen = scenario(f"push-{direction}")
    pre = run_to_trigger(robot, scen)
    seqs = candidates(robot, direction, kind)

    def sim(stop: bool) -> list:
        return simulate_batch(robot, scen, seqs, nthread=1, pre=pre, stop_at_rest=stop)

    best = interleaved({"sim": lambda: sim(False), "sim rest": lambda: sim(True),
                        "both": lambda: [score(r, robot) for r in sim(False)],
                        "both rest": lambda: [score(r, robot) for r in sim(True)]}, rounds)
    rate = {k: len(seqs) / t for k, t in best.items()}
    print(f"{robot_name} push-{direction}, {len(seqs)} {kind}, 1 thread: simulated {rate['sim']:.1f} -> "
          f"{rate['sim rest']:.1f} falls/s ({rate['sim rest'] / rate['sim']:.2f} x stopped at rest); simulated and "
          f"scored {rate['both']:.1f} -> {rate['both rest']:.1f} falls/s ({rate['both rest'] / rate['both']:.2f} x)")
    return rate["both rest"] / rate["both"]


def rest_gain() -> None:
    """The stop at rest's gain per core over both robots and directions (`falls_per_core`): the strategy seeds, which
    come to rest a second or two before their span ends, and a search's candidates, whose targets move to their end."""
    for kind in ("seeds", "search"):
        ratios = [falls_per_core(r, d, kind) for r in ("nao", "h1") for d in ("front", "back")]
        print(f"stop at rest, {kind}: falls/s per core simulated and scored {min(ratios):.2f}-{max(ratios):.2f} x")


def main() -> None:
    if "--rest" in sys.argv:
        rest_gain()
        return
    nao = load_robot("nao")
    seq = retarget_file(shipped_clip(), nao, check_self_collisions=False)
    scen = scenario("push-front", after=2.7)  # a 3-second fall: 0.3 s to the trigger + 2.7 s
    res = simulate(nao, scen, seq)
    sim_s = res.times[-1]
    t = timed(lambda: score(simulate(nao, scen, seq), nao), 15)
    t_min = interleaved({"fall": lambda: score(simulate(nao, scen, seq), nao)}, 15)["fall"]
    print(f"one NAO fall ({sim_s:.2f} s simulated, {len(res.times)} steps of {res.meta['timestep_s'] * 1000:g} ms) "
          f"simulated and scored in {t * 1000:.1f} ms median, {t_min * 1000:.1f} ms fastest: {sim_s / t:.1f} x "
          f"real time (fastest {sim_s / t_min:.1f} x; target 40 x)")

    pre = run_to_trigger(nao, scen)
    after = sim_s - pre.start_time
    seqs = [seq] * 32
    rates = {}
    for nthread in (1, 2):
        t = timed(lambda nthread=nthread: simulate_batch(nao, scen, seqs, nthread=nthread, pre=pre), 3)
        rates[nthread] = len(seqs) * after / t
        print(f"batch of {len(seqs)} candidates from one trigger state, {nthread} thread(s): "
              f"{rates[nthread]:.0f} simulated s per wall s ({len(seqs) / t:.1f} candidates of {after:.2f} s per s)")
    print(f"2 threads / 1 thread: {rates[2] / rates[1]:.2f} x (target 1.7 x)")
    t_score = timed(lambda: [score(r, nao) for r in simulate_batch(nao, scen, seqs, nthread=2, pre=pre)], 3)
    print(f"batch of {len(seqs)} simulated and scored on 2 threads: {len(seqs) / t_score:.1f} candidates per s")

    # overhead: bare rollout vs the full model's rollout plus scoring, same start state and controls
    full = pre.model
    bare = bare_model(nao)
    controls = reaction_controls(nao, full, scen, [seq], pre.target0)
    n = controls.shape[1]
    state0, warm = pre.state[None], pre.warmstart[None]

    def roll(model):
        return mujoco.rollout.rollout(model, [mujoco.MjData(model)], state0, controls, nstep=n, initial_warmstart=warm)

    one = simulate_batch(nao, scen, [seq], nthread=1, pre=pre)[0]
    best = interleaved({"bare": lambda: roll(bare), "full": lambda: roll(full), "score": lambda: score(one, nao)}, 30)
    t_bare, t_full, t_sc = best["bare"], best["full"], best["score"]
    print(f"bare rollout {t_bare * 1000:.1f} ms; with damage sensors {t_full * 1000:.1f} ms "
          f"(+{(t_full / t_bare - 1) * 100:.1f} %); scoring {t_sc * 1000:.1f} ms; sensors + scoring "
          f"+{((t_full + t_sc) / t_bare - 1) * 100:.1f} % over the bare rollout (target <= 15 %)")
    assert np.isfinite(one.sensordata).all()
    rest_gain()


if __name__ == "__main__":
    main()
