"""The time-step convergence study behind the default step: for each baseline (NAO and H1, hard floor and carpet,
pushed back and front, no reaction and limp), the damage at 2, 1, 0.5 and 0.25 ms. One rollout of a fall is not a
measurement (a 1 % change of the push moves one fall's f by tens of % at a coarse step), so each figure is the
median over five pushes (0.96-1.04 m/s). Writes docs/convergence.md; `--quick` runs the hard floor only."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

from retarget.damage.evaluate import evaluate_named
from retarget.io import write_text_atomic
from retarget.robots.model import load_robot
from retarget.robots.mujoco_model import DEFAULT_TIMESTEP
from retarget.sim.scenarios import scenario

STEPS = (0.002, 0.001, 0.0005, 0.00025)
PUSHES = (0.96, 0.98, 1.0, 1.02, 1.04)


def medians(robot, floor: str, direction: str, reaction: str, dt: float) -> tuple[float, float, float]:
    ds = [evaluate_named(robot, scenario(f"push-{direction}", floor=floor, timestep=dt, speed=s), reaction).damage
          for s in PUSHES]
    return tuple(float(np.median([getattr(d, k) for d in ds]))
                 for k in ("objective", "objective_unit_free", "impact_speed"))


def main() -> None:
    floors = ("hard",) if "--quick" in sys.argv else ("hard", "carpet")
    lines = ["# Time-step convergence", "", "Written by `benchmarks/bench_convergence.py`. Per baseline, the median "
             "over five pushes (0.96-1.04 m/s) of f, f* and the first-contact speed, as the difference from the "
             f"0.25 ms result; the default step is {DEFAULT_TIMESTEP * 1000:g} ms.", "",
             "| robot | floor | fall | reaction | "
             + " | ".join(f"{dt * 1000:g} ms: f / f* / speed" for dt in STEPS[:-1]) + " |",
             "|" + "---|" * (4 + len(STEPS) - 1)]
    for name, floor, direction, reaction in itertools.product(("nao", "h1"), floors, ("back", "front"),
                                                              ("hold", "limp")):
        robot = load_robot(name)
        m = {dt: medians(robot, floor, direction, reaction, dt) for dt in STEPS}
        ref = m[STEPS[-1]]
        cells = [" / ".join(f"{abs(v / r - 1) * 100:.1f} %" for v, r in zip(m[dt], ref)) for dt in STEPS[:-1]]
        lines.append(f"| {name} | {floor} | {direction} | {reaction} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    out = Path(__file__).resolve().parents[1] / "docs" / "convergence.md"
    write_text_atomic(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
