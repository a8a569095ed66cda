"""The design goal (`retarget.design.goal`) on real NAO falls over a few variants of the uncertainty set: the check
agrees with the batch reports it is made of (with or without the design's spread given), each part can be met and
can fail (constructed designs: the best baseline itself, it at less than half the damage, worse on one measure,
infeasible where a baseline is feasible), and `retarget optimize` prints it after the verdict and writes it into
verdict.json and the report."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from click.testing import CliRunner

from retarget.damage.evaluate import BASELINES
from retarget.damage.feasibility import CONSTRAINTS, Feasibility
from retarget.damage.report import DamageReport
from retarget.damage.spread import spreads
from retarget.design.goal import ALLOWED_MISSES, goal_cell, goal_check, goal_measures, goal_record
from retarget.design.strategies import strategy_seeds
from retarget.errors import RetargetError
from retarget.reports.terms import HEADLINE
from retarget.sim.scenarios import scenario
from retarget.sim.uncertainty import uncertainty_set

AFTER = 1.0  # s simulated after the trigger: enough for the NAO to land
N_VARIANTS = 3  # the nominal fall and the first two variants of the set (the push 0.7 and 1.3 times as strong)


@pytest.fixture(scope="module")
def scen():
    return scenario("push-front", after=AFTER)


@pytest.fixture(scope="module")
def variants(scen):
    return uncertainty_set(scen)[:N_VARIANTS]


@pytest.fixture(scope="module")
def crouch(nao):
    return strategy_seeds(nao, "front")["crouch"]


@pytest.fixture(scope="module")
def scored(nao, scen, variants, crouch) -> tuple[list[str], list[DamageReport], dict[str, list[DamageReport]]]:
    """The labels, the crouch's reports and each baseline's, per variant (one batch)."""
    first, *rest = BASELINES
    got = spreads(nao, scen, {"design": crouch, **{n: n for n in rest}}, baseline=first, variants=variants)
    return (list(got["design"].labels), list(got["design"].falls),
            {first: list(got["design"].baselines), **{n: list(got[n].falls) for n in rest}})


def _best(record: dict, baselines: dict[str, list[DamageReport]]) -> list[DamageReport]:
    """The best baseline's report in each variant (as the record names it)."""
    return [baselines[v["best_baseline"]][i] for i, v in enumerate(record["per_variant"])]


def _scaled(d: DamageReport, k: float) -> DamageReport:
    """`d` with f* and every measure times `k` (a constructed fall)."""
    return dataclasses.replace(d, objective_unit_free=d.objective_unit_free * k,
                               measures={m: None if v is None else v * k for m, v in d.measures.items()})


def _feasible(d: DamageReport, ok: bool = True) -> DamageReport:
    """`d` made feasible (every constraint kept) or infeasible (impact too fast)."""
    amounts = {c: 0.0 for c in CONSTRAINTS} | ({} if ok else {"impact_speed": 0.5})
    return dataclasses.replace(d, feasibility=Feasibility(0.0, 0.0 if ok else 1.0, 0.0, 0.0, (), amounts))


def test_the_check_is_the_record_of_the_batch_reports_and_json_ready(nao, scen, variants, crouch, scored):
    labels, design, baselines = scored
    record = goal_record(labels, design, baselines)
    checked = goal_check(nao, scen, crouch, variants=variants)
    assert checked["robot"] == "nao" and checked["scenario"] == scen.name
    assert {k: v for k, v in checked.items() if k not in ("robot", "scenario")} == record
    given = spreads(nao, scen, {"designed": crouch}, variants=variants)["designed"]  # as `judge` makes it
    assert goal_check(nao, scen, crouch, variants=variants, design_spread=given)["lines"] == record["lines"]
    json.dumps(record, allow_nan=False)
    assert record["variants"] == labels and record["baselines"] == list(BASELINES)
    assert record["measures"] == goal_measures() and record["measures"][0] == HEADLINE
    assert set(record["met"]) == {"a", "b", "c"} and record["all_met"] == all(record["met"].values())
    assert [ln.split(",")[0] for ln in record["lines"][:3]] == ["Goal (a)", "Goal (b)", "Goal (c)"]
    assert record["lines"][-1].startswith("Goal: ")
    ratios = [r for r in record["c"]["ratios"].values() if r is not None]
    assert record["c"]["median_ratio"] == pytest.approx(float(np.median(ratios)))
    with pytest.raises(RetargetError, match="other variants"):
        goal_check(nao, scen, crouch, variants=variants[:2], design_spread=given)


def test_the_best_baseline_as_the_design_meets_a_and_b_but_not_c(scored):
    labels, design, baselines = scored
    best = _best(goal_record(labels, design, baselines), baselines)
    record = goal_record(labels, best, baselines)
    assert record["met"] == {"a": True, "b": True, "c": False}
    assert record["c"]["median_ratio"] == pytest.approx(1.0) and record["b"]["worst"] is None
    assert record["b"]["variants_met"] == N_VARIANTS
    assert record["lines"][-1] == "Goal: met (a), (b); not met (c)."
    assert goal_cell(record) == (f"(a) yes {record['a']['required']}/{record['a']['required']} · (b) yes "
                                 f"{N_VARIANTS}/{N_VARIANTS} · (c) **no** 1.00")


def test_less_than_half_the_best_baselines_damage_meets_every_part(scored):
    labels, design, baselines = scored
    best = _best(goal_record(labels, design, baselines), baselines)
    record = goal_record(labels, [_scaled(d, 0.4) for d in best], baselines)
    assert record["all_met"] and record["c"]["median_ratio"] == pytest.approx(0.4)
    assert record["lines"][-1] == "Goal: every part met."
    assert goal_cell(None) == "not checked"


def test_b_fails_on_one_measure_in_one_variant_and_names_them(scored):
    labels, design, baselines = scored
    best = _best(goal_record(labels, design, baselines), baselines)
    key = next(k for k in goal_measures() if k != HEADLINE and best[2].measures.get(k))
    worse = [*best[:2], dataclasses.replace(best[2], measures={**best[2].measures, key: 3 * best[2].measures[key]}),
             *best[3:]]
    record = goal_record(labels, worse, baselines)
    assert record["met"]["a"] and not record["met"]["b"]
    assert record["b"]["variants_met"] == N_VARIANTS - 1 and record["b"]["failed_variants"] == [labels[2]]
    w = record["b"]["worst"]
    assert (w["measure"], w["variant"], w["ratio"]) == (key, labels[2], pytest.approx(3.0))
    assert f"in {labels[2]}." in record["lines"][1] and "3.00×" in record["lines"][1]


def test_a_allows_one_variant_missed_but_not_two_nor_the_nominal(scored):
    labels, design, baselines = scored
    limp = [_feasible(d) for d in baselines["limp"]]  # a baseline feasible everywhere: (a) asks it everywhere
    base = {**baselines, "limp": limp}
    assert ALLOWED_MISSES == 1

    def record(missed: set[int]) -> dict:
        return goal_record(labels, [_feasible(d, i not in missed) for i, d in enumerate(limp)], base)["a"]

    assert record(set())["met"] and record(set())["required"] == N_VARIANTS
    one = record({2})
    assert one["met"] and one["missed"] == [labels[2]] and one["feasible_where_required"] == N_VARIANTS - 1
    assert not record({1, 2})["met"]
    nominal = record({0})
    assert not nominal["met"] and not nominal["nominal_met"]
    line = goal_record(labels, [_feasible(d, i != 0) for i, d in enumerate(limp)], base)["lines"][0]
    assert "NOT met" in line and "(the nominal fall among them)" in line
    # where no baseline is feasible, (a) asks nothing
    nothing = goal_record(labels, [_feasible(d, False) for d in design],
                          {k: [_feasible(d, False) for d in v] for k, v in baselines.items()})
    assert nothing["a"]["met"] and nothing["a"]["required"] == 0 and "asks nothing" in nothing["lines"][0]


def test_a_design_not_scored_fails_b_and_c(scored):
    labels, design, baselines = scored
    best = _best(goal_record(labels, design, baselines), baselines)
    lost = [dataclasses.replace(d, status="diverged", objective_unit_free=None, feasibility=None,
                                measures={k: None for k in d.measures}) for d in best]
    record = goal_record(labels, lost, baselines)
    assert not record["met"]["b"] and not record["met"]["c"] and record["c"]["median_ratio"] is None
    json.dumps(record, allow_nan=False)
    assert "not scored" in record["lines"][1] and "not scored" in record["lines"][2]


def test_the_record_needs_a_report_per_variant(scored):
    labels, design, baselines = scored
    with pytest.raises(RetargetError, match="a report per variant"):
        goal_record(labels, design[:-1], baselines)
    with pytest.raises(RetargetError, match="a report per variant"):
        goal_record(labels, design, {})


@pytest.mark.slow
def test_optimize_prints_the_goal_after_the_verdict_and_writes_it(tmp_path):
    from retarget.cli import cli

    out = tmp_path / "design"
    res = CliRunner().invoke(cli, ["optimize", "--budget", "10", "--starts", "1", "-o", str(out)])
    assert res.exit_code in (0, 3), res.output
    verdict = json.loads((out / "verdict.json").read_text())
    goal = verdict["goal"]
    assert goal["robot"] == "nao" and len(goal["variants"]) == len(verdict["spreads"]["designed"]["variants"])
    lines = res.output.splitlines()
    at = lines.index(goal["lines"][0])
    assert lines[at:at + len(goal["lines"])] == goal["lines"] and lines[at - 1] == verdict["verdict"][-1]
    damage = json.loads((out / "report" / "damage.json").read_text())
    assert damage["notes"] == goal["lines"]
    assert "Goal (a)" in (out / "report" / "report.html").read_text()


def test_the_readme_block_shows_each_robot_and_direction_from_the_case_studys_rows(tmp_path, scored):
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("readme_figures", root / "benchmarks" / "readme_figures.py")
    figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figures)
    labels, design, baselines = scored
    record = goal_record(labels, design, baselines)
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"rows": [{"robot": "nao", "fall": "front", "design_goal": record},
                                            {"robot": "nao", "fall": "back"}]}))
    header, rule, nao = figures.goal_block(summary).splitlines()
    assert header.endswith("| front | back | left | right |") and rule == "|---|---|---|---|---|"
    assert nao == f"| nao | {goal_cell(record)} | not checked | not checked | not checked |"
    assert len(figures.goal_block(tmp_path / "none.json").splitlines()) == 4  # nao and h1, not checked
    assert (root / "README.md").read_text().count("<!-- goal:start -->") == 1
