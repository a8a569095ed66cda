"""The floor types measured: how deep each robot sinks at impact and at rest on each floor, after a backwards push
with no reaction. Writes docs/floors.md (the README quotes it)."""

from __future__ import annotations

import sys
from pathlib import Path

from retarget.io import write_text_atomic
from retarget.robots.model import load_robot
from retarget.robots.mujoco_model import FLOORS
from retarget.sim.result import floor_penetration
from retarget.sim.rollout import simulate
from retarget.sim.scenarios import scenario


def main() -> None:
    lines = ["# Floor types, measured", "", "Written by `benchmarks/bench_floors.py`: each robot pushed backwards "
             "(1.0 m/s) with no reaction, 3 s; the deepest floor penetration of any shape during the fall, and its "
             "mean over the last 0.1 s (lying at rest).", "",
             "| robot | floor | solref (s, -) | friction | impact penetration | at rest |", "|---|---|---|---|---|---|"]
    for name in ("nao", "h1"):
        robot = load_robot(name)
        for fl, p in FLOORS.items():
            res = simulate(robot, scenario("push-back", floor=fl, reaction="hold", after=3.0))
            T = len(res.times)
            impact = floor_penetration(res, range(0, T, 4)).max()
            rest = floor_penetration(res, range(T - int(0.1 / res.meta["timestep_s"]), T, 10)).mean()
            lines.append(f"| {name} | {fl} | {p.solref} | {p.friction} | {impact * 1000:.1f} mm "
                         f"| {rest * 1000:.2f} mm |")
            print(lines[-1], flush=True)
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "docs" / "floors.md"
    write_text_atomic(out, "\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
