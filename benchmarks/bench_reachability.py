"""How far can a fall get in the hardest variants of its uncertainty set? A bound on the case study's goal.

The case study's goal asks one designed fall to beat not reacting by at least 1.5x in every variant of the set
(and 2x in the median). For each fall this script takes the variants where the case-study design does worst (read
from docs/case_study/summary.json) and the nominal one, and designs a fall for each variant *alone*: the same
search as the case study (the strategy starts and the human fall, the portfolio of CMA-ES runs), its candidates
scored in that one variant only, on f* alone (no penalty terms: the goal's ratio is a ratio of f*), with
`--budget` candidates (the case study scores 300 candidates on four variants: the same number of rollouts at the
default 1,200). Each such design is then scored at the set's own time step in its variant and over the whole set.

A fall that must do well in every variant can do no better in one variant than a fall tuned to that variant alone,
so the lowest of the tuned ratios bounds what one design can reach as its minimum over the set, as far as this
search can find falls. The bound is the search's, not a proof: `--budget` lets a reader see what more candidates buy.

Writes docs/reachability.md and docs/reachability.json (kept after every search: an interrupted run resumes).

    python benchmarks/bench_reachability.py [--budget 1200] [--worst 2] [--robots nao,h1]
        [--directions front,back,left,right] [--out docs/reachability]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples"))

from case_study import GOAL_MEDIAN, GOAL_MIN, human_seed  # noqa: E402

from retarget.damage.spread import spread  # noqa: E402
from retarget.design.optimizer import Penalties, evaluations_to_fraction  # noqa: E402
from retarget.design.search import design_fall, search_scenarios  # noqa: E402
from retarget.io import provenance, write_json_atomic, write_text_atomic  # noqa: E402
from retarget.robots.model import load_robot  # noqa: E402
from retarget.sim.scenarios import scenario  # noqa: E402
from retarget.sim.uncertainty import uncertainty_set  # noqa: E402

# f* alone: the goal is a ratio of f*, so any other term could only make a tuned fall's f* worse
F_ONLY = Penalties(valuable_touch=0.0, valuable_speed=0.0, clearance=0.0, joint_range=0.0, impact_speed=0.0,
                   threshold=0.0)
CASE_STUDY = ROOT / "docs" / "case_study" / "summary.json"


def chosen_variants(row: dict, worst: int) -> list[str]:
    """The `worst` variants where the case-study design's ratio is lowest, and the nominal one."""
    ranked = sorted(row["spread"]["variants"].items(), key=lambda kv: kv[1])
    labels = [lab for lab, _ in ranked if lab != "nominal"][:worst]
    return [*labels, "nominal"]


def tuned(robot_name: str, direction: str, label: str, budget: int, seed_cache: dict) -> dict:
    """Design a fall for the variant `label` of the push-`direction` set alone (module doc) and score it."""
    robot = load_robot(robot_name)
    scen = scenario(f"push-{direction}")
    variants = dict(uncertainty_set(scen))
    target = variants[label]
    key = (robot_name, direction)
    if key not in seed_cache:
        seed_cache[key] = human_seed(robot, direction)[0]
    seq = seed_cache[key]
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        res = design_fall(robot, target, tmp, seeds={"human": seq} if seq is not None else {}, budget=budget,
                          resume=False, penalties=F_ONLY, scenarios=search_scenarios(target, "fast")[:1])
    wall = time.perf_counter() - t0
    s = spread(robot, scen, res.best)
    ratios = s.variant_ratios()
    own = dict(zip(s.labels, s.falls))[label]
    base = dict(zip(s.labels, s.baselines))[label]
    e90 = [evaluations_to_fraction(r.history, 0.9) for r in res.runs.values()]
    return {"robot": robot_name, "fall": direction, "variant": label, "budget": budget, "search_s": wall,
            "winner": res.winner, "refined": res.refined, "search_cost": res.best_cost,
            "start_costs": res.start_costs, "evaluations_to_90_percent": e90,
            "no_reaction_f_star": base.objective_unit_free, "tuned_f_star": own.objective_unit_free,
            "tuned_ratio": ratios[label], "tuned_valuable": [c.part for c in own.valuable_contacts],
            "over_the_set": {"min": s.ratio_unit_free.min, "median": s.ratio_unit_free.median,
                             "max": s.ratio_unit_free.max, "worst": s.worst_variant()}}


def markdown(rows: list[dict], case: dict, budget: int) -> str:
    """The tables of docs/reachability.md."""
    lines = [
        "# How far a fall can get in its hardest variants",
        "",
        "Written by `benchmarks/bench_reachability.py` " + rows[0]["versions"] + ".",
        "",
        f"Each row: a fall designed for that one variant of the uncertainty set alone ({budget} candidates, the "
        "case study's starts and portfolio, scored on f* only), then scored at the set's time step. "
        "'Case study' is the case-study design's ratio in the same variant; 'tuned' the tuned fall's own; "
        "'tuned, over the set' how the tuned fall does in every variant (min / median / max, where its worst is).",
        "",
        "| robot | fall | variant | no reaction f* | case study | tuned f* | **tuned ratio** | tuned, over the set "
        "| valuable parts on the floor (tuned) | winning start | evaluations to 90 % | search |",
        "|" + "---|" * 12]
    for r in rows:
        o = r["over_the_set"]
        e90 = ", ".join("—" if e is None else str(e) for e in r["evaluations_to_90_percent"])
        lines.append(
            f"| {r['robot']} | {r['fall']} | {r['variant']} | {r['no_reaction_f_star']:.4f} | "
            f"{case[(r['robot'], r['fall'])]['spread']['variants'][r['variant']]:.2f} | {r['tuned_f_star']:.4f} | "
            f"**{r['tuned_ratio']:.2f}** | {o['min']:.2f} ({o['worst']}) / {o['median']:.2f} / {o['max']:.2f} | "
            f"{', '.join(r['tuned_valuable']) or 'none'} | {r['winner']}{'' if r['refined'] else ' (not refined)'} "
            f"| {e90} | {r['search_s']:.0f} s |")
    lines += ["", "## The bound on each fall's minimum", "",
              f"The lowest tuned ratio of a fall's variants bounds the minimum over the set that one design can reach "
              f"(the goal: {GOAL_MIN:g}); the nominal tuned ratio is what the search finds for the nominal fall "
              f"alone (the goal's median: {GOAL_MEDIAN:g}).", "",
              "| robot | fall | case study min / median | bound on the minimum (variant) | "
              f"minimum ≥ {GOAL_MIN:g} reachable | nominal, tuned |", "|---|---|---|---|---|---|"]
    for key in dict.fromkeys((r["robot"], r["fall"]) for r in rows):
        mine = [r for r in rows if (r["robot"], r["fall"]) == key]
        low = min(mine, key=lambda r: r["tuned_ratio"])
        nominal = next((r for r in mine if r["variant"] == "nominal"), None)
        sp = case[key]["spread"]
        lines.append(f"| {key[0]} | {key[1]} | {sp['min']:.2f} / {sp['median']:.2f} | {low['tuned_ratio']:.2f} "
                     f"({low['variant']}) | {'**no**' if low['tuned_ratio'] < GOAL_MIN else 'not excluded'} | "
                     f"{'n/a' if nominal is None else format(nominal['tuned_ratio'], '.2f')} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=1200, help="candidates per tuned design (default 1200)")
    ap.add_argument("--worst", type=int, default=2, help="the case-study design's worst variants tried per fall")
    ap.add_argument("--robots", default="nao,h1")
    ap.add_argument("--directions", default="front,back,left,right")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "reachability",
                    help="writes OUT.json and OUT.md")
    a = ap.parse_args()
    case = {(r["robot"], r["fall"]): r for r in json.loads(CASE_STUDY.read_text())["rows"]}
    out_json = a.out.with_suffix(".json")
    kept = json.loads(out_json.read_text())["rows"] if out_json.is_file() else []
    kept = [r for r in kept if r["budget"] == a.budget]
    seed_cache: dict = {}
    versions = provenance(None)["versions"]
    tag = "(" + ", ".join(f"{k} {v}" for k, v in versions.items() if k in ("retarget", "mujoco")) + ")"
    for robot_name in a.robots.split(","):
        for direction in a.directions.split(","):
            for label in chosen_variants(case[(robot_name, direction)], a.worst):
                if any((r["robot"], r["fall"], r["variant"]) == (robot_name, direction, label) for r in kept):
                    continue
                row = {**tuned(robot_name, direction, label, a.budget, seed_cache), "versions": tag}
                kept.append(row)
                write_json_atomic(out_json, {"rows": kept, "provenance": provenance(
                    None, budget=a.budget, worst=a.worst, case_study=str(CASE_STUDY.relative_to(ROOT)))})
                print(f"{robot_name} {direction} {label}: tuned ratio {row['tuned_ratio']:.2f} "
                      f"(case study {case[(robot_name, direction)]['spread']['variants'][label]:.2f}); "
                      f"{row['search_s']:.0f} s", flush=True)
    order = [(r, d) for r in a.robots.split(",") for d in a.directions.split(",")]
    rows = sorted(kept, key=lambda r: (order.index((r["robot"], r["fall"])) if (r["robot"], r["fall"]) in order
                                       else len(order), r["tuned_ratio"]))
    write_text_atomic(a.out.with_suffix(".md"), markdown(rows, case, a.budget))
    print(markdown(rows, case, a.budget))


if __name__ == "__main__":
    main()
