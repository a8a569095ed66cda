"""The verdict in words (`retarget.reports.verdict_text`): known answers on real falls (no reaction against limp on
the NAO), a head hit named with its speed, the ranking constraints first, ratios that read the way the report's
card reads them, spreads counted in variants, a search that found nothing better than its start shown once, and
the same lines in the page, in damage.json and on the terminal."""

from __future__ import annotations

import dataclasses
import json
import re

import pytest
from click.testing import CliRunner

from retarget.cli import cli
from retarget.damage.evaluate import ScoredFall, evaluate_named
from retarget.damage.feasibility import CONSTRAINTS, Feasibility
from retarget.damage.report import ValuableContact
from retarget.damage.spread import Range, Spread
from retarget.reports.damage_report import write_report
from retarget.reports.terms import MEASURE_NAMES
from retarget.reports.verdict_text import SearchOutcome, shown_falls, spread_entry, valuable_safe, verdict_lines

AFTER = 1.0  # s simulated after the trigger: enough for the NAO to land


@pytest.fixture(scope="module")
def falls(nao) -> list[ScoredFall]:
    """No reaction and limp after a push from behind: the head hits the ground in both; limp ranks best (it breaks
    the constraints less and does less damage)."""
    from retarget.sim.scenarios import scenario

    scen = scenario("push-front", after=AFTER)
    return [evaluate_named(nao, scen, "hold"), evaluate_named(nao, scen, "limp")]


def feasibility(**amounts: float) -> Feasibility:
    """Constraints with the given normalised violations (the others kept)."""
    return Feasibility(0.0, 0.0, 0.0, 0.0, (), {k: amounts.get(k, 0.0) for k in CONSTRAINTS})


def variant(f: ScoredFall, label: str, *, objective_unit_free: float, contacts: list[ValuableContact] | None = None,
            **amounts: float) -> ScoredFall:
    """`f` with another f*, other valuable-part contacts and other constraint violations (constructed falls)."""
    d = dataclasses.replace(f.damage, objective_unit_free=objective_unit_free, feasibility=feasibility(**amounts),
                            valuable_contacts=f.damage.valuable_contacts if contacts is None else contacts)
    return ScoredFall(label, f.result, d)


def test_hold_against_limp_names_the_head_hit_and_the_best_fall(falls):
    hold, limp = (f.damage for f in falls)
    (h,), (lc,) = hold.valuable_contacts, limp.valuable_contacts
    assert h.part == "head" and h.vertical_speed > h.max_vertical_speed and not valuable_safe(hold)
    lines = verdict_lines(falls)
    assert lines[0] == (f"The head is not safe in any fall: it hits the ground above its {h.max_vertical_speed:.2f} "
                        f"m/s limit (no reaction at {h.vertical_speed:.2f} m/s, limp at {lc.vertical_speed:.2f} m/s).")
    assert lines[1].startswith("No fall keeps every constraint, so the smallest violation decides: limp: valuable "
                               f"part too fast, impact too fast (violation {limp.feasibility.violation:.2f}); no "
                               "reaction:")
    r = hold.objective_unit_free / limp.objective_unit_free
    assert r > 1
    assert lines[2] == (f"limp does the least damage (f* = {limp.objective_unit_free:.4f}): {r:.3f}× less than no "
                        f"reaction (f* = {hold.objective_unit_free:.4f}).")
    # every main measure, against the other fall: the paper's f and each registered measure, with its unit
    measures = lines[3]
    assert measures.startswith(f"limp against no reaction: f {limp.objective:.3f} against {hold.objective:.3f} "
                               f"({hold.objective / limp.objective:.3f}× lower); {MEASURE_NAMES['peak_floor_force']} ")
    for name, v in limp.measures.items():
        assert f"{v:.4g} against {hold.measures[name]:.4g}" in measures, name
    assert "valuable-part hits 2 against 2 (the same)" in measures
    assert len(lines) == 4
    # the same answer whichever fall comes first: the best by its rank, not its place
    assert verdict_lines(falls[::-1])[2] == lines[2]


def test_the_ratio_reads_as_the_cards(nao, falls, tmp_path):
    """The verdict's "N× less than the reference" is the card's f*(reference) / f* of the best fall (> 1: less
    damage), and damage.json and the page open with the same lines."""
    summary = write_report(nao, falls, tmp_path, pictures=False)
    page = (tmp_path / "report.html").read_text()
    card = float(re.search(r'<td data-fall="1" data-key="ratio:objective_unit_free" data-value="([^"]+)"',
                           page).group(1))
    said = float(re.search(r"([\d.]+)× less than no reaction", summary["verdict"][2]).group(1))
    assert card > 1 and said == pytest.approx(card, abs=5e-4)
    opening = page[page.index('id="answer"'):page.index('id="headline"')]
    assert re.findall(r"<p>(.*?)</p>", opening) == [line.replace("&", "&amp;") for line in summary["verdict"]]
    assert json.loads((tmp_path / "damage.json").read_text())["verdict"] == summary["verdict"]


def test_a_safe_head_a_soft_touch_and_a_hit(falls):
    hold, limp = falls
    hit = hold.damage.valuable_contacts[0]
    soft = dataclasses.replace(hit, vertical_speed=0.3)
    off = variant(limp, "crouch", objective_unit_free=0.2, contacts=[])
    down = variant(limp, "roll", objective_unit_free=0.3, contacts=[soft])
    low = off.damage.clearance["head"]
    assert verdict_lines([off, down])[0] == (f"The head is safe in every fall: crouch keeps it off the ground (lowest "
                                             f"{low:.2f} m); roll sets it down at 0.30 m/s, within its 0.50 m/s "
                                             "limit.")
    assert verdict_lines([hold, off])[0] == (f"The head is safe only where crouch keeps it off the ground (lowest "
                                             f"{low:.2f} m); it hits the ground above its 0.50 m/s limit in no "
                                             f"reaction at {hit.vertical_speed:.2f} m/s.")
    assert verdict_lines([hold])[0] == (f"The head is not safe in no reaction: it hits the ground at "
                                        f"{hit.vertical_speed:.2f} m/s, above its 0.50 m/s limit.")
    assert verdict_lines([hold])[1] == (f"no reaction: damage f = {hold.damage.objective:.3f} (f* = "
                                        f"{hold.damage.objective_unit_free:.4f}); it breaks: valuable part too fast, "
                                        f"impact too fast (violation {hold.damage.feasibility.violation:.2f}).")


def test_constraints_rank_before_the_damage(falls):
    hold, limp = falls
    safe = variant(limp, "safe", objective_unit_free=0.5, contacts=[])  # keeps every constraint, more damage
    rough = variant(hold, "rough", objective_unit_free=0.25, valuable_speed=1.2)
    lines = verdict_lines([rough, safe])
    assert "Only safe keeps every constraint; rough: valuable part too fast (violation 1.20)." in lines
    assert "safe ranks best, constraints first (f* = 0.5000): 2.000× more damage than rough (f* = 0.2500)." in lines
    both = verdict_lines([variant(hold, "a", objective_unit_free=0.4, contacts=[]),
                          variant(limp, "b", objective_unit_free=0.1, contacts=[])])
    assert "Every fall keeps every constraint, so the damage decides." in both
    assert "b does the least damage (f* = 0.1000): 4.000× less than a (f* = 0.4000)." in both
    # every measure against one fall: the reference, or where the best is the reference the next in rank
    x, y = variant(limp, "x", objective_unit_free=0.3), variant(limp, "y", objective_unit_free=0.2)
    measured = [line.split(":")[0] for line in verdict_lines([hold, x, y]) if ": f " in line]
    assert measured == ["y against no reaction"]
    assert [line.split(":")[0] for line in verdict_lines([y, hold, x]) if ": f " in line] == ["y against x"]
    # one fall twice (a report of a fall against itself): as much damage, the same on every measure
    twice = verdict_lines([hold, hold])
    assert f"no reaction does the least damage (f* = {hold.damage.objective_unit_free:.4f}): as much as no reaction" \
           in twice[2]
    assert twice[3].startswith("no reaction against no reaction: f ") and "lower" not in twice[3]


def test_a_fall_that_was_not_scored_is_named(nao, falls):
    from retarget.sim.scenarios import scenario

    still = evaluate_named(nao, scenario("push-front", speed=0.05, max_wait=0.5), "hold", "pushed gently")
    assert still.damage.status == "no_fall"
    lines = verdict_lines([falls[1], still])
    assert lines[-1] == f"pushed gently was not scored (no_fall): {'; '.join(still.damage.problems)}."
    assert verdict_lines([still]) == [lines[-1]]


def _spread_of(f: ScoredFall, safe: int, hit: int) -> Spread:
    """A spread of `safe` variants with the head safe and `hit` with it hit (their f* ratios 1.2 and 0.8)."""
    ok = dataclasses.replace(f.damage, valuable_contacts=[])
    reports = (ok,) * safe + (f.damage,) * hit
    ratios = Range.of([1.2] * safe + [0.8] * hit)
    return Spread(tuple(f"v{i}" for i in range(safe + hit)), reports, reports, Range.of([0.5]), Range.of([0.5]),
                  ratios, ratios)


def test_a_spread_says_in_how_many_variants_the_head_is_safe(nao, falls, tmp_path):
    entry = spread_entry(_spread_of(falls[1], safe=3, hit=2))
    assert entry == {"min": 0.8, "median": 1.2, "max": 1.2, "n": 5, "valuable_safe": 3}
    lines = verdict_lines(falls, {"limp": entry})
    assert ("limp over 5 variants: the head is safe in 3 of 5; f*(no reaction) / f* from 0.800 to 1.200, median "
            "1.200: less damage than no reaction at the median, not in every variant.") in lines
    every = verdict_lines(falls, {"limp": {"min": 1.1, "median": 1.3, "max": 1.5}})
    assert any(line.endswith("less damage than no reaction in every variant.") for line in every)
    summary = write_report(nao, falls, tmp_path, pictures=False, spread={"limp": entry})
    assert summary["verdict"] == lines
    with pytest.raises(ValueError, match="counts 6 variants with its valuable parts safe"):
        write_report(nao, falls, tmp_path, pictures=False, spread={"limp": {**entry, "valuable_safe": 6}})


def test_a_search_that_found_nothing_better_shows_its_start_once(nao, falls, tmp_path):
    hold, limp = falls
    design = ScoredFall("designed", limp.result, limp.damage)  # the search's best is its start itself
    start = ScoredFall("start: limp", limp.result, limp.damage)
    search = SearchOutcome(start="start: limp", design="designed", best_is_start=True)
    assert [f.label for f in shown_falls([hold, start, design], search)] == ["no reaction", "start: limp"]
    lines = verdict_lines([hold, start, design], search=search)
    assert lines[0] == "The search found nothing better than its start: the design is start: limp itself (shown once)."
    assert not any("designed" in line for line in lines)
    entry = spread_entry(_spread_of(limp, safe=4, hit=1))
    summary = write_report(nao, [hold, start, design], tmp_path, pictures=False, search=search,
                           spread={"start: limp": entry, "designed": entry})
    assert [f["label"] for f in summary["falls"]] == ["no reaction", "start: limp"]
    assert summary["search"] == {"start": "start: limp", "design": "designed", "best_is_start": True}
    page = (tmp_path / "report.html").read_text()
    assert "the search found nothing better than its start" in page.lower() and "designed" not in page
    assert page.count('data-key="objective_unit_free"') == 2  # two columns: no reaction, the start
    # a search that did improve: the design against its start, constraints first
    better = variant(limp, "designed", objective_unit_free=limp.damage.objective_unit_free / 2)
    improved = verdict_lines([hold, start, better], search=dataclasses.replace(search, best_is_start=False))
    assert improved[0] == ("The search improved on its start (start: limp): the design ranks above it, doing "
                           "2.000× less damage by f*.")
    with pytest.raises(ValueError, match="the search's start 'start: crouch' is not one of the falls"):
        verdict_lines(falls, search=SearchOutcome("start: crouch", "designed", False))


def test_score_and_compare_print_the_verdict(tmp_path):
    out = tmp_path / "cmp"
    res = CliRunner().invoke(cli, ["compare", "hold", "limp", "--after", str(AFTER), "-o", str(out)])
    assert res.exit_code == 0, res.output
    saved = json.loads((out / "damage.json").read_text())
    printed = res.output[res.output.index("verdict:\n"):].splitlines()[1:1 + len(saved["verdict"])]
    assert [line.strip() for line in printed] == saved["verdict"]
    assert "The head is not safe in any fall" in saved["verdict"][0]
