"""Regenerate the figures the README and the documentation pages quote, between their `<!-- NAME:start -->` /
`<!-- NAME:end -->` markers (each block lives in one file: README.md or a page under docs/):
the demo's output (demo), the baseline falls (baselines), the floors (floors, from docs/floors.md), the time-step
study (convergence, from docs/convergence.md), retargeting with the floor in the IK (retarget_floor, from
docs/retarget_floor.md), the design parameterisations (parameterization, from docs/parameterization.md), the
search's samples of the uncertainty set (sample, from docs/sample.md), the time to a design (time_to_design, from
docs/time_to_design.md), the bound on the case study's goal (reachability, from docs/reachability/summary.md), the
fall libraries (library, from docs/library/summary.md), the designs under a control loop (control_period, from
docs/library/control_period.md) and the design goal's parts met per robot and direction (goal, from the case study's
docs/case_study/summary.json rows, `retarget.design.goal`), and each case-study fall before this round's score and
now (changes, from the same rows). Run benchmarks/bench_floors.py, bench_convergence.py,
bench_retarget_floor.py, bench_design.py --only-cli and studies/parameterization.py, sample.py, reachability.py,
library.py and case_study.py first when the model changed; the case study also fills its own page's block.

    python benchmarks/readme_figures.py [--skip-demo]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from retarget.damage.evaluate import evaluate_named
from retarget.design.goal import DAMAGE_FRACTION, PART_NAMES, goal_cell
from retarget.io import write_text_atomic
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario

ROOT = Path(__file__).resolve().parents[1]


def pages() -> list[Path]:
    """The files that may hold blocks: the README and every documentation page."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]


def replace_block(text: str, name: str, body: str) -> str:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    if start not in text or end not in text:
        raise SystemExit(f"no {start} ... {end} block")
    head, rest = text.split(start, 1)
    return head + start + "\n" + body.rstrip() + "\n" + rest[rest.index(end):]


def update(name: str, body: str) -> Path:
    """Replace block `name` in the one file that holds it; return that file."""
    holders = [p for p in pages() if f"<!-- {name}:start -->" in p.read_text()]
    if len(holders) != 1:
        raise SystemExit(f"block {name!r} is in {len(holders)} files ({', '.join(map(str, holders))}): "
                         "it must be in one")
    write_text_atomic(holders[0], replace_block(holders[0].read_text(), name, body))
    return holders[0]


def demo_block() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        res = subprocess.run([sys.executable, "-m", "retarget.cli", "demo", "-o", tmp], capture_output=True, text=True,
                             check=True)
    lines = res.stdout.splitlines()
    # the search's line (without its cost parts), the verdict in words and the warnings; the per-fall lines after
    # "in <scenario>:" repeat the verdict's figures; the design goal's lines ("Goal ...") are left out (the README's
    # length: the goal table is the goal block)
    first = next(k for k, ln in enumerate(lines) if ln.startswith("best start"))
    falls = next(k for k, ln in enumerate(lines) if k > first and ln.startswith("in ") and ln.endswith(":"))
    keep = [lines[first].split("; cost parts")[0], *(ln for ln in lines[first + 1:falls] if not ln.startswith("Goal")),
            *(ln for ln in lines[falls:] if ln.startswith("WARNING"))]
    return "```\n" + "\n".join(textwrap.fill(ln, 116, subsequent_indent="  ") for ln in keep) + "\n```"


def baselines_block() -> str:
    lines = ["| robot | floor | fall | reaction | f | f* | first contact | impact speed | valuable parts on the "
             "floor |", "|---|---|---|---|---|---|---|---|---|"]
    for name in ("nao", "h1"):
        robot = load_robot(name)
        for floor in ("hard", "carpet"):
            for direction in ("back", "front", "left", "right"):
                for reaction in ("hold", "limp"):
                    d = evaluate_named(robot, scenario(f"push-{direction}", floor=floor), reaction).damage
                    parts = ", ".join(c.part for c in d.valuable_contacts) or "none"
                    label = "no reaction" if reaction == "hold" else "limp"
                    lines.append(f"| {name} | {floor} | {direction} | {label} | {d.objective:.3f} | "
                                 f"{d.objective_unit_free:.4f} | {d.first_contact} | "
                                 f"{d.impact_speed:.2f} m/s | {parts} |")
    return "\n".join(lines)


def goal_block(summary: Path) -> str:
    """Per robot (a row) and fall direction (a column), the design goal's parts met or not with their figures
    (`goal_cell`), from the case study's rows (`summary`, its summary.json: each row's "design_goal"; "not checked"
    where a row has none, or where there is no file)."""
    rows = json.loads(summary.read_text())["rows"] if summary.is_file() else []
    goals = {(r["robot"], r["fall"]): r.get("design_goal") for r in rows}
    robots = list(dict.fromkeys(robot for robot, _ in goals)) or ["nao", "h1"]
    directions = ("front", "back", "left", "right")
    legend = (f"the design goal (case study): (a) {PART_NAMES['a']} (variants where it is / where one is; all but "
              f"one asked), (b) {PART_NAMES['b']} (f* and the converged ones; variants where it is / all), (c) "
              f"f*(design) / f*(best baseline) in the median variant (at most {DAMAGE_FRACTION:g} asked)")
    return "\n".join([f"| {legend} | " + " | ".join(directions) + " |", "|---" * (len(directions) + 1) + "|",
                      *(f"| {robot} | " + " | ".join(goal_cell(goals.get((robot, d))) for d in directions) + " |"
                        for robot in robots)])


def changes_block(summary: Path) -> str:
    """Per case-study fall, its design before this round's score and now (`studies/case_study.py`'s rows: "before"
    holds the figures of the score before the round, merged impulse windows and no constraints)."""
    rows = json.loads(summary.read_text())["rows"] if summary.is_file() else []
    out = ["| robot | fall | before: ratio nominal / median (valuable parts down) | now: feasible, nominal / variants "
           "| now: ratio nominal / median (valuable parts down) | now: ranks above the best baseline (nominal) |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        b = r.get("before") or {}
        was = (f"{b['ratio']:.2f} / {b['median']:.2f} ({', '.join(b.get('low_valuable') or []) or 'none'})"
               if b.get("ratio") and b.get("median") else "—")
        out.append(f"| {r['robot']} | {r['fall']} | {was} | {'yes' if r['feasible']['design'] else 'no'} / "
                   f"{r['feasible_variants']} of {r['spread']['n']} | {r['ratio']:.2f} / {r['spread']['median']:.2f} "
                   f"({', '.join(r['low_valuable']) or 'none'}) | {r['best_baseline']}: "
                   f"{'yes' if r['above_best_baseline'] else 'no'} |")
    return "\n".join(out)


def table_of(doc: Path) -> str:
    """The Markdown tables of a page (every run of lines starting with "|"), separated by a blank line."""
    tables, run = [], []
    for ln in [*doc.read_text().splitlines(), ""]:
        if ln.startswith("|"):
            run.append(ln)
        elif run:
            tables.append("\n".join(run))
            run = []
    return "\n\n".join(tables)


def main() -> None:
    docs = ROOT / "docs"
    blocks = {
        "baselines": baselines_block,
        "floors": lambda: table_of(docs / "floors.md"),
        "convergence": lambda: table_of(docs / "convergence.md"),
        "retarget_floor": lambda: table_of(docs / "retarget_floor.md"),
        "parameterization": lambda: table_of(docs / "parameterization.md"),
        "sample": lambda: table_of(docs / "sample.md"),
        "time_to_design": lambda: table_of(docs / "time_to_design.md"),
        # the bound, not every row
        "reachability": lambda: table_of(docs / "reachability" / "summary.md").split("\n\n")[-1],
        "library": lambda: table_of(docs / "library" / "summary.md"),
        "control_period": lambda: table_of(docs / "library" / "control_period.md"),
        "goal": lambda: goal_block(docs / "case_study" / "summary.json"),
        "changes": lambda: changes_block(docs / "case_study" / "summary.json"),
    }
    if "--skip-demo" not in sys.argv:
        blocks = {"demo": demo_block, **blocks}
    for name, make in blocks.items():
        print(f"updated {name} in {update(name, make()).relative_to(ROOT)}")


if __name__ == "__main__":
    main()
