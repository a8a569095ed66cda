"""The baselines a team would otherwise run, measured (retarget.sim.reactions; docs/design.md "Baselines"): for the NAO
and the H1 pushed front, back, left and right, f* and the constraints (`DamageReport.feasibility`) of no reaction
(hold), limp, B-Human's FallEngine (bhuman) and NAOqi's fall manager (naoqi) at the nominal push, and f*(no
reaction) / f* over the uncertainty set (min / median / max). Prints the table and writes docs/baselines.md.

    python benchmarks/bench_baselines.py            # about 3 minutes on two cores
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from bench_common import commit  # benchmarks/ is on the path when run as a script

from retarget.damage.evaluate import BASELINE_LABELS
from retarget.damage.feasibility import CONSTRAINTS
from retarget.damage.spread import spreads
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario
from retarget.sim.uncertainty import uncertainty_set

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "baselines.md"
ROBOTS = ("nao", "h1")
DIRECTIONS = ("front", "back", "left", "right")
FALLS = ("limp", "bhuman", "naoqi")  # besides no reaction (hold), the baseline of every ratio
SHORT = {"valuable_speed": "valuable part", "impact_speed": "impact speed", "joint_range": "joint range",
         "limit_torque": "limit torque", "overload": "overload"}


def _row(robot: str, direction: str, name: str, nominal, spread) -> str:
    """One table row: the fall's nominal f*, its ratio to no reaction, its constraints, and the set's ratios."""
    d, fe = nominal, nominal.feasibility
    broken = ", ".join(SHORT[k] for k in CONSTRAINTS if not fe.holds[k]) or "none"
    down = ", ".join(fe.valuable_parts_down) or "none"
    if spread is None:
        ratio, over = "1", "—"
    else:
        r = spread.ratio_unit_free
        ratio = f"{spread.baselines[0].objective_unit_free / d.objective_unit_free:.2f}"
        over = f"{r.min:.2f} / {r.median:.2f} / {r.max:.2f}"
    return (f"| {robot} | {direction} | {BASELINE_LABELS[name]} | {d.objective_unit_free:.3f} | {ratio} | "
            f"{'yes' if fe.feasible else 'no'} | {fe.violation:.2f} | {broken} | {down} | {over} |")


def main() -> None:
    start = time.perf_counter()
    lines = ["| robot | fall | reaction | f* | f*(no reaction) / f* | feasible | violation | constraints broken | "
             "valuable parts on the floor | ratio over the set (min / median / max) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    n_variants = 0
    best = []
    for name in ROBOTS:
        robot = load_robot(name)
        for direction in DIRECTIONS:
            scen = scenario(f"push-{direction}")
            variants = uncertainty_set(scen)
            n_variants = len(variants)
            got = spreads(robot, scen, {f: f for f in FALLS}, baseline="hold", variants=variants)
            hold = got[FALLS[0]].baselines[0]  # the nominal variant comes first
            rows = [("hold", hold, None)] + [(f, got[f].falls[0], got[f]) for f in FALLS]
            lines += [_row(name, direction, f, d, s) for f, d, s in rows]
            # constraints first, then f*: the order every ranking of falls uses
            pick = min(rows, key=lambda x: (x[1].feasibility.violation, x[1].objective_unit_free))
            best.append(f"- {name} {direction}: {BASELINE_LABELS[pick[0]]}")
            print("\n".join(lines[-4:]), flush=True)
    took = time.perf_counter() - start
    page = [
        "# Baselines, measured",
        "",
        "Written by `python benchmarks/bench_baselines.py` (the reactions: docs/design.md, \"Baselines\"; "
        "`retarget.sim.reactions`).",
        f"Commit {commit()}; the default scenarios (push 1 m/s at the torso, hard floor, 0.5 ms step, 2.5 s "
        f"after the reaction starts); the ratio over the set is f*(no reaction) / f* in each of the uncertainty "
        f"set's {n_variants} variants (`retarget.sim.uncertainty`; B-Human's events measured again in each). "
        f"{took:.0f} s on this machine.",
        "",
        "f* is the unit-free damage (lower is less damage); a ratio above 1 is less damage than not reacting. "
        "A fall is feasible when it keeps every constraint (valuable parts' landing speed, impact speeds, joint "
        "ranges, torque on a range limit, servos held over their rating); the violation is their unit-free sum, "
        "and falls rank by it first.",
        "",
        *lines,
        "",
        "Best by constraints first, then f*, at the nominal push:",
        "",
        *best,
        "",
    ]
    PAGE.write_text("\n".join(page))
    print(f"\n{took:.0f} s; written {PAGE.relative_to(ROOT)}", file=sys.stderr)


if __name__ == "__main__":
    main()
