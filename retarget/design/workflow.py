"""The one design workflow: search (`retarget.design.search.design_fall`), verdict (`retarget.design.verdict.judge`),
files and report, configured by one `DesignConfig`. `retarget optimize`, `retarget demo`, `retarget library build`
and the studies call `run_design` and only print what it returns (`retarget sweep` and the designer's "Optimize"
run its search, `design_fall`, with the same `DesignConfig`).

Files in `out`: best.json (the design), search.json and start_<name>/ (the search), verdict.json (the falls compared,
their spreads over the uncertainty set, the warnings, the design goal's parts met or not, `retarget.design.goal`, the
provenance) and, with `report`, report/ (`write_report`, the goal's sentences after the verdict's).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from retarget.design.goal import goal_check
from retarget.design.optimizer import AGGREGATES
from retarget.design.search import DesignConfig, SearchResult, design_fall
from retarget.design.strategies import strategy_seeds
from retarget.design.verdict import DESIGNED, Verdict, judge
from retarget.io import provenance, write_json_atomic
from retarget.reports.damage_report import write_report
from retarget.robots.model import Robot
from retarget.sequence import FallSequence, save_sequence
from retarget.sim.scenarios import Scenario

if TYPE_CHECKING:
    from retarget.design.backends import Backend


@dataclass(frozen=True)
class DesignResult:
    """What `design` made: the search's result, the verdict (the falls compared, their spreads, the warnings), the
    starts it searched from (name -> sequence), the output folder, the report's folder (None: no report) and the
    design goal's record (`retarget.design.goal.goal_record`; None where it was not checked: no spread)."""

    search: SearchResult
    verdict: Verdict
    starts: dict[str, FallSequence]
    out: Path
    report: Path | None
    goal: dict | None = None

    @property
    def best(self) -> FallSequence:
        """The designed fall (the search's best)."""
        return self.search.best

    def search_line(self) -> str:
        """One line on the search: its best start, the design's cost (at the judged step) and whether CMA-ES
        improved on the start."""
        res = self.search
        step = f" ({res.search_cost:.3f} at the search's step)" if res.best_cost != res.search_cost else ""
        return (f"best start {res.winner} (cost {res.start_costs[res.winner]:.3f}); design cost {res.best_cost:.3f}"
                f"{step}: " + ("refined by CMA-ES" if res.refined else "the search found nothing better than its "
                                                                        "start"))


def design_starts(robot: Robot, scen: Scenario, config: DesignConfig,
                  seeds: Mapping[str, FallSequence] | None = None) -> dict[str, FallSequence]:
    """The starts a design searches from: the strategy seeds for `scen`'s push direction (unless
    `config.strategies` is False), then `seeds` (name -> sequence)."""
    out = dict(strategy_seeds(robot, scen.push.direction if scen.push else "front")) if config.strategies else {}
    out.update(seeds or {})
    return out


def describe(robot: Robot, scen: Scenario, config: DesignConfig, starts: Mapping[str, FallSequence]) -> str:
    """One line saying what a design will do (robot, scenario, starts, budget, seed, parameterisation, sample)."""
    return (f"designing a {scen.name} fall on {robot.name} from {len(starts)} start(s) ({', '.join(starts)}), "
            f"budget {config.budget} evaluations, seed {config.seed}, parameterization {config.parameterization}, "
            f"sample {config.sample}" + ("" if config.aggregate == "mean" else
                                         f" (cost: its {AGGREGATES[config.aggregate]})"))


def run_design(robot: Robot, scen: Scenario, out: str | Path, config: DesignConfig | None = None, *,
           seeds: Mapping[str, FallSequence] | None = None, scenarios: list[Scenario] | None = None,
           with_spread: bool = True, report: bool = True, report_dir: str | Path | None = None,
           shown_starts: tuple[str, ...] = (), inputs: Mapping[str, Any] | None = None,
           progress: Callable[[int, float], None] | None = None, backend: Backend | None = None,
           warnings_so_far: Callable[[], list[str]] | None = None) -> DesignResult:
    """Design a fall for `robot` in `scen` and judge it: the search (`design_fall` with `config`, default
    `DesignConfig()`, from the strategy seeds and `seeds`; `scenarios`: the candidates' scenarios instead of the
    config's sample), then the verdict (`judge`: the design, its start and no reaction at the scenario's own step,
    with `with_spread` over the whole uncertainty set; `shown_starts`: other starts shown beside the winning one),
    with `with_spread` the design goal (`retarget.design.goal.goal_check` over the same set, the design's spread
    reused: 3 more falls per variant), then the files (module doc) and, with `report`, the report in `report_dir`
    (default out/report). `inputs`: the input files by role, recorded with their hashes in verdict.json's
    provenance. `progress(n, best)`: as the search's evaluations finish. `warnings_so_far()`: the warnings printed
    while it ran (the CLI's), recorded in best.json's and verdict.json's provenance."""
    config = config or DesignConfig()
    out = Path(out)
    starts = design_starts(robot, scen, config, seeds)
    res = design_fall(robot, scen, out, config, seeds=dict(seeds or {}), scenarios=scenarios, progress=progress,
                      backend=backend)
    verdict = judge(robot, scen, res, starts, with_spread=with_spread, shown=shown_starts)
    goal = goal_check(robot, scen, res.best, design_spread=verdict.spreads[DESIGNED]) if with_spread else None
    said = warnings_so_far() if warnings_so_far else []
    kept = res.best.provenance.get("warnings")
    kept = [w for w in kept if isinstance(w, str)] if isinstance(kept, list) else []
    best = replace(res.best, provenance={**res.best.provenance, "warnings": list(dict.fromkeys(kept + said))})
    res = replace(res, best=best)
    save_sequence(best, out / "best.json")
    prov = provenance(dict(inputs or {}), scenario=scen.as_dict(), design=config.as_dict(), with_spread=with_spread)
    prov["warnings"], prov["design_warnings"] = said, verdict.warnings
    write_json_atomic(out / "verdict.json", {
        "warnings": verdict.warnings, "refined": res.refined, "winner": res.winner,
        "spreads": {k: v.as_dict() for k, v in verdict.spreads.items()},
        "falls": [{"label": f.label, "damage": f.damage.as_dict()} for f in verdict.falls],
        "verdict": verdict.lines(), "goal": goal, "provenance": prov})
    folder = None
    if report:
        folder = Path(report_dir) if report_dir is not None else out / "report"
        write_report(robot, verdict.falls, folder, provenance=prov, spread=verdict.report_spread(),
                     search=verdict.search, notes=goal["lines"] if goal else ())
    return DesignResult(res, verdict, starts, out, folder, goal)
