"""A fall library over every direction: the robot pushed from `directions` directions at each push strength on
each floor, with the library in the loop (`simulate_library`) both picking one fall and interpolating between the
two around the direction (`FallLibrary.blend`), once with no reaction, and once with each of the library's falls
played alone whatever the direction (the best of them is "the best single sequence": the one with the highest
median ratio). Ratios are f*(no reaction) / f* (above 1: less damage than not reacting); "library" is the
library's own mode, and the summary says whether the other measures better. Each fall's constraints are kept too
(`retarget.damage.feasibility`: its violation, 0 when feasible), so the summary also judges the library as every
comparison of falls does, constraints first: in how many pushes it is feasible, in how many it is feasible wherever
no reaction or one of its falls played alone is, and in how many it ranks above no reaction (`order_cost`).

The pushes are `push-front` turned by the direction (deg, counter-clockwise: 0 falls front, 90 left, 180 back); the
strengths are multiples of the scenario's push speed.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import statistics
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from retarget.damage.feasibility import order_cost
from retarget.damage.score import score
from retarget.errors import RetargetError, warn
from retarget.io import write_error
from retarget.library.closed_loop import simulate_library
from retarget.library.library import FallLibrary, library_to_dict
from retarget.robots.model import Robot
from retarget.sim.rollout import run_to_trigger, simulate_jobs
from retarget.sim.scenarios import Scenario, scenario

STRENGTHS = (0.7, 1.0, 1.3)  # push speed multiples
CASE_FORMAT = 2  # the journal's cases: 2 keeps the violations (a journal of format 1 is started again)


@dataclass(frozen=True)
class Case:
    """One push of the evaluation and its damage: direction (deg), strength (the push's speed, m/s), floor; the fall the
    library picked and the tilt direction it measured (deg); f* with the library in its own mode and in the other
    (picking / interpolating), with no reaction and with each single fall (name → f*); valuable parts on the floor
    with the library; the violations of the constraints (0: feasible) of the library's fall, no reaction's and each
    single fall's. f* and the violation are None where that fall was not scored (the robot did not fall, or it
    diverged; the violations also in evaluations written before they were kept)."""

    direction_deg: float
    strength: float
    floor: str
    picked: str | None
    measured_deg: float | None
    f_library: float | None
    f_other_mode: float | None
    f_none: float | None
    f_single: dict[str, float | None]
    library_valuable: tuple[str, ...]
    v_library: float | None = None
    v_none: float | None = None
    v_single: dict[str, float | None] | None = None

    @staticmethod
    def from_dict(d: dict) -> Case:
        """A case from its JSON object (`dataclasses.asdict`)."""
        return Case(**{**d, "library_valuable": tuple(d["library_valuable"])})

    def ratio(self, f: float | None) -> float | None:
        return None if f is None or self.f_none is None or f <= 0 else self.f_none / f

    def judged(self) -> bool:
        """Whether the constraints of the library's fall, no reaction's and every single fall's are known."""
        return (self.v_library is not None and self.v_none is not None and self.v_single is not None
                and None not in self.v_single.values() and self.f_library is not None and self.f_none is not None)

    def feasible_where_any_is(self) -> bool:
        """The library's fall is feasible, or neither no reaction nor any single fall is (`judged` cases)."""
        return self.v_library == 0.0 or (self.v_none > 0.0 and all(v > 0.0 for v in self.v_single.values()))

    def above_no_reaction(self) -> bool:
        """The library's fall ranks above no reaction's, constraints first (`order_cost`; `judged` cases)."""
        return order_cost(self.v_library, self.f_library) < order_cost(self.v_none, self.f_none)


@dataclass(frozen=True)
class Evaluation:
    """The cases, the best single fall, and the summary: min / median / max ratios (library, best single), the
    worst direction (the lowest median ratio of the library) and how often a valuable part touched the floor."""

    robot: str
    cases: tuple[Case, ...]
    best_single: str
    summary: dict

    def as_dict(self) -> dict:
        return {"robot": self.robot, "best_single": self.best_single, "summary": self.summary,
                "cases": [asdict(c) for c in self.cases]}


def _f(report) -> float | None:
    return report.objective_unit_free if report.status == "ok" else None


def _v(report) -> float | None:
    return report.feasibility.violation if report.status == "ok" and report.feasibility is not None else None


def library_push(base: Scenario, direction_deg: float, strength: float, floor: str) -> Scenario:
    """One push of the evaluation (module doc): `base` turned by `direction_deg` (deg), its push speed times
    `strength`, on `floor` (with that floor's own friction)."""
    return replace(base, floor=floor, friction=None,
                   push=replace(base.push, angle_deg=direction_deg, speed=base.push.speed * strength))


def evaluate_library(robot: Robot, library: FallLibrary, *, directions: int = 36,
                     strengths: Sequence[float] = STRENGTHS, floors: Sequence[str] = ("hard", "carpet"),
                     base: Scenario | None = None, workers: int = 1,
                     progress: Callable[[int, int], None] | None = None,
                     journal: str | Path | None = None) -> Evaluation:
    """Evaluate `library` on `robot` (module doc); `base` gives the push's speed, timing and the simulated span
    (default `push-front`); the pushes are shared among `workers` processes (the closed loop steps in Python, so
    threads would not run it in parallel); `progress(done, total)` after each push. With a `journal` file each
    finished push is appended to it (flushed and fsynced) and the pushes it already holds for the same library and
    settings are not simulated again, so an interrupted evaluation resumes. The same inputs give the same numbers
    whatever the number of workers and interruptions."""
    base = base or scenario("push-front")
    grid = [(360.0 * k / directions, s, fl) for fl in floors for s in strengths for k in range(directions)]
    scens = [library_push(base, a, s, fl) for a, s, fl in grid]
    cases: list[Case | None] = [None] * len(grid)
    log = _Journal(journal, _fingerprint(library, base),
                   [(sc.push.angle_deg, sc.push.speed, sc.floor) for sc in scens]) if journal else None
    if log:
        for k, case in log.done.items():
            cases[k] = case
    todo = [k for k in range(len(grid)) if cases[k] is None]
    done = len(grid) - len(todo)
    if progress and done:
        progress(done, len(grid))
    if workers <= 1:
        for k in todo:
            cases[k] = evaluate_case(robot, library, scens[k])
            done += 1
            if log:
                log.add(k, cases[k])
            if progress:
                progress(done, len(grid))
    else:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            futures = {pool.submit(_case_in_worker, str(robot.folder), library, scens[k]): k for k in todo}
            for future in as_completed(futures):
                k = futures[future]
                cases[k] = future.result()
                done += 1
                if log:
                    log.add(k, cases[k])
                if progress:
                    progress(done, len(grid))
    return summarize(robot.name, cases, [f.name for f in library.falls], library.blend)


def _fingerprint(library: FallLibrary, base: Scenario) -> str:
    """What the journal's pushes depend on: the library and the base scenario (SHA-256 of their JSON)."""
    text = json.dumps([library_to_dict(replace(library, provenance={})), base.as_dict(), CASE_FORMAT], sort_keys=True,
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class _Journal:
    """The finished pushes of an evaluation, one JSON line each after a header line with the fingerprint; a line
    whose case is not the push of its place in `grid` (direction deg, push speed m/s, floor) or holds no numbers
    where f* belongs is dropped (its push runs again)."""

    def __init__(self, path: str | Path, fingerprint: str, grid: Sequence[tuple[float, float, str]]) -> None:
        self.path, self.done = Path(path), {}
        lines = self._lines()
        header = _json_line(lines[0]) if lines else None
        if header != {"fingerprint": fingerprint}:
            if lines:
                warn("it holds pushes of another library or other settings; starting again", file=self.path,
                     fix="give another output folder to keep both")
            self._write([json.dumps({"fingerprint": fingerprint})])
            return
        for number, line in enumerate(lines[1:], 2):
            row = _json_line(line)
            try:
                k = int(row["push"])
                case = Case.from_dict(row["case"])
                if not 0 <= k < len(grid) or not _is_case(case, grid[k]):
                    raise ValueError(k)
            except (TypeError, KeyError, ValueError):
                warn("a cut or damaged line (or one of other directions, strengths or floors) is dropped; its push "
                     "runs again", file=self.path, where=f"line {number}")
                continue
            self.done[k] = case
        self._write([lines[0], *(json.dumps({"push": k, "case": asdict(c)}) for k, c in sorted(self.done.items()))])

    def _lines(self) -> list[str]:
        """The journal's lines ([] where there is none); one that cannot be read is a `RetargetError`."""
        if not self.path.exists():
            return []
        try:
            return self.path.read_bytes().decode("utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise RetargetError(f"cannot read the evaluation's journal: {getattr(exc, 'strerror', None) or exc}",
                                file=self.path, fix="give another output folder, or remove this file") from None

    def _write(self, lines: list[str]) -> None:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text("\n".join(lines) + "\n")
        except OSError as exc:
            raise write_error(self.path, exc) from None

    def add(self, k: int, case: Case) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps({"push": k, "case": asdict(case)}) + "\n")
            f.flush()
            os.fsync(f.fileno())


def _is_case(case: Case, push: tuple[float, float, str]) -> bool:
    """Whether a journal's case is that of `push` (direction deg, push speed m/s, floor) with f* a number or None
    throughout (a journal of the same library and base scenario but other directions, strengths or floors)."""
    fs = [case.f_library, case.f_other_mode, case.f_none, *case.f_single.values()] \
        if isinstance(case.f_single, dict) else [None, "not a dict"]
    return ((case.direction_deg, case.strength, case.floor) == tuple(push)
            and all(f is None or (isinstance(f, int | float) and not isinstance(f, bool) and math.isfinite(f))
                    for f in fs))


def _json_line(line: str):
    try:
        return json.loads(line)
    except ValueError:
        return None


def evaluate_case(robot: Robot, library: FallLibrary, scen: Scenario) -> Case:
    """One push (`scen`, a turned `push-front`) scored with the library, with no reaction and with each fall alone,
    all three under the library's detector and control loop (what the library's closed loop runs)."""
    scen = replace(scen, detector=library.detector, control_period=library.control_period_s)
    pre = run_to_trigger(robot, scen)
    (none,), alone = simulate_jobs(robot, [(replace(scen, reaction="hold"), pre, [None]),
                                           (scen, pre, [f.sequence for f in library.falls])], nthread=1)
    result, runtime = simulate_library(robot, scen, library)
    lib_report = score(result, robot)
    other, _ = simulate_library(robot, scen, replace(library, blend=not library.blend))
    none_report, singles = score(none, robot), [score(r, robot) for r in alone]
    return Case(scen.push.angle_deg, scen.push.speed, scen.floor, runtime.fall.name if runtime.fall else None,
                runtime.direction_deg, _f(lib_report), _f(score(other, robot)), _f(none_report),
                {f.name: _f(d) for f, d in zip(library.falls, singles)},
                tuple(c.part for c in lib_report.valuable_contacts), _v(lib_report), _v(none_report),
                {f.name: _v(d) for f, d in zip(library.falls, singles)})


def _case_in_worker(robot_folder: str, library: FallLibrary, scen: Scenario) -> Case:
    from retarget.robots.model import load_robot

    return evaluate_case(load_robot(robot_folder), library, scen)


def _range(values: list[float]) -> dict:
    return ({"min": min(values), "median": statistics.median(values), "max": max(values)} if values
            else {"min": None, "median": None, "max": None})


def _constraints(cases: list[Case], best: str) -> dict:
    """Constraints first (module doc), over the cases whose violations are known (`Case.judged`): how many, and in
    how many the library's fall, no reaction's and the best single fall's are feasible, the library's is feasible
    wherever another tried is, and it ranks above no reaction."""
    judged = [c for c in cases if c.judged()]
    return {"judged": len(judged), "library_feasible": sum(c.v_library == 0.0 for c in judged),
            "no_reaction_feasible": sum(c.v_none == 0.0 for c in judged),
            "best_single_feasible": sum(c.v_single[best] == 0.0 for c in judged),
            "feasible_where_any_is": sum(c.feasible_where_any_is() for c in judged),
            "above_no_reaction": sum(c.above_no_reaction() for c in judged)}


def summarize(robot: str, cases: list[Case], names: list[str], blend: bool = False) -> Evaluation:
    """The summary of evaluated cases (see `Evaluation`) of a library that picks (`blend` False) or interpolates."""
    single_median = {n: _range([r for c in cases if (r := c.ratio(c.f_single[n])) is not None])["median"]
                     for n in names}
    best = max(names, key=lambda n: -np.inf if single_median[n] is None else single_median[n])
    lib = [r for c in cases if (r := c.ratio(c.f_library)) is not None]
    by_dir: dict[float, list[float]] = {}
    for c in cases:
        if (r := c.ratio(c.f_library)) is not None:
            by_dir.setdefault(c.direction_deg, []).append(r)
    per_dir = {d: statistics.median(v) for d, v in sorted(by_dir.items())}
    worst = min(per_dir, key=per_dir.get) if per_dir else None
    other = _range([r for c in cases if (r := c.ratio(c.f_other_mode)) is not None])
    single = _range([r for c in cases if (r := c.ratio(c.f_single[best])) is not None])
    mode, other_mode = ("interpolate", "pick") if blend else ("pick", "interpolate")
    summary = {"mode": mode, "library": _range(lib), "other_mode": {"mode": other_mode, **other},
               "other_mode_better": bool(lib) and other["median"] is not None
               and other["median"] > statistics.median(lib), "best_single": single,
               "single_medians": single_median, "per_direction_median": per_dir, "worst_direction_deg": worst,
               "scored": len(lib), "cases": len(cases),
               "valuable_on_floor": sum(1 for c in cases if c.library_valuable),
               "constraints": _constraints(cases, best)}
    return Evaluation(robot, tuple(cases), best, summary)
