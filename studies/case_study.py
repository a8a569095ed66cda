"""The case study: for the NAO and the H1 and each fall direction, a designed fall against no reaction.

Each design starts from the strategy seeds (hold, limp, crouch, crouch-then-limp, brace, roll) and a retargeted human
fall (front: the shipped CMU dive; back: the LAFAN1 push-and-fall when ../shared/data/bvh holds it, else the shipped
authored breakfall), is searched over a sample of the uncertainty set (`retarget.design.search.design_fall`), and is
then judged at the default time step: in the nominal scenario, and over the whole uncertainty set (min / median /
max of the unit-free ratio f*(no reaction) / f*). Beside it the measures fall-safety work reports (peak floor
contact force, peak joint torque, valuable-part hits) with their reductions against no reaction, SafeFall's
published reductions for comparison, the design cost's split, the winning start, the search time, the design's
f* at 0.25 ms (its time-step convergence), and the valuable-part goal's price: the same search without the goal
(`retarget.design.search.NO_VALUABLE_GOAL`), its design's nominal f* and valuable parts on the floor beside the
design made with the goal, and the design goal's parts met or not (`retarget.design.goal`: each row's
"design_goal", which benchmarks/readme_figures.py puts in the README). Writes docs/case_study/ (summary.md,
summary.json, a report per fall) and its page's table (docs/studies/case_study.md).

Every fall is searched with `retarget optimize`'s defaults except those in `SETTINGS`: the falls where other search
settings measured closer to the goal over the set (a lower goal's margin in docs/sample.md); each row records its
settings and the table names them. A run
of some falls (`--robots`, `--directions`) replaces their rows and keeps the others'.

    python studies/case_study.py [--budget 300] [--robots nao,h1] [--directions front,back,left,right]
        [--defaults] [--rejudge]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace
from pathlib import Path

from study_common import (  # studies/ is on the path when run as a script
    GOAL_MEDIAN_RATIO,
    GOAL_MIN_RATIO,
    ROOT,
    SCHEMA,
    human_seed,
)

from retarget.damage.evaluate import BASELINES, evaluate_named
from retarget.damage.feasibility import compare_falls, fall_key
from retarget.design.goal import goal_cell, goal_check
from retarget.design.optimizer import AGGREGATES, evaluations_to_fraction
from retarget.design.search import (
    DEFAULT_SEARCH_PARAMETERIZATION,
    NO_VALUABLE_GOAL,
    DesignConfig,
    SearchResult,
    design_fall,
)
from retarget.design.strategies import strategy_seeds
from retarget.design.verdict import judge
from retarget.io import provenance, write_json_atomic, write_text_atomic
from retarget.reports.damage_report import write_report
from retarget.robots.model import load_robot
from retarget.sequence import load_sequence
from retarget.sim.scenarios import scenario
from retarget.sim.uncertainty import DEFAULT_SAMPLE

SAFEFALL = {"peak_floor_force": -68.3, "peak_joint_torque": -78.4, "valuable_hits": -99.3}  # % vs unprotected
DEFAULTS = {"sample": DEFAULT_SAMPLE, "parameterization": DEFAULT_SEARCH_PARAMETERIZATION, "keyframes": 4,
            "aggregate": "mean"}
# the falls searched with other settings than the defaults: on each, the settings of docs/sample.md's row with the
# lowest goal's margin over the set where it is lower than the defaults' (studies/sample.py; the margin
# with the defaults -> with these: NAO front 1.29 -> 1.04, NAO left 1.54 -> 0.86, H1 left 1.65 -> 1.63, H1 right
# 2.15 -> 1.58)
SETTINGS = {("nao", "front"): {"sample": "broad", "parameterization": "joints", "keyframes": 2, "aggregate": "goal"},
            ("nao", "left"): {"sample": "broad", "parameterization": "joints", "keyframes": 2},
            ("h1", "left"): {"sample": "broad"},
            ("h1", "right"): {"sample": "broad", "aggregate": "goal"}}


def reduction(a: float | None, b: float | None) -> float | None:
    """% change from a (no reaction) to b (design)."""
    return 100.0 * (b - a) / a if a and b is not None else None


def row_settings(row: dict) -> dict:
    """The search settings a row was made with (rows from before they were recorded: the defaults of the time, the
    portfolio over four keyframes, and the row's sample)."""
    return {**DEFAULTS, **row.get("settings", {"sample": row.get("sample", DEFAULT_SAMPLE)})}


def settings_note(row: dict) -> str:
    """The row's search settings where they differ from the defaults ('' where it used them)."""
    s = row_settings(row)
    differs = {k for k in DEFAULTS if s[k] != DEFAULTS[k]}
    parts = [f"{s['sample']} sample"] if "sample" in differs else []
    if differs & {"parameterization", "keyframes"}:
        parts.append(f"{s['parameterization']} x {s['keyframes']} keyframes")
    if "aggregate" in differs:
        parts.append(f"cost: {AGGREGATES[s['aggregate']]}")
    return ", ".join(parts)


def study(robot_name: str, direction: str, budget: int, out: Path, earlier: dict | None = None,
          settings: dict | None = None, price: bool = True, previous: dict | None = None) -> dict:
    """One robot and direction: search with `settings` (sample, parameterization, keyframes, aggregate; `DEFAULTS` where
    None) or, with `earlier`, take the row of a search already made, whose best.json is judged again (with its
    settings); then judge the design as saved: the file is the result, so scoring it again gives these figures
    exactly. `price`: also search without the valuable-part goal (the goal's price); `previous`: the row this one
    replaces, whose nominal and median ratios are kept beside the new ones ("before")."""
    settings = row_settings(earlier) if earlier else {**DEFAULTS, **(settings or {})}
    search = {"sample": settings["sample"], "parameterization": settings["parameterization"],
              "n_keyframes": settings["keyframes"], "aggregate": settings["aggregate"]}
    robot = load_robot(robot_name)
    scen = scenario(f"push-{direction}")
    seq, clip = human_seed(robot, direction)
    seeds = {"human": seq} if seq is not None else {}
    starts = {**strategy_seeds(robot, direction), **seeds}
    folder = out / robot.name / direction
    t0 = time.perf_counter()
    if earlier is None:
        res = design_fall(robot, scen, folder / "search", DesignConfig(budget=budget, resume=False, **search),
                          seeds=seeds)
        e90 = [evaluations_to_fraction(r.history, 0.9) for r in res.runs.values()]
        runs = {n: r.evaluations for n, r in res.runs.items()}
    else:
        saved = json.loads((folder / "search" / "search.json").read_text())
        res = SearchResult(load_sequence(folder / "search" / "best.json"), saved["best_cost"], saved["winner"],
                           saved["refined"], saved["start_costs"], {}, saved["cost_parts"], folder / "search",
                           saved.get("search_cost", saved["best_cost"]))
        e90, runs = earlier["evaluations_to_90_percent"], earlier["evaluations"]
    wall = time.perf_counter() - t0 if earlier is None else earlier["search_s"]
    if earlier is None and price:  # the goal's price: the same search without it
        design_fall(robot, scen, folder / "search_free",
                    DesignConfig(budget=budget, resume=False, penalties=NO_VALUABLE_GOAL, **search), seeds=seeds)
    free = evaluate_named(robot, scen, load_sequence(folder / "search_free" / "best.json")).damage if price else None
    res = replace(res, best=load_sequence(folder / "search" / "best.json"))
    v = judge(robot, scen, res, starts)
    # the design goal's parts (a) / (b) / (c) over the same set, against the four baselines (the README's goal table)
    goal = goal_check(robot, scen, res.best, design_spread=v.spreads["designed"])
    head, low = v.falls[0], v.falls[-1]  # no reaction, the design (its start between, where it differs)
    write_report(robot, v.falls, folder, provenance=provenance(None, robot=robot.name, direction=direction,
                                                                budget=budget), spread=v.report_spread(),
                 notes=goal["lines"])
    fine = evaluate_named(robot, replace(scen, timestep=0.00025), res.best).damage
    d, h = low.damage, head.damage
    over = v.spreads["designed"]
    s = over.ratio_unit_free
    # the baselines a team would otherwise run, in the nominal fall, ranked constraints first (`compare_falls`)
    baselines = {name: evaluate_named(robot, scen, name).damage for name in BASELINES}
    best_baseline = min(baselines, key=lambda n: fall_key(baselines[n]))
    row = {
        "robot": robot.name, "fall": direction, "human_seed": clip, "budget": budget,
        "sample": settings["sample"], "settings": settings, "search_s": wall,
        "winner": res.winner, "refined": res.refined, "cost_parts": res.cost_parts, "start_costs": res.start_costs,
        "evaluations": runs, "evaluations_to_90_percent": e90,
        "head_f": h.objective, "head_f_star": h.objective_unit_free, "low_f": d.objective,
        "low_f_star": d.objective_unit_free, "low_f_star_at_0.25ms": fine.objective_unit_free,
        "ratio": h.objective_unit_free / d.objective_unit_free if d.objective_unit_free else None,
        "ratio_paper_f": h.objective / d.objective if d.objective else None,
        "free_f_star": free.objective_unit_free if free else None,
        "free_valuable": [c.part for c in free.valuable_contacts] if free else None,
        "goal_price": d.objective_unit_free / free.objective_unit_free if free and free.objective_unit_free else None,
        "feasible": {"no_reaction": h.feasibility.feasible, "design": d.feasibility.feasible},
        "violation": {"no_reaction": h.feasibility.violation, "design": d.feasibility.violation},
        "feasible_variants": sum(bool(x.feasibility and x.feasibility.feasible) for x in over.falls),
        "above_no_reaction_variants": sum(compare_falls(x, b) < 0 for x, b in zip(over.falls, over.baselines)),
        "best_baseline": best_baseline, "above_best_baseline": compare_falls(d, baselines[best_baseline]) < 0,
        "baselines": {n: {"f_star": b.objective_unit_free, "violation": b.feasibility.violation if b.feasibility
                          else None} for n, b in baselines.items()},
        "before": before_row(previous),
        "spread": {"min": s.min, "median": s.median, "max": s.max, "n": len(v.spreads["designed"].labels),
                   "worst": v.spreads["designed"].worst_variant(),
                   "variants": v.spreads["designed"].variant_ratios()},
        "head_first_contact": h.first_contact, "low_first_contact": d.first_contact,
        "head_impact_speed": h.impact_speed, "low_impact_speed": d.impact_speed,
        "head_valuable": [c.part for c in h.valuable_contacts], "low_valuable": [c.part for c in d.valuable_contacts],
        "measures": {k: {"no_reaction": h.measures.get(k), "design": d.measures.get(k),
                         "reduction_percent": reduction(h.measures.get(k), d.measures.get(k)),
                         "safefall_percent": SAFEFALL.get(k)} for k in SAFEFALL},
        "goal_met": bool(s.median is not None and s.median >= GOAL_MEDIAN_RATIO and s.min >= GOAL_MIN_RATIO
                         and not d.valuable_contacts),
        "warnings": v.warnings,
        "design_goal": goal,
    }
    print(f"{robot.name} {direction}: f* no reaction {h.objective_unit_free:.4f}, design {d.objective_unit_free:.4f} "
          f"(ratio {row['ratio']:.2f}, spread {s.min:.2f}/{s.median:.2f}/{s.max:.2f}); winner {res.winner}; "
          f"{wall:.0f} s; {goal['lines'][-1]}", flush=True)
    return row


def before_row(previous: dict | None) -> dict | None:
    """The figures kept as "before" for a row replacing `previous`: the previous row's own "before" where it has
    one (the score before this round's work began: merged impulse windows, no constraints, kept through every run
    of the round), else its nominal and median ratios and its valuable parts on the floor."""
    if not previous:
        return None
    return previous.get("before") or {"ratio": previous.get("ratio"),
                                      "median": previous.get("spread", {}).get("median"),
                                      "low_valuable": previous.get("low_valuable")}


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{x:+.0f} %"


def _yes(x: bool | None) -> str:
    return "—" if x is None else ("yes" if x else "**no**")


def constraints_table(rows: list[dict]) -> list[str]:
    """The constraints-first view of each design (the default score's order): feasible in the nominal fall and in
    how many variants, how often it ranks above no reaction, against the best baseline, and the ratios before this
    round's score beside today's."""
    out = ["| robot | fall | feasible: no reaction → design (violation) | design feasible in variants | "
           "ranks above no reaction in variants | best baseline (nominal) | design ranks above it | "
           "ratio nominal / median: before → now |", "|" + "---|" * 8]
    for r in rows:
        if "feasible" not in r:
            continue
        b, n = r.get("before") or {}, r["spread"]["n"]
        was = (f"{b['ratio']:.2f} / {b['median']:.2f} → " if b.get("ratio") and b.get("median") else "")
        out.append(f"| {r['robot']} | {r['fall']} | {_yes(r['feasible']['no_reaction'])} → "
                   f"{_yes(r['feasible']['design'])} ({r['violation']['no_reaction']:.2f} → "
                   f"{r['violation']['design']:.2f}) | {r['feasible_variants']} of {n} | "
                   f"{r['above_no_reaction_variants']} of {n} | {r['best_baseline']} | "
                   f"{_yes(r['above_best_baseline'])} | {was}{r['ratio']:.2f} / {r['spread']['median']:.2f} |")
    return out


def markdown(rows: list[dict]) -> str:
    lines = [*constraints_table(rows), "",
             "Feasible: every constraint of the default score holds (valuable parts' speed, link impact speeds, joint "
             "ranges, torque on a range limit, servos held over their rating); falls are ranked by feasibility "
             "first, then by f* (`retarget.damage.feasibility`). Baselines: hold (no reaction), limp, bhuman "
             "(B-Human's FallEngine), naoqi (NAOqi's fall manager; docs/baselines.md). 'Before': the figures "
             "before this round's score (merged impulse windows, no constraints; `before_row`).", "",
             "| robot | fall | f* no reaction → design | ratio (nominal) | "
             "ratio over the set min (where) / median / max | design goal (a) / (b) / (c) | "
             "head or torso computer on the floor (design) | first contact, speed: no reaction → design | "
             "peak contact force | peak joint torque | valuable-part hits | winning start | search | "
             "without the goal: f* (valuable parts on the floor) | the goal's price in f* |",
             "|" + "---|" * 15]
    for r in rows:
        m = r["measures"]
        s = r["spread"]
        lines.append(
            f"| {r['robot']} | {r['fall']} | {r['head_f_star']:.4f} → {r['low_f_star']:.4f} | **{r['ratio']:.2f}** | "
            f"{s['min']:.2f}{f' ({w})' if (w := s.get('worst')) else ''} / **{s['median']:.2f}** / {s['max']:.2f} | "
            f"{goal_cell(r.get('design_goal'))} | "
            f"{', '.join(r['low_valuable']) or 'none'} | {r['head_first_contact']} {r['head_impact_speed']:.2f} → "
            f"{r['low_first_contact']} {r['low_impact_speed']:.2f} m/s | "
            f"{_pct(m['peak_floor_force']['reduction_percent'])} | {_pct(m['peak_joint_torque']['reduction_percent'])} "
            f"| {_pct(m['valuable_hits']['reduction_percent'])} | {r['winner']}{'' if r['refined'] else ' (as is)'} | "
            f"{r['search_s']:.0f} s{f' ({n})' if (n := settings_note(r)) else ''} | "
            + (f"{r['free_f_star']:.4f} ({', '.join(r['free_valuable']) or 'none'}) | " if r["free_f_star"] is not None
               else "not searched this run | ")
            + f"{_pct(None if r['goal_price'] is None else 100.0 * (r['goal_price'] - 1.0))} |")
    lines += ["", "Ratios are f*(no reaction) / f* (above 1: less damage than not reacting), f* the unit-free "
              "objective; beside the minimum, the variant of the set where it falls (every variant's ratio is in "
              "summary.json). The design goal (`retarget.design.goal`): (a) feasible wherever a baseline is, in the "
              "nominal fall and all but one variant (variants where it is / where one is), (b) no worse than the "
              "best baseline on f* and every converged measure in every variant (variants where it is / all), (c) "
              "at most half the best baseline's f* in the median variant (the median ratio). The ratio goal of "
              "earlier rounds (a median of 2 and a minimum of 1.5) is retired: docs/reachability showed it out of "
              "reach where not reacting is already gentle. Reductions are against no reaction; SafeFall "
              "(real G1) reports −68 % peak contact force, −78 % peak joint torque, −99 % valuable-part hits. "
              "The goal's price: f* of the design made with the valuable-part goal against f* of the same "
              "search made without it (nominal fall; positive: keeping the valuable parts off the floor costs "
              "that much more damage elsewhere). Search: the time of the search with the goal (the strategy starts "
              "and a human fall, the budget's candidates, 2 cores), with `retarget optimize`'s defaults (the "
              f"{DEFAULTS['sample']} sample, {DEFAULTS['parameterization']} x {DEFAULTS['keyframes']} keyframes) "
              "unless it names other settings: those measured closer to the goal over the set on that fall "
              "(docs/sample.md; `SETTINGS` in studies/case_study.py). The goal's margin: max(2 / median, 1.5 / min) "
              "over the set, 1 or less where the median and the minimum meet the goal.", ""]
    for r in rows:
        if r["warnings"]:
            lines.append(f"- **{r['robot']} {r['fall']}**: " + "; ".join(f"**{w}**" for w in r["warnings"]))
    lines += ["", "Cost split of each design (the objective part, then the penalty fractions that multiply it): " +
              "; ".join(f"{r['robot']} {r['fall']}: " + ", ".join(f"{k} {v:.3f}" for k, v in r["cost_parts"].items()
                                                              if k != "cost" and v) for r in rows) + ".",
              "", "Time-step check of the designs (f* at 0.5 ms → 0.25 ms): " + "; ".join(
                  f"{r['robot']} {r['fall']} {r['low_f_star']:.4f} → {r['low_f_star_at_0.25ms']:.4f}" for r in rows)
              + ".", ""]
    for r in rows:
        rel = Path(r["robot"]) / r["fall"]
        lines.append(f"- {r['robot']} {r['fall']}: [report]({rel}/report.html), "
                     f"![{r['robot']} {r['fall']}]({rel}/bodymap.png)")
    return "\n".join(lines) + "\n"


def ordered(rows: dict[tuple[str, str], dict]) -> list[dict]:
    """The rows by robot (NAO first) and direction (front, back, left, right)."""
    order = ("front", "back", "left", "right")
    return [rows[k] for k in sorted(rows, key=lambda k: (k[0] != "nao", k[0], order.index(k[1])))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=300)
    ap.add_argument("--defaults", action="store_true",
                    help="search every fall with retarget optimize's defaults (not the falls' own SETTINGS)")
    ap.add_argument("--robots", default="nao,h1")
    ap.add_argument("--directions", default="front,back,left,right")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "case_study")
    ap.add_argument("--page", type=Path, default=ROOT / "docs" / "studies" / "case_study.md",
                    help="the documentation page whose case-study block gets the table")
    ap.add_argument("--no-price", action="store_true",
                    help="skip the search without the valuable-part goal (the goal's price): half the time")
    ap.add_argument("--page-only", action="store_true",
                    help="write summary.md and the page from summary.json again, running nothing")
    ap.add_argument("--rejudge", action="store_true",
                    help="keep the searches already made (docs/case_study/*/*/search/) and judge their best.json again")
    args = ap.parse_args()
    summary = args.out / "summary.json"
    before = json.loads(summary.read_text()) if summary.is_file() else {"rows": []}
    saved = {(r["robot"], r["fall"]): r for r in before["rows"]}
    rows = dict(saved)  # the falls not run this time keep their rows
    params = {k: str(v) for k, v in vars(args).items()}
    earlier_params = before.get("provenance", {}).get("parameters", {})
    # every invocation that wrote the file, with its versions: the rows kept come from earlier ones
    runs = [*earlier_params.get("runs", [earlier_params] if earlier_params else []),
            {**params, "versions": provenance(None)["versions"]}]
    for name in [] if args.page_only else args.robots.split(","):
        for direction in args.directions.split(","):
            key = (name, direction)
            rows[key] = study(name, direction, args.budget, args.out, saved.get(key) if args.rejudge else None,
                              None if args.defaults else SETTINGS.get(key), price=not args.no_price,
                              previous=saved.get(key))
            write_json_atomic(summary, {"schema": SCHEMA, "rows": ordered(rows)})  # partial results are kept
    rows = ordered(rows)
    for p in args.out.glob("*/*/search*/start_*/history.jsonl"):  # keep the results, drop the bulky histories
        p.unlink()
    md = markdown(rows)
    write_text_atomic(args.out / "summary.md", md)
    if not args.page_only:
        write_json_atomic(summary, {"schema": SCHEMA, "rows": rows, "provenance": provenance(None, runs=runs)})
    if args.page.is_file():
        text = args.page.read_text()
        start, end = "<!-- case-study:start -->", "<!-- case-study:end -->"
        if start in text and end in text:
            rel = os.path.relpath(args.out, args.page.parent)
            section = md.replace("](", f"]({rel}/")
            head, rest = text.split(start, 1)
            write_text_atomic(args.page, head + start + "\n" + section + rest[rest.index(end):])
    print(f"wrote {args.out / 'summary.md'}")


if __name__ == "__main__":
    main()
