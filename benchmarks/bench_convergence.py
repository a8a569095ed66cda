"""The time-step convergence study behind the default step and the damage measures: for each baseline (NAO and H1,
hard floor and carpet, pushed back and front, no reaction and limp), the damage at 2, 1, 0.5 and 0.25 ms. One
rollout of a fall is not a measurement (a 1 % change of the push moves one fall's f by tens of % at a coarse step),
so each figure is the median over five pushes (0.96-1.04 m/s). Figures: f, f*, the first-contact speed, the
violation of the constraints, and every registered measure (10 ms floor force, 5 ms joint torque, gear load, time over
rating, the head's acceleration impulse and jerk at 500 fps, valuable-part hits). Writes docs/convergence.md and
docs/convergence.json, whose `converged` list (the measures within 5 % of the 0.25 ms result at the default step in
every baseline) is what `retarget.damage.measures.CONVERGED` must hold (tests/test_damage_model.py checks it): the
report compares falls only on those. `--quick` runs the hard floor only, and 1 / 0.5 / 0.25 ms."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

from retarget.damage.evaluate import evaluate_named
from retarget.damage.measures import MEASURES
from retarget.damage.report import DamageReport
from retarget.io import write_json_atomic, write_text_atomic
from retarget.robots.model import load_robot
from retarget.robots.mujoco_model import DEFAULT_TIMESTEP
from retarget.sim.scenarios import scenario

STEPS = (0.002, 0.001, 0.0005, 0.00025)
PUSHES = (0.96, 0.98, 1.0, 1.02, 1.04)
FIGURES = {  # column -> how to read it from a report
    "f": lambda d: d.objective,
    "f*": lambda d: d.objective_unit_free,
    "speed": lambda d: d.impact_speed,
    "violation": lambda d: d.feasibility.violation,
    **{m: (lambda d, m=m: d.measures.get(m)) for m in MEASURES},
}
TOLERANCE = 0.05  # a figure within 5 % of the 0.25 ms result at the default step is converged


def medians(robot, floor: str, direction: str, reaction: str, dt: float) -> dict[str, float]:
    """Per figure, its median over PUSHES of one baseline at step dt (s)."""
    ds: list[DamageReport] = [
        evaluate_named(robot, scenario(f"push-{direction}", floor=floor, timestep=dt, speed=s), reaction).damage
        for s in PUSHES]
    out = {}
    for k, get in FIGURES.items():
        values = [v for v in (get(d) for d in ds) if v is not None]
        out[k] = float(np.median(values)) if values else float("nan")
    return out


def deviation(v: float, ref: float) -> float:
    """|v / ref - 1| (0 where both are 0, inf where only the reference is; nan where either is missing)."""
    if v == ref:
        return 0.0
    return abs(v / ref - 1) if ref else float("inf")


def _off(v: float, ref: float) -> str:
    dev = deviation(v, ref)
    return "n/a" if not np.isfinite(dev) else f"{dev * 100:.1f} %"


def main() -> None:
    quick = "--quick" in sys.argv
    floors = ("hard",) if quick else ("hard", "carpet")
    steps = STEPS[1:] if quick else STEPS
    rows: dict[tuple, dict[float, dict[str, float]]] = {}
    for name, floor, direction, reaction in itertools.product(("nao", "h1"), floors, ("back", "front"),
                                                              ("hold", "limp")):
        robot = load_robot(name)
        rows[name, floor, direction, reaction] = m = {dt: medians(robot, floor, direction, reaction, dt)
                                                      for dt in steps}
        print(name, floor, direction, reaction, {k: round(v, 4) for k, v in m[DEFAULT_TIMESTEP].items()}, flush=True)
    lines = ["# Time-step convergence", "", "Written by `benchmarks/bench_convergence.py`. Per baseline, the median "
             "over five pushes (0.96-1.04 m/s) of each figure, as the difference from the 0.25 ms result; the "
             f"default step is {DEFAULT_TIMESTEP * 1000:g} ms. The floor force is a 10 ms moving average, "
             "joint torques 5 ms ones, the head is filmed at 500 fps and smoothed as `retarget track --smoother "
             "savgol` does (`retarget.damage.measures`). Floors: "
             f"{', '.join(floors)}{' (--quick)' if quick else ''}.", ""]
    for dt in steps[:-1]:
        lines += [f"## {dt * 1000:g} ms against 0.25 ms", "", "| robot | floor | fall | reaction | "
                  + " | ".join(FIGURES) + " |", "|" + "---|" * (4 + len(FIGURES))]
        for key, m in rows.items():
            lines.append("| " + " | ".join(key) + " | "
                         + " | ".join(_off(m[dt][k], m[steps[-1]][k]) for k in FIGURES) + " |")
        lines.append("")
    d = DEFAULT_TIMESTEP
    lines += ["## The figures at the default step", "", "| robot | floor | fall | reaction | " + " | ".join(FIGURES)
              + " |", "|" + "---|" * (4 + len(FIGURES))]
    lines += ["| " + " | ".join(key) + " | " + " | ".join(f"{m[d][k]:.4g}" for k in FIGURES) + " |"
              for key, m in rows.items()]
    devs = {k: [deviation(m[d][k], m[steps[-1]][k]) for m in rows.values()] for k in FIGURES}
    worst = {k: float("nan") if np.isnan(v).any() else max(v) for k, v in devs.items()}
    over = sorted(k for k, dev in worst.items() if not dev <= TOLERANCE)  # nan (not measured) is not converged
    within = sorted(k for k in MEASURES if k not in over)
    lines += ["", f"Not within {TOLERANCE:.0%} at the default step in every baseline: {', '.join(over) or 'none'}.",
              "", f"Registered measures within {TOLERANCE:.0%} in every baseline (the report compares falls on these "
              f"only, `retarget.damage.measures.CONVERGED`): {', '.join(within) or 'none'}."]
    docs = Path(__file__).resolve().parents[1] / "docs"
    write_text_atomic(docs / "convergence.md", "\n".join(lines) + "\n")
    write_json_atomic(docs / "convergence.json", {
        "default_step_s": DEFAULT_TIMESTEP, "reference_step_s": steps[-1], "tolerance": TOLERANCE,
        "floors": list(floors), "pushes_m_s": list(PUSHES), "quick": quick,
        "worst_deviation": {k: (v if np.isfinite(v) else None) for k, v in worst.items()},
        "converged": within, "not_converged": [k for k in over if k in MEASURES]})
    print("\n".join(lines))
    print(f"wrote {docs / 'convergence.md'} and convergence.json")


if __name__ == "__main__":
    main()
