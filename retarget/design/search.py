"""A design search that can win: several starts (the strategy seeds and any human falls), each scored first at the
search's step and at the judged step, the best ones as judged refined by CMA-ES (`retarget.design.optimizer.optimize`),
every start and every run a candidate for the best.
By default the runs form a portfolio of parameterisations (`run_parameterizations`): every joint's angle from the
best start, the strategy basis from the next.

Candidates are scored over a sample of the uncertainty set (`retarget.sim.uncertainty.SAMPLES`: by default nominal,
weaker and stronger push, lower friction; "broad" adds the turned pushes, the other floor and the damping), at a
search time step of 1 ms and 2 s after the reaction's start (the fall is over by then): cheap enough for a few
hundred candidates a minute on two cores. The 1 ms step is not converged for every fall (docs/reachability.md), so
the best is chosen at the judged step: every start and each run's `DEFAULT_CONFIRM` best candidates are scored
again on the same sample at the scenario's own (default 0.5 ms) step and span, and the cheapest there wins; these
evaluations come on top of the budget. The figures a user reads come from re-scoring the result at the default
time step over the whole set (`retarget.damage.spread`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from retarget.design.optimizer import (
    MAX_SEED,
    PARAMETERIZATIONS,
    Evaluator,
    OptimizeResult,
    Penalties,
    check_budget,
    check_seed,
    optimize,
)
from retarget.design.strategies import strategy_seeds
from retarget.errors import RetargetError
from retarget.io import provenance, write_json_atomic
from retarget.robots.model import Robot
from retarget.sequence import FallSequence, save_sequence
from retarget.sim.scenarios import Scenario
from retarget.sim.uncertainty import DEFAULT_SAMPLE, sample
from retarget.validate import number, work, writable_folder

if TYPE_CHECKING:
    from retarget.design.backends import Backend

SEARCH_TIMESTEP = 0.001  # s
DEFAULT_PENALTIES = Penalties()
# the same cost without the valuable-part goal (touching, clearance): a design made with it and one made without it
# give the goal's price in f*
NO_VALUABLE_GOAL = replace(DEFAULT_PENALTIES, valuable_touch=0.0, valuable_speed=0.0, clearance=0.0)
SEARCH_AFTER = 2.0  # s simulated after the reaction starts
DEFAULT_CONFIRM = 4  # best candidates of each CMA-ES run ranked again, with the starts, at the judged time step
MAX_STARTS = 64  # CMA-ES runs of one search (lifted by RETARGET_NO_LIMITS=1 or --no-limits): each its own folder


@dataclass(frozen=True)
class SearchResult:
    """The best fall found (`best`, with its cost at the judged step where the candidates were ranked again there,
    else at the search's), which start it came from (`winner`), every start's cost at the search's step, the CMA-ES
    runs (start name -> result), and the best's cost parts averaged over the scenarios (also where the cost is the
    worst scenario's: `aggregate` "max", or a registered one)."""

    best: FallSequence
    best_cost: float
    winner: str
    refined: bool  # the best came from CMA-ES (False: a start itself was best)
    start_costs: dict[str, float]
    runs: dict[str, OptimizeResult]
    cost_parts: dict[str, float]
    out: Path
    search_cost: float  # the best's cost at the search's step (`best_cost`: as judged, where it was confirmed)


def search_scenarios(scen: Scenario, sample_name: str = DEFAULT_SAMPLE,
                     timestep: float = SEARCH_TIMESTEP) -> list[Scenario]:
    """The scenarios a candidate is scored on: the sample `sample_name` (`retarget.sim.uncertainty.SAMPLES`) of
    `scen`'s uncertainty set at the search's time step `timestep` (s; a variant's own finer step is kept)."""
    if not timestep > 0:
        raise RetargetError(f"search time step {timestep} s is not positive", fix="give a step such as 0.001 s")
    return [replace(v, timestep=max(v.timestep, timestep), after=SEARCH_AFTER) for _, v in sample(scen, sample_name)]


def mean_parts(scenario_parts: list[dict]) -> dict[str, float]:
    """The cost parts of one candidate averaged over its scenarios."""
    keys = [k for k, v in scenario_parts[0].items() if isinstance(v, (int, float))]
    return {k: float(np.mean([p.get(k, 0.0) for p in scenario_parts])) for k in keys}


PORTFOLIO = "portfolio"
SEARCH_PARAMETERIZATIONS = (*PARAMETERIZATIONS, PORTFOLIO)
DEFAULT_SEARCH_PARAMETERIZATION = PORTFOLIO


def run_parameterizations(parameterization: str, n_runs: int) -> list[str]:
    """The parameterisation of each CMA-ES run (best start first): the one named, or for "portfolio" every joint's
    angle from the best start and the strategy basis from the next, alternating (no one parameterisation wins on
    every fall: docs/parameterization.md)."""
    if parameterization not in SEARCH_PARAMETERIZATIONS:
        raise RetargetError(f"unknown parameterization {parameterization!r}",
                            fix=f"use one of {', '.join(SEARCH_PARAMETERIZATIONS)}")
    if parameterization != PORTFOLIO:
        return [parameterization] * n_runs
    return [("joints", "basis")[k % 2] for k in range(n_runs)]


@dataclass(frozen=True)
class DesignConfig:
    """The design search's settings, with the one set of defaults `retarget optimize`, `retarget demo`, `retarget
    sweep`, the designer's "Optimize" and the studies share. `budget`: candidate evaluations in all, the starts' own
    included (the confirmation's re-scoring comes on top); `n_starts`: how many of the best starts CMA-ES refines;
    `seed`: the random seed (same seed, same design); `strategies`: start from the strategy seeds too
    (`retarget.design.strategies`); `parameterization`: what CMA-ES varies (`SEARCH_PARAMETERIZATIONS`);
    `n_keyframes`, `step` (s between keyframes of a designed fall), `sigma0` and `popsize` (None: CMA-ES's default):
    the CMA-ES runs' own options (`retarget.design.optimizer.optimize`); `sample`: the uncertainty set's sample a
    candidate is scored on (`retarget.sim.uncertainty.SAMPLES`); `aggregate`: its cost over that sample (mean, max
    or one registered by `retarget.design.optimizer.register_aggregate`); `penalties`: the design cost's weights;
    `confirm`: each run's best candidates ranked again at the judged step (0: the search's ranking stands);
    `search_timestep` (s): the step candidates are scored at; `resume`: resume the CMA-ES runs from their
    histories."""

    budget: int = 300
    n_starts: int = 2
    seed: int = 1
    strategies: bool = True
    parameterization: str = DEFAULT_SEARCH_PARAMETERIZATION
    n_keyframes: int = 4
    step: float = 0.25
    sigma0: float = 0.3
    popsize: int | None = None
    sample: str = DEFAULT_SAMPLE
    aggregate: str = "mean"
    penalties: Penalties = DEFAULT_PENALTIES
    confirm: int = DEFAULT_CONFIRM
    search_timestep: float = SEARCH_TIMESTEP
    resume: bool = True

    def as_dict(self) -> dict:
        """The settings as JSON-ready values (the penalties as their weights), as the design's provenance holds
        them."""
        return {**{k: v for k, v in self.__dict__.items() if k != "penalties"}, "penalties": asdict(self.penalties)}


def design_fall(robot: Robot, scen: Scenario, out: str | Path, config: DesignConfig | None = None, *,
                seeds: dict[str, FallSequence] | None = None, scenarios: list[Scenario] | None = None,
                progress: Callable[[int, float], None] | None = None, nthread: int | None = None,
                backend: Backend | None = None) -> SearchResult:
    """Design a fall for `robot` in `scen` (module doc) with the settings `config` (default `DesignConfig()`):
    `config.budget` candidate evaluations in all, starts included, from the strategy seeds (unless
    `config.strategies` is False) and `seeds` (name -> sequence, e.g. a retargeted human fall). `scenarios`: score
    the candidates on these instead of the sample `config.sample` of `scen`'s set (e.g. one variant alone, or a
    sweep's scenario set). `progress(n, best)`: called as evaluations finish. `backend`: where candidates are rolled
    out (None: here, on `nthread` threads; `retarget.design.backends`). Writes out/best.json, out/search.json (with
    every confirmed candidate's two costs) and one folder per CMA-ES run (out/start_<name>/)."""
    c = config or DesignConfig()
    strategies, penalties, aggregate, confirm = c.strategies, c.penalties, c.aggregate, c.confirm
    parameterization, n_keyframes, sample_name, resume = c.parameterization, c.n_keyframes, c.sample, c.resume
    seed, budget, n_starts = c.seed, c.budget, c.n_starts
    seed, budget = check_seed(seed), check_budget(budget)
    n_starts = work(int(number(n_starts, "--starts", lo=1, integer=True)), "--starts", MAX_STARTS, "refined starts")
    out = writable_folder(out)  # before the starts are scored: their results would be lost
    starts: dict[str, FallSequence] = {}
    if strategies:
        direction = scen.push.direction if scen.push is not None else "front"
        starts.update(strategy_seeds(robot, direction))
    starts.update(seeds or {})
    if not starts:
        raise RetargetError("nothing to start the design from", fix="give a fall sequence or allow the strategies")
    if budget < len(starts) + n_starts:
        raise RetargetError(f"budget {budget} is too small for {len(starts)} starts and {n_starts} refinements",
                            fix=f"give --budget {len(starts) + 8 * n_starts} or more")
    if scenarios is None:
        scenarios = search_scenarios(scen, sample_name, c.search_timestep)
    else:
        sample_name = "given"
    evaluate = Evaluator(robot, scenarios, penalties, aggregate, nthread, backend)
    scored = evaluate(list(starts.values()))
    start_costs = {name: float(c) for name, (c, _) in zip(starts, scored)}
    if progress:
        progress(len(starts), min(start_costs.values()))
    judged = [replace(sc, timestep=scen.timestep, after=scen.after) for sc in scenarios]
    judging = confirm > 0 and judged != scenarios
    # the starts as they are judged (at the scenario's own step; confirmed below in any case): the search's coarser
    # step ranks them otherwise (the demo's B-Human start: 103.38 at 1 ms, 78.25 at 0.5 ms, first of nine there and
    # third at 1 ms), and the runs are spent on the starts that are best where it counts
    start_judged = Evaluator(robot, judged, penalties, aggregate, nthread, backend)(list(starts.values())) \
        if judging else scored
    judged_costs = {name: float(c) for name, (c, _) in zip(starts, start_judged)}
    ranked = sorted(judged_costs, key=judged_costs.get)[:n_starts]
    share = (budget - len(starts)) // len(ranked)
    runs = {}
    kinds = run_parameterizations(parameterization, len(ranked))
    for k, name in enumerate(ranked):
        runs[name] = optimize(robot, starts[name], scenarios, out / f"start_{name}", budget=share,
                              seed=(seed + k) % (MAX_SEED + 1),
                              penalties=penalties, resume=resume, progress=progress, evaluator=evaluate,
                              parameterization=kinds[k], n_keyframes=n_keyframes, aggregate=aggregate, step=c.step,
                              sigma0=c.sigma0, popsize=c.popsize)
    # every start and each run's `confirm` best candidates (its best at least), as (start, refined, sequence, search
    # cost, its parts)
    candidates = [(name, False, seq, c, parts) for (name, seq), (c, parts) in zip(starts.items(), scored)]
    for name, r in runs.items():
        candidates += [(name, True, seq, c, seq.diagnostics["scenarios"])
                       for c, seq in r.leaders(robot, max(1, confirm))]
    confirmation = None
    if judging:
        # the search's coarser step ranks some falls wrongly (docs/reachability.md: a fall can look three times
        # better at 1 ms than at the converged 0.5 ms): the candidates are ranked again as they are judged (the
        # starts' judged costs are those above)
        refinements = [x for x in candidates if x[1]]
        confirmed = [*start_judged, *Evaluator(robot, judged, penalties, aggregate, nthread, backend)(
            [x[2] for x in refinements])]
        pick = int(np.argmin([cost for cost, _ in confirmed]))
        confirmation = {"timestep": scen.timestep, "after": scen.after,
                        "candidates": [{"start": x[0], "refined": x[1], "search_cost": x[3], "cost": j[0]}
                                       for x, j in zip(candidates, confirmed)], "pick": pick}
        winner, refined, best, search_cost, _ = candidates[pick]
        best_cost, scenario_parts = confirmed[pick]
        best = replace(best, diagnostics={**best.diagnostics, "cost": best_cost, "search_cost": search_cost,
                                          "scenarios": scenario_parts})
    else:
        pick = int(np.argmin([x[3] for x in candidates]))
        winner, refined, best, search_cost, scenario_parts = candidates[pick]
        best_cost = search_cost
    parts = mean_parts(scenario_parts)
    best = replace(best, provenance={**best.provenance, "search": provenance(
        None, robot=robot.name, scenario=scen.as_dict(),
        **{**c.as_dict(), "sample": sample_name, "search_timestep": scenarios[0].timestep},
        starts=list(starts), winner=winner, refined=refined,
        **({"scenarios": [sc.as_dict() for sc in scenarios]} if sample_name == "given" else {})
    )["parameters"]})
    save_sequence(best, out / "best.json")
    write_json_atomic(out / "search.json", {
        "robot": robot.name, "scenario": scen.as_dict(), "budget": budget, "parameterization": parameterization,
        "n_keyframes": n_keyframes, "sample": sample_name, "aggregate": aggregate, "winner": winner, "refined": refined,
        "best_cost": best_cost, "search_cost": search_cost, "confirmation": confirmation, "cost_parts": parts,
        "start_costs": start_costs,
        "runs": {n: {"seed_cost": r.seed_cost, "best_cost": r.best_cost, "evaluations": r.evaluations,
                     "best_is_seed": r.best_is_seed, "parameterization": kind}
                 for (n, r), kind in zip(runs.items(), kinds)},
        "search_scenarios": [s.as_dict() for s in scenarios]})
    return SearchResult(best, float(best_cost), winner, refined, start_costs, runs, parts, out, float(search_cost))
