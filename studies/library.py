"""Benchmark: the fall library on NAO and H1, built from the case study's designs (docs/case_study/<robot>/*/search).

For each robot: the runtime's cost per control step on one core (before a fall: the detector; during one: the
playback), and a full `library evaluate` (36 directions x 3 strengths x 2 floors by default, the runtime in the
simulated loop, against no reaction and each single fall) timed on this machine's cores. Writes
docs/library/<robot>/ (evaluation.json, evaluation.md, polar.png) and docs/library/summary.md, which the README
quotes through benchmarks/readme_figures.py; a run of some robots (`--robots nao`) replaces their rows of the two
tables and keeps the others'.

    python studies/library.py [--robots nao h1] [--directions 36] [--strengths 0.7 1 1.3]
    python studies/library.py --replot   # evaluation.md and polar.png again from evaluation.json
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from study_common import ROOT  # studies/ is on the path when run as a script

from retarget.io import provenance, write_text_atomic
from retarget.library.evaluate import STRENGTHS, evaluate_library
from retarget.library.library import build_library, save_library
from retarget.library.report import load_evaluation, write_evaluation
from retarget.library.runtime import FallRuntime
from retarget.robots.model import load_robot

DOCS = ROOT / "docs" / "library"
TARGET_STEP_S = 1e-4  # the issue's: 0.1 ms per control step in Python on one core


def step_cost(lib, n: int = 20000) -> tuple[float, float]:
    """Seconds per `FallRuntime.step` before a fall (upright samples) and while one plays."""
    rt = FallRuntime(lib)
    upright, gyro = [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    t0 = time.perf_counter()
    for k in range(n):
        rt.step(0.01 * k, upright, gyro)
    before = (time.perf_counter() - t0) / n
    a = math.radians(30.0)
    lean = [math.cos(a / 2), 0.0, math.sin(a / 2), 0.0]
    rt.step(0.0, lean, gyro)
    t0 = time.perf_counter()
    for k in range(n):
        rt.step(rt.start + 3.0 * k / n, lean, gyro)
    return before, (time.perf_counter() - t0) / n


PERIODS = (None, 0.002, 0.005, 0.01)  # s: the control loops a design is played under (None: every 0.5 ms step)


def control_sensitivity(robot, lib) -> list[str]:
    """Table rows: f* of each fall of the library in its own direction's nominal push, played under each control
    loop of PERIODS (the detector and the targets updated only every period, held in between)."""
    from retarget.damage.score import score
    from retarget.sim.rollout import simulate
    from retarget.sim.scenarios import scenario

    rows = []
    for f in lib.falls:
        fs = [score(simulate(robot, scenario(f"push-{f.name}", control_period=p, detector=lib.detector),
                             f.sequence), robot).objective_unit_free for p in PERIODS]
        rows.append(f"| {robot.name} | {f.name} | " + " | ".join(f"{v:.4f}" for v in fs)
                    + f" | {100 * (fs[-1] / fs[0] - 1):+.0f} % |")
    return rows


def kept_rows(page: Path, robots: list[str]) -> list[str]:
    """The table rows of `page` (a page this script wrote) for the robots other than `robots`: a run of some robots
    replaces their rows and keeps the others'."""
    if not page.is_file():
        return []
    return [line for line in page.read_text().splitlines()
            if line.startswith("| ") and not line.startswith("| robot ")
            and row_robot(line) not in robots]


def row_robot(row: str) -> str:
    """The robot named in a table row's first cell."""
    return row.split("|")[1].strip()


def order(robot: str) -> tuple[bool, str]:
    """The NAO first, then the other robots by name."""
    return robot != "nao", robot


def by_robot(table: list[str]) -> list[str]:
    """A table (header and separator, then rows) with its rows in `order` of their robot, each robot's in turn."""
    return table[:2] + sorted(table[2:], key=lambda r: order(row_robot(r)))


def _fmt(r: dict) -> str:
    return " / ".join("—" if r[k] is None else f"{r[k]:.2f}" for k in ("min", "median", "max"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=["nao", "h1"])
    parser.add_argument("--directions", type=int, default=36)
    parser.add_argument("--strengths", type=float, nargs="+", default=list(STRENGTHS))
    parser.add_argument("--floors", nargs="+", default=["hard", "carpet"])
    parser.add_argument("--replot", action="store_true", help="rewrite the pages and plots from evaluation.json")
    args = parser.parse_args()
    if args.replot:
        for name in args.robots:
            ev, prov = load_evaluation(DOCS / name / "evaluation.json")
            write_evaluation(ev, DOCS / name, prov)
            print(f"rewrote {DOCS / name}")
        return
    rows = ["| robot | pushes scored | ratio with the library, min / median / max | interpolating between neighbours "
            "instead | best single fall: ratio min / median / max | worst direction (median ratio) | valuable part on "
            "the floor | feasible: library / no reaction / best single fall | library feasible wherever another "
            "is | library ranks above no reaction | evaluate "
            f"time ({os.cpu_count()} cores) | runtime step before / during a fall |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    sensitivity = ["| robot | fall | f* every step (0.5 ms) | 2 ms loop | 5 ms loop | 10 ms loop | 10 ms against every "
                   "step |", "|---|---|---|---|---|---|---|"]
    rows += kept_rows(DOCS / "summary.md", args.robots)
    sensitivity += kept_rows(DOCS / "control_period.md", args.robots)
    for name in args.robots:
        robot = load_robot(name)
        designs = {d: ROOT / "docs" / "case_study" / name / d / "search" for d in ("front", "left", "back", "right")}
        lib = build_library(name, robot.joint_names, designs)
        save_library(lib, DOCS / name / "library.json")
        sensitivity += control_sensitivity(robot, lib)
        before, during = step_cost(lib)
        t0 = time.perf_counter()
        ev = evaluate_library(robot, lib, directions=args.directions, strengths=args.strengths, floors=args.floors,
                              workers=os.cpu_count() or 1,
                              progress=lambda done, n, robot=name: print(f"\r{robot}: {done} / {n} pushes", end="",
                                                                         flush=True))
        seconds = time.perf_counter() - t0
        print()
        write_evaluation(ev, DOCS / name, provenance(directions=args.directions, strengths=args.strengths,
                                                      floors=args.floors, evaluate_seconds=seconds))
        s = ev.summary
        worst = s["worst_direction_deg"]
        c = s["constraints"]
        n = c["judged"]
        rows.append(f"| {name} | {s['scored']} / {s['cases']} | {_fmt(s['library'])} | {_fmt(s['other_mode'])} | "
                    f"{ev.best_single}: "
                    f"{_fmt(s['best_single'])} | {worst:g} deg ({s['per_direction_median'][worst]:.2f}) | "
                    f"{s['valuable_on_floor']} / {s['cases']} | {c['library_feasible']} / "
                    f"{c['no_reaction_feasible']} / {c['best_single_feasible']} of {n} | "
                    f"{c['feasible_where_any_is']} / {n} | "
                    f"{c['above_no_reaction']} / {n} | "
                    f"{seconds:.0f} s | {before * 1e6:.1f} / {during * 1e6:.1f} µs (target < "
                    f"{TARGET_STEP_S * 1e6:.0f}) |")
        print(rows[-1])
    rows, sensitivity = by_robot(rows), by_robot(sensitivity)
    text = "\n".join(["# Fall libraries, evaluated", "",
                      "Written by `studies/library.py`: each robot's library holds the case study's four "
                      f"designs; pushes from {args.directions} directions x strengths {args.strengths} x floors "
                      f"{args.floors}, the runtime in the simulated loop; ratios f*(no reaction) / f*; each fall "
                      "judged constraints first (`retarget.damage.feasibility`: feasible, then f*) as every comparison "
                      "of falls is; the best single fall is the library fall with the highest median ratio "
                      "when played whatever the direction. Runtime step: Python, one core.", "", *rows, "",
                      *(f"- {n}: [evaluation]({n}/evaluation.md), ![{n} polar plot]({n}/polar.png)"
                        for n in dict.fromkeys(map(row_robot, rows[2:]))), ""])
    write_text_atomic(DOCS / "summary.md", text)
    print(text)
    control = "\n".join(["# A design's damage under the robot's control loop", "",
                          "Written by `studies/library.py`: each library fall in its own direction's nominal "
                          "push (1 m/s, hard floor), the detector and the servo targets updated every step or only "
                          "every 2, 5 or 10 ms (held in between), as on a robot whose loop runs at that rate.", "",
                          *sensitivity, ""])
    write_text_atomic(DOCS / "control_period.md", control)
    print(control)


if __name__ == "__main__":
    sys.exit(main())
