"""The paper's case study: FrontHead, FrontLow, BackHead, BackLow on the NAO (and the same on the H1).

"Head" = no reaction; "Low" = seeded from a retargeted human fall and optimized (CMA-ES). For each pair: the
per-joint table, the figures, the objective ratio, where the worst impulses sit, whether the head touches the
ground, impact speeds; then every design re-scored under pushes it was not optimized for. Writes
docs/case_study/ and the README's case-study section.

    python examples/case_study.py [--budget 900] [--robots nao,h1] [--out docs/case_study]

Seeds: front falls from the shipped CMU dive; back falls from the LAFAN1 push-and-fall (subject 1, first fall)
when ../shared/data/bvh holds it (test data, not shipped), otherwise from the shipped authored back breakfall.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from retarget.damage.evaluate import evaluate_named
from retarget.design.optimizer import Penalties, optimize
from retarget.io import provenance, write_json_atomic, write_text_atomic
from retarget.mocap.shipped import MOCAP_DIR, shipped_clip
from retarget.reports.damage_report import table_markdown, write_report
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario

ROOT = Path(__file__).resolve().parents[1]
LAFAN_BACK = ROOT.parent / "shared" / "data" / "bvh" / "lafan1_pushAndFall1_subject1.bvh"
ALPHA = np.array([0.25, 0.25, 1.0, 1.0])
HEAD_WEIGHT = 5.0  # design-cost weight of the joints carrying the NAO's head (reported objectives keep beta = 1)
DESIGN_SPEEDS = (0.8, 1.0, 1.25)  # push strengths (m/s) the designs are optimized over, averaged
# pushes the designs were not optimized for: other strengths and directions
ROBUST = [(speed, angle) for speed in (0.7, 1.0, 1.4) for angle in (-20.0, 0.0, 20.0) if (speed, angle) != (1.0, 0.0)]


def seed_clip(direction: str) -> Path:
    if direction == "front":
        return shipped_clip()
    return LAFAN_BACK if LAFAN_BACK.is_file() else MOCAP_DIR / "authored_back_breakfall.bvh"


def worst(d, robot) -> dict:
    tot = d.impulses @ ALPHA
    return {"per_load": d.worst_joint, "alpha_weighted": robot.joint_names[int(np.argmax(tot))],
            "alpha_weighted_value": float(tot.max())}


def study(robot_name: str, budget: int, out: Path) -> list[dict]:
    robot = load_robot(robot_name)
    head_joints = [j for j in ("HeadYaw", "HeadPitch") if j in robot.joint_names]
    pen = Penalties(joint_weights=tuple((j, HEAD_WEIGHT) for j in head_joints))
    rows = []
    for direction in ("front", "back"):
        name = f"push-{direction}"
        clip = seed_clip(direction)
        seq = retarget_file(clip, robot, check_self_collisions=False)
        scen = scenario(name)
        t0 = time.perf_counter()
        res = optimize(robot, seq, [scenario(name, speed=v) for v in DESIGN_SPEEDS],
                       out / robot.name / f"{direction}_optimize", budget=budget, seed=1, penalties=pen, resume=False)
        wall = time.perf_counter() - t0
        label = direction.capitalize()
        head = evaluate_named(robot, scen, "hold", f"{label}Head")
        seed_fall = evaluate_named(robot, scen, seq, f"{label}Seed")
        low = evaluate_named(robot, scen, res.best, f"{label}Low")
        write_report(robot, [head, low], out / robot.name / direction)
        robust = []
        for speed, angle in ROBUST:
            s = scenario(name, speed=speed, angle_deg=angle)
            h, lo = (evaluate_named(robot, s, x).damage for x in ("hold", res.best))
            robust.append({"speed": speed, "angle_deg": angle, "head_f": h.objective, "low_f": lo.objective,
                           "ratio": h.objective / lo.objective if h.objective and lo.objective else None,
                           "low_head_touch": bool(lo.valuable_contacts), "low_status": lo.status})
        ratios = [r["ratio"] for r in robust if r["ratio"]]
        rows.append({
            "robot": robot.name, "fall": direction, "seed_clip": clip.name, "budget": budget,
            "optimize_wall_s": wall, "evaluations_to_90_percent":
                json.loads((out / robot.name / f"{direction}_optimize" / "optimize.json").read_text())[
                    "evaluations_to_90_percent"],
            "head_f": head.damage.objective, "seed_f": seed_fall.damage.objective, "low_f": low.damage.objective,
            "ratio": head.damage.objective / low.damage.objective, "seed_ratio":
                head.damage.objective / seed_fall.damage.objective,
            "cost_seed": res.seed_cost, "cost_best": res.best_cost,
            "head_first_contact": head.damage.first_contact, "low_first_contact": low.damage.first_contact,
            "head_impact_speed": head.damage.impact_speed, "low_impact_speed": low.damage.impact_speed,
            "head_valuable": [c.part for c in head.damage.valuable_contacts],
            "low_valuable": [c.part for c in low.damage.valuable_contacts],
            "low_clearance": low.damage.clearance,
            "head_worst": worst(head.damage, robot), "low_worst": worst(low.damage, robot),
            "robust": robust, "robust_ratio_min": min(ratios) if ratios else None,
            "robust_ratio_median": float(np.median(ratios)) if ratios else None,
            "robust_ratio_max": max(ratios) if ratios else None,
            "table": table_markdown(robot, [head, low]),
        })
        print(f"{robot.name} {direction}: Head f {rows[-1]['head_f']:.3f}, Low f {rows[-1]['low_f']:.3f}, "
              f"ratio {rows[-1]['ratio']:.2f} (seed {rows[-1]['seed_ratio']:.2f}); {wall:.0f} s")
    return rows


def markdown(rows: list[dict], out: Path) -> str:
    lines = ["| robot | fall | f Head | f seed | f Low | ratio Head/Low | first contact Head → Low | impact speed "
             "Head → Low (m/s) | valuable parts on the ground, Low | worst joint (α-weighted) Head → Low | "
             "ratio under 8 other pushes (min / median / max) |", "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['fall']} | {r['head_f']:.3f} | {r['seed_f']:.3f} | {r['low_f']:.3f} | "
            f"**{r['ratio']:.2f}** | {r['head_first_contact']} → {r['low_first_contact']} | "
            f"{r['head_impact_speed']:.2f} → {r['low_impact_speed']:.2f} | {', '.join(r['low_valuable']) or 'none'} | "
            f"{r['head_worst']['alpha_weighted']} → {r['low_worst']['alpha_weighted']} | "
            f"{r['robust_ratio_min']:.2f} / {r['robust_ratio_median']:.2f} / {r['robust_ratio_max']:.2f} |")
    lines.append("")
    lines.append("Seeds: " + "; ".join(sorted({f"{r['robot']} {r['fall']}: {r['seed_clip']}" for r in rows})) + ". "
                 "Budgets, times and the evaluations to 90 % of the final improvement: " + "; ".join(
                     f"{r['robot']} {r['fall']}: {r['budget']} evaluations in {r['optimize_wall_s']:.0f} s, 90 % after "
                     f"{r['evaluations_to_90_percent']}" for r in rows) + ".")
    lines.append("")
    lines.append("Worst joint per load, Low falls: " + "; ".join(
        f"{r['robot']} {r['fall']}: " + ", ".join(f"{k} {v}" for k, v in r["low_worst"]["per_load"].items())
        for r in rows) + ".")
    for r in rows:
        rel = Path(r["robot"]) / r["fall"]
        lines += ["", f"### {r['robot']} {r['fall']}: Head vs Low", "", r["table"],
                  f"![impulses]({rel}/impulses.png)", "", f"![first contact]({rel}/contact.png)"]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=900)
    ap.add_argument("--robots", default="nao,h1")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "case_study")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = ap.parse_args()
    rows = []
    for name in args.robots.split(","):
        rows += study(name, args.budget, args.out)
    for name in args.robots.split(","):  # keep best.json and optimize.json; drop the bulky checkpoint and history
        for d in ("front", "back"):
            for f in ("checkpoint.pkl", "history.jsonl"):
                (args.out / name / f"{d}_optimize" / f).unlink(missing_ok=True)
    md = markdown(rows, args.out)
    write_text_atomic(args.out / "summary.md", md)
    params = {k: str(v) for k, v in vars(args).items()}
    write_json_atomic(args.out / "summary.json", {"rows": [{k: v for k, v in r.items() if k != "table"} for r in rows],
                                                  "provenance": provenance(None, **params)})
    if args.readme.is_file():
        text = args.readme.read_text()
        start, end = "<!-- case-study:start -->", "<!-- case-study:end -->"
        if start in text and end in text:
            section = md.replace("](", "](docs/case_study/") if args.out == ROOT / "docs" / "case_study" else md
            head, rest = text.split(start, 1)
            text = head + start + "\n" + section + rest[rest.index(end):]
            write_text_atomic(args.readme, text)
    print(f"wrote {args.out / 'summary.md'}")


if __name__ == "__main__":
    main()
