"""The falls of the reachability study (docs/reachability/, written by benchmarks/bench_reachability.py) give its
figures when scored again: each tuned fall in the variant it was tuned to, against no reaction there."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from retarget.damage.evaluate import evaluate_named
from retarget.design.search import search_scenarios
from retarget.library.evaluate import library_push
from retarget.retargeting.sequence import load_sequence
from retarget.robots.model import load_robot
from retarget.sim.scenarios import Scenario, scenario
from retarget.sim.uncertainty import uncertainty_set

DOCS = Path(__file__).resolve().parents[1] / "docs" / "reachability"
ROWS = json.loads((DOCS / "summary.json").read_text())["rows"]
# a refined fall of the study in the fast suite (the H1 pushed backwards 1.3 times as hard, searched at 0.5 ms with its
# candidates simulated to their end); the others run with the slow tests
KEY = ("h1", "library 180 deg x1.3 hard", "nominal", 0.5, True)


def _key(row: dict) -> tuple:
    """robot, fall, variant, search time step (ms), and whether its search simulated candidates to their end."""
    return row["robot"], row["fall"], row["variant"], row["search_timestep_ms"], "settle_s" in row


def _variant(row: dict) -> Scenario:
    """The scenario a row's fall was tuned to: a variant of a case-study fall's set, or a library push."""
    lib = re.fullmatch(r"library (\S+) deg x(\S+) (\S+)", row["fall"])
    if lib:
        return library_push(scenario("push-front"), float(lib[1]), float(lib[2]), lib[3])
    return dict(uncertainty_set(scenario(f"push-{row['fall']}")))[row["variant"]]


def test_the_fast_row_is_a_refined_fall():
    """The row in the fast suite is a fall the search refined, not a start such as holding (whose ratio is 1)."""
    row = next(r for r in ROWS if _key(r) == KEY)
    assert row["refined"] and row["tuned_ratio"] != pytest.approx(1.0, abs=0.01)


def _marks(row: dict) -> list:
    return [] if _key(row) == KEY else [pytest.mark.slow]


@pytest.mark.parametrize("row", [pytest.param(r, marks=_marks(r)) for r in ROWS],
                         ids=[f"{r['robot']}-{r['fall']}-{r['variant']}-{r['budget']}c-{r['search_timestep_ms']:g}ms"
                              f"{'-to-end' if 'settle_s' in r else ''}" for r in ROWS])
def test_a_tuned_fall_reproduces_its_figures(row):
    robot = load_robot(row["robot"])
    scen = _variant(row)
    design = evaluate_named(robot, scen, load_sequence(DOCS / row["design"])).damage
    hold = evaluate_named(robot, scen, "hold").damage
    assert design.status == "ok" and hold.status == "ok"
    assert design.objective_unit_free == pytest.approx(row["tuned_f_star"], rel=1e-9)
    assert hold.objective_unit_free == pytest.approx(row["no_reaction_f_star"], rel=1e-9)
    assert hold.objective_unit_free / design.objective_unit_free == pytest.approx(row["tuned_ratio"], rel=1e-9)
    at = row.get("at_search_step")
    if at is not None:  # searched at another time step: its figures in the scenario the search scored it on
        searched = search_scenarios(scen, "fast")[0]
        assert 1e3 * searched.timestep == pytest.approx(at["timestep_ms"]) != 1e3 * scen.timestep
        f = evaluate_named(robot, searched, load_sequence(DOCS / row["design"])).damage.objective_unit_free
        assert f == pytest.approx(at["tuned_f_star"], rel=1e-9)


def test_the_study_covers_every_case_study_fall():
    """Each fall of the case study has its nominal variant and at least one other tuned."""
    case = json.loads((DOCS.parent / "case_study" / "summary.json").read_text())["rows"]
    for c in case:
        tried = {r["variant"] for r in ROWS if (r["robot"], r["fall"]) == (c["robot"], c["fall"])}
        assert "nominal" in tried and len(tried) >= 2, (c["robot"], c["fall"])
