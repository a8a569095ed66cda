"""Regenerate the figures the README quotes, between its `<!-- NAME:start -->` / `<!-- NAME:end -->` markers:
the demo's output (demo), the baseline falls (baselines), the floors (floors, from docs/floors.md), the time-step
study (convergence, from docs/convergence.md), retargeting with the floor in the IK (retarget_floor, from
docs/retarget_floor.md), the design parameterisations (parameterization, from docs/parameterization.md), the
search's samples of the uncertainty set (sample, from docs/sample.md), the time to a design (time_to_design, from
docs/time_to_design.md), the bound on the case study's goal (reachability, from docs/reachability/summary.md), the
fall libraries (library, from docs/library/summary.md) and the designs under a control loop (control_period, from
docs/library/control_period.md). Run benchmarks/bench_floors.py, bench_convergence.py, bench_retarget_floor.py,
bench_parameterization.py, bench_sample.py, bench_design.py --only-cli, bench_reachability.py and bench_library.py
first when the model changed; the case study (examples/case_study.py) fills its own section.

    python benchmarks/readme_figures.py [--skip-demo]
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from retarget.damage.evaluate import evaluate_named
from retarget.io import write_text_atomic
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario

ROOT = Path(__file__).resolve().parents[1]


def replace_block(text: str, name: str, body: str) -> str:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    if start not in text or end not in text:
        raise SystemExit(f"README.md has no {start} ... {end} block")
    head, rest = text.split(start, 1)
    return head + start + "\n" + body.rstrip() + "\n" + rest[rest.index(end):]


def demo_block() -> str:
    with tempfile.TemporaryDirectory() as tmp:
        res = subprocess.run([sys.executable, "-m", "retarget.cli", "demo", "-o", tmp], capture_output=True, text=True,
                             check=True)
    keep = [ln for ln in res.stdout.splitlines()
            if ln.strip().startswith(("no reaction:", "start:", "designed:", "WARNING")) or "over 13 variants" in ln]
    return "```\n" + "\n".join(keep) + "\n```"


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
    readme = ROOT / "README.md"
    text = readme.read_text()
    if "--skip-demo" not in sys.argv:
        text = replace_block(text, "demo", demo_block())
    text = replace_block(text, "baselines", baselines_block())
    text = replace_block(text, "floors", table_of(ROOT / "docs" / "floors.md"))
    text = replace_block(text, "convergence", table_of(ROOT / "docs" / "convergence.md"))
    text = replace_block(text, "retarget_floor", table_of(ROOT / "docs" / "retarget_floor.md"))
    text = replace_block(text, "parameterization", table_of(ROOT / "docs" / "parameterization.md"))
    text = replace_block(text, "sample", table_of(ROOT / "docs" / "sample.md"))
    text = replace_block(text, "time_to_design", table_of(ROOT / "docs" / "time_to_design.md"))
    bound = table_of(ROOT / "docs" / "reachability" / "summary.md").split("\n\n")[-1]  # the bound, not every row
    text = replace_block(text, "reachability", bound)
    text = replace_block(text, "library", table_of(ROOT / "docs" / "library" / "summary.md"))
    text = replace_block(text, "control_period", table_of(ROOT / "docs" / "library" / "control_period.md"))
    write_text_atomic(readme, text)
    print(f"updated {readme}")


if __name__ == "__main__":
    main()
