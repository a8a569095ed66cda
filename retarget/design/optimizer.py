"""Design better falls automatically: CMA-ES over the keyframes and the stiffness timeline of a start sequence.

Parameterisation (`Design`): the start's keyframes; per keyframe either the angle of every motor-driven joint,
offset by x in units of `step` times the joint's range (so σ means the same share of every joint's range;
"joints"), or the coefficients of a few posture directions taken from the strategy seeds (crouch, brace, roll and
the chin tuck, each split by joint group; x = 1 adds the whole of one strategy's change from standing to that
group; "basis", `strategy_basis`); the stiffness scale of each joint group (legs, arms, trunk), offset by x times
`stiffness_step` and clipped to [0, 1]; and one global log time scale. Angles are clipped to the joint ranges, the
servos' rate limiter keeps the joint speeds and stiffness changes. Coupled joints (the NAO's RHipYawPitch)
follow their leader.

Cost of a candidate in one scenario (`penalised_cost`): constraints first, as every comparison of falls
(`retarget.damage.feasibility`): a feasible candidate costs its damage, an infeasible one more than any feasible one
plus its violation (valuable parts' speed, impact speeds, joint ranges, torque on a range limit, time held over the
rating, each weighted by `Penalties`), so the search first makes a fall feasible, then less damaging. The damage: its
objective relative to the no-reaction fall's in the same scenario (the unit-free f* by default: a ratio below 1 is a
fall better than not reacting), times one plus penalty fractions, capped at `Penalties.cap`: each valuable part
touching the ground (a goal: the report shows its price), a smooth one while a valuable part comes within a margin of
the floor, impulses over their thresholds, and any registered damage measure that declares a penalty. A candidate
whose simulation diverged or where the robot did not fall costs `FAIL_COST`. Over several scenarios the cost is their
mean (default), worst case, or a registered aggregate's (`aggregate_costs`, `register_aggregate`).

Runs are reproducible (fixed seed) and show progress. Every evaluation is appended to `history.jsonl` (flushed and
fsynced); `checkpoint.json` holds the run's parameters only: the CMA-ES state is rebuilt on resume by replaying the
history's asks and tells (the same seeds give the same asks), so nothing that runs code is loaded, a damaged
checkpoint is rebuilt from the history, and a history line cut by a crash is dropped with a warning and redone.
Each record carries the run's identity (`run_identity`: a hash of its parameters: robot, scenarios, settings,
seed, design space), and a resume replays only a history of the same run whose every record is well formed: a
finite cost, a vector of the design space's size that is the candidate the run asks for, each evaluation once.
The budget is exact; the best design is the best evaluation, the start itself included.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from retarget.damage.feasibility import order_cost
from retarget.damage.measures import penalties as measure_penalties
from retarget.damage.objective import objective, unit_free_objective
from retarget.damage.report import DamageReport
from retarget.damage.score import score
from retarget.design.strategies import strategy_basis
from retarget.errors import RetargetError, warn
from retarget.io import provenance, write_json_atomic, write_text_atomic
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import damage_scales
from retarget.sequence import FallSequence, Stiffness, extract_keyframes, save_sequence
from retarget.sim.rollout import TriggerState, run_to_trigger, simulate, simulate_jobs
from retarget.sim.scenarios import Scenario
from retarget.validate import number, parse_json, read_json_file, work, writable_folder

if TYPE_CHECKING:
    from retarget.design.backends import Backend

FAIL_COST = 1e3
CHECKPOINT_FORMAT = "retarget-optimize/2"
MAX_SEED = 2**32 - 1  # numpy's seeds are 0 .. 2**32 - 1
# bounds on the work one run may ask for (lifted by RETARGET_NO_LIMITS=1 or --no-limits): 100,000 evaluations are
# about eight hours on two cores at the search's step; 1,000 candidates per generation is 30 times CMA-ES's default
# for the largest design space
MAX_BUDGET = 100_000
MAX_POPULATION = 1_000
HISTORY_FIX = "use another output folder (-o), or delete this one (or pass --no-resume) to start again"
# a candidate's cost over a sample, by name: what it is (for the CLI and the logs), and how it is made from the costs
AGGREGATES: dict[str, str] = {"mean": "mean", "max": "worst variant"}
_AGGREGATE_FUNCTIONS: dict[str, Callable[[list[float]], float]] = {
    "mean": lambda costs: float(np.mean(costs)), "max": lambda costs: float(np.max(costs))}


def register_aggregate(name: str, description: str, fn: Callable[[list[float]], float]) -> None:
    """Add an aggregate a search may name (`DesignConfig.aggregate`): `fn(costs) -> cost` over a sample's costs
    (e.g. a study's goal margin); a name already registered is a `ValueError`."""
    if name in AGGREGATES:
        raise ValueError(f"aggregate {name!r} is already registered")
    AGGREGATES[name], _AGGREGATE_FUNCTIONS[name] = description, fn


def aggregate_costs(costs: list[float], how: str) -> float:
    """A candidate's cost over the scenarios of a sample from its costs in each (unit-free, about 1 / its ratio to
    no reaction there): their mean ("mean"), their worst ("max"), or a registered aggregate's
    (`register_aggregate`)."""
    check_aggregate(how)
    return float(_AGGREGATE_FUNCTIONS[how](costs))


def check_aggregate(how: str) -> None:
    """Refuse an aggregate `aggregate_costs` does not know, naming the ones it does."""
    if how not in AGGREGATES:
        raise RetargetError(f"unknown aggregate {how!r}", fix=f"use one of {', '.join(AGGREGATES)}")


@dataclass(frozen=True)
class Penalties:
    """The design cost's parts: constraints first (`retarget.damage.feasibility.order_cost` of the weighted
    violation), then the damage (f / f_ref) · (1 + min(cap, Σ fractions)), with f the objective named by `objective`
    ("unit_free": f*, the default; "paper": the paper's f) and f_ref the same objective of the no-reaction fall in
    the same scenario, so the weights mean the same for every robot."""

    objective: str = "unit_free"
    valuable_touch: float = 0.5  # damage fraction per valuable part touching the ground (even within its limit)
    clearance: float = 0.2  # per valuable part, times the fraction of `clearance_margin` it lacks (a smooth
    clearance_margin: float = 0.05  # m; signal that leads the search away from touching)
    # the constraints' weights in the violation (`retarget.damage.feasibility`; 1: as the reports judge them,
    # 0: the design ignores that constraint): valuable parts' vertical speed, impact speeds, joint ranges, torque
    # on a range limit, time held over the rating
    valuable_speed: float = 1.0
    impact_speed: float = 1.0
    joint_range: float = 1.0
    limit_torque: float = 1.0
    overload: float = 1.0
    threshold: float = 0.02  # per unit of relative excess of an impulse over its threshold
    cap: float = 1.0  # the fractions add up to at most this: a penalty can at most double the cost
    # joint importance weights beta_i used in the design cost (not in the reported objective, which keeps the
    # robot's own weights): a larger weight on the joints that carry a valuable part moves the load elsewhere
    joint_weights: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class Design:
    """A fall design space around a start sequence. key_times (K,) s; key_q (K, m) rad for the motor joints
    `joints`; lower/upper (m,) their ranges; key_s (K, G) the stiffness scales of the joint groups `groups`."""

    robot: str
    seed: FallSequence
    joints: tuple[str, ...]
    key_times: np.ndarray
    key_q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    step: float  # perturbation unit of an angle, as a fraction of the joint's range
    groups: dict[str, tuple[str, ...]] = field(default_factory=dict)
    key_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    stiffness_step: float = 0.3  # perturbation unit of a stiffness scale
    basis: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (B, m) rad; empty: per joint
    basis_names: tuple[str, ...] = ()

    @property
    def n_angles(self) -> int:
        """How many of the parameters move the angles: K·B over a basis, K·m per joint."""
        return len(self.key_q) * len(self.basis) if self.basis.size else self.key_q.size

    @property
    def dim(self) -> int:
        return self.n_angles + self.key_s.size + 1


PARAMETERIZATIONS = ("joints", "basis")
# at the same budget the basis beat every joint's angle on three of four falls, and is the only one that beats holding
# on the H1's front and back falls (benchmarks/bench_parameterization.py, docs/parameterization.md)
DEFAULT_PARAMETERIZATION = "basis"


def design_from_sequence(robot: Robot, seq: FallSequence, *, n_keyframes: int = 4, step: float = 0.25,
                         stiffness_step: float = 0.3, parameterization: str = "joints",
                         direction: str = "front") -> Design:
    """The design space around a start sequence: `n_keyframes` keyframes taken where they best describe it,
    with the stiffness of each joint group at each (the start's timeline; for a timeline over other groups, the
    mean scale of the group's joints; or full stiffness); the angles per joint or over the strategy basis for a fall
    towards `direction` (module doc)."""
    if parameterization not in PARAMETERIZATIONS:
        raise RetargetError(f"unknown parameterization {parameterization!r}",
                            fix=f"use one of {', '.join(PARAMETERIZATIONS)}")
    if seq.robot != robot.name:
        raise RetargetError(f"the seed sequence is for {seq.robot!r}, not {robot.name!r}")
    keys = list(extract_keyframes(seq, count=max(2, n_keyframes)))
    joints = robot.actuated
    q = seq.for_robot(joints)[keys]
    lower = np.array([robot.lower[robot.index(j)] for j in joints])
    upper = np.array([robot.upper[robot.index(j)] for j in joints])
    groups = robot.joint_groups()
    if seq.stiffness is not None and tuple(seq.stiffness.groups) == tuple(groups):
        key_s = seq.stiffness.values[keys]
    elif seq.stiffness is not None:  # a timeline over other groups (a baseline's, per joint): each group's mean
        per = seq.stiffness.per_joint(seq.joint_names, seq.times, seq.times[keys])
        key_s = np.array([[per[k, [seq.joint_names.index(j) for j in members]].mean() if members else 1.0
                           for members in groups.values()] for k in range(len(keys))])
    else:
        key_s = np.ones((len(keys), len(groups)))
    names, basis = strategy_basis(robot, direction, joints) if parameterization == "basis" else ((), np.zeros((0, 0)))
    return Design(robot.name, seq, joints, seq.times[keys], q, lower, upper, step, groups, key_s, stiffness_step,
                  basis, names)


def decode(design: Design, robot: Robot, x: np.ndarray) -> FallSequence:
    """The fall sequence of parameter vector x (dim,): keyframes and stiffness perturbed, clipped to the ranges."""
    x = np.asarray(x, dtype=float)
    K, m = design.key_q.shape
    nq = design.n_angles
    if design.basis.size:
        q = design.key_q + x[:nq].reshape(K, len(design.basis)) @ design.basis
    else:
        q = design.key_q + x[:nq].reshape(K, m) * design.step * (design.upper - design.lower)
    q = np.clip(q, design.lower, design.upper)
    s = np.clip(design.key_s + x[nq:-1].reshape(design.key_s.shape) * design.stiffness_step, 0.0, 1.0)
    times = design.key_times * float(np.exp(np.clip(x[-1], -1.0, 1.0) * 0.5))
    full = np.tile(robot.standing, (K, 1))
    for j, name in enumerate(design.joints):
        full[:, robot.index(name)] = q[:, j]
    for follower, leader in robot.couplings:
        full[:, robot.index(follower)] = full[:, robot.index(leader)]
    prov = {"designed_from": dict(design.seed.provenance.get("parameters", design.seed.provenance)),
            "x": x.round(6).tolist()}
    stiffness = Stiffness(design.groups, s) if design.groups else None
    return FallSequence(robot.name, robot.joint_names, times - times[0], full, tuple(range(K)), prov, {}, None,
                        stiffness)


def design_objective(d: DamageReport, robot: Robot, pen: Penalties) -> float:
    """The objective the design cost uses (`pen.objective`), with the design's joint weights where given."""
    if pen.objective not in ("unit_free", "paper"):
        raise RetargetError(f"unknown design objective {pen.objective!r}", fix="use unit_free or paper")
    if not pen.joint_weights:
        return d.objective_unit_free if pen.objective == "unit_free" else d.objective
    beta = robot.weights()
    for name, w in pen.joint_weights:
        beta[robot.index(name)] = w
    idx = [robot.index(j) for j in d.objective_joints]
    if pen.objective == "paper":
        return objective(d.impulses[idx], beta[idx])
    return unit_free_objective(d.impulses[idx], damage_scales(robot), beta[idx])


def penalised_cost(d: DamageReport, robot: Robot, pen: Penalties, f_ref: float = 1.0) -> tuple[float, dict]:
    """The design cost of one scored fall (module doc) and its parts: "objective" (f / f_ref), each penalty
    fraction, and "penalty" (their capped sum)."""
    if d.status != "ok":
        return FAIL_COST, {"status": d.status}
    parts = {"objective": design_objective(d, robot, pen) / f_ref}
    thr = robot.thresholds()
    fractions = {
        "threshold": pen.threshold * float(np.maximum(d.impulses / thr - 1.0, 0.0).sum()),
        "valuable": pen.valuable_touch * len(d.valuable_contacts),
        "clearance": pen.clearance * sum(max(0.0, pen.clearance_margin - c) / pen.clearance_margin
                                         for c in d.clearance.values() if c is not None),
        **measure_penalties(d.measures, robot),  # registered measures that declare a penalty
    }
    parts.update(fractions)
    parts["penalty"] = min(pen.cap, float(sum(fractions.values())))
    parts["damage"] = float(parts["objective"] * (1.0 + parts["penalty"]))
    weights = {"valuable_speed": pen.valuable_speed, "impact_speed": pen.impact_speed,
               "joint_range": pen.joint_range, "limit_torque": pen.limit_torque, "overload": pen.overload}
    parts["violation"] = d.feasibility.weighted(weights) if d.feasibility is not None else 0.0
    parts["feasible"] = parts["violation"] == 0.0
    return order_cost(parts["violation"], parts["damage"]), parts


def score_jobs(robot: Robot, jobs: list[tuple[Scenario, TriggerState, list[FallSequence]]], pen: Penalties,
               f_refs: list[float], nthread: int | None = None) -> list[list[tuple[float, dict]]]:
    """Roll out (`simulate_jobs`) and score: per job (scenario, its trigger state, sequences) with the no-reaction
    objective f_ref of its scenario, the (cost, parts) of `penalised_cost` of each sequence."""
    results = simulate_jobs(robot, jobs, nthread=nthread)
    return [[penalised_cost(score(r, robot), robot, pen, f_ref) for r in rs] for rs, f_ref in zip(results, f_refs)]


@dataclass
class Evaluator:
    """Scores candidate sequences in batches over a set of scenarios (the trigger state of each is shared; all
    scenarios' rollouts that share a model run in one `mujoco.rollout` call)."""

    robot: Robot
    scenarios: list[Scenario]
    penalties: Penalties = field(default_factory=Penalties)
    aggregate: str = "mean"
    nthread: int | None = None
    backend: Backend | None = None  # where the candidates are rolled out and scored; None: here (`score_here`)

    def __post_init__(self) -> None:
        check_aggregate(self.aggregate)  # before any rollout
        self.scenarios = [replace(s, reaction="sequence") for s in self.scenarios]
        self.pre = [run_to_trigger(self.robot, s) for s in self.scenarios]
        for s, p in zip(self.scenarios, self.pre):
            if p.start_time is None:
                raise RetargetError(f"in scenario {s.name} the robot does not fall: nothing to design",
                                    fix="use a stronger push (--push-speed) or another scenario")
        # the no-reaction fall of each scenario: the unit of its cost
        self.f_ref = []
        for s in self.scenarios:
            d = score(simulate(self.robot, replace(s, reaction="hold")), self.robot)
            f = design_objective(d, self.robot, self.penalties) if d.status == "ok" else None
            self.f_ref.append(f if f else 1.0)

    def score_here(self, seqs: list[FallSequence]) -> list[list[tuple[float, dict]]]:
        """Per scenario, per sequence, (cost, parts) of `penalised_cost`: rolled out in this process on `nthread`
        `mujoco.rollout` threads."""
        return score_jobs(self.robot, [(s, p, seqs) for s, p in zip(self.scenarios, self.pre)], self.penalties,
                          self.f_ref, self.nthread)

    def __call__(self, seqs: list[FallSequence]) -> list[tuple[float, list[dict]]]:
        per = self.backend.score(self, seqs) if self.backend is not None else self.score_here(seqs)
        out = []
        for i in range(len(seqs)):
            costs = [per[s][i][0] for s in range(len(self.scenarios))]
            agg = aggregate_costs(costs, self.aggregate)
            out.append((agg, [dict(per[s][i][1], cost=per[s][i][0], scenario=self.scenarios[s].name)
                              for s in range(len(self.scenarios))]))
        return out


@dataclass(frozen=True)
class OptimizeResult:
    best: FallSequence
    best_cost: float
    seed_cost: float
    evaluations: int
    history: list[dict]
    out: Path
    design: Design | None = None  # the design space the history's x live in

    @property
    def best_is_seed(self) -> bool:
        """True where no candidate beat the start."""
        return self.best_cost >= self.seed_cost

    def leaders(self, robot: Robot, k: int) -> list[tuple[float, FallSequence]]:
        """The `k` cheapest candidates the run evaluated (its start excluded), best first, as (cost, sequence)."""
        if self.design is None:
            return []
        ranked = sorted((h for h in self.history if h["generation"] >= 0), key=lambda h: h["cost"])[:k]
        out = []
        for h in ranked:
            seq = decode(self.design, robot, np.asarray(h["x"]))
            out.append((float(h["cost"]), replace(seq, provenance={**self.best.provenance, **seq.provenance},
                                                  diagnostics={"cost": h["cost"], "seed_cost": self.seed_cost,
                                                               "scenarios": h["scenarios"]})))
        return out


def check_seed(seed: int, where: str = "--seed", file: str | Path | None = None) -> int:
    """`seed` if it is a whole number numpy takes (0 .. `MAX_SEED`), before any work; else a `RetargetError`."""
    return int(number(seed, where, file=file, lo=0, hi=MAX_SEED, integer=True,
                      fix=f"give a whole number from 0 to {MAX_SEED}"))


def check_budget(budget: int, where: str = "--budget", file: str | Path | None = None) -> int:
    """`budget` (evaluations) if it is a whole number from 1 to `MAX_BUDGET` (unless the bounds are lifted)."""
    budget = int(number(budget, where, file=file, lo=1, integer=True))
    return work(budget, where, MAX_BUDGET, "evaluations", file=file)


def check_popsize(popsize: int | None, where: str = "popsize", file: str | Path | None = None) -> int | None:
    """`popsize` (candidates per generation; None: CMA-ES's default) if from 2 to `MAX_POPULATION` (unless the
    bounds are lifted)."""
    if popsize is None:
        return None
    popsize = int(number(popsize, where, file=file, lo=2, integer=True))
    return work(popsize, where, MAX_POPULATION, "candidates per generation", file=file)


def run_identity(params: dict) -> str:
    """The identity of a run: a hash of its parameters (robot, scenarios, settings, seed, design space, start),
    recorded in every line of its history so that a resume replays only its own."""
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:16]


RECORD_KEYS = ("generation", "index", "cost", "scenarios", "x")  # of a history record, besides its "run"


def _record(rec: object, where: str, path: Path, run: str | None, dim: int | None) -> dict:
    """One history line's record, checked: an object with `RECORD_KEYS` of the right kinds (a finite cost; x None
    for the start, else `dim` finite numbers) and, where `run` is given, that run's identity."""
    def damaged(what: str) -> RetargetError:
        return RetargetError(f"not a well-formed evaluation record: {what}", file=path, where=where, fix=HISTORY_FIX)

    if not isinstance(rec, dict):
        raise damaged(f"a JSON {type(rec).__name__}, not an object")
    missing = [k for k in RECORD_KEYS if k not in rec]
    if missing:
        raise damaged(f"no {', '.join(missing)}")
    if run is not None and rec.get("run") != run:
        raise RetargetError("this history belongs to another run (another robot, scenario, settings, seed or design "
                            "space)" if "run" in rec else "this history records no run identity (written by an "
                            "older version or by hand): it cannot be checked to belong to this run",
                            file=path, where=where, fix=HISTORY_FIX)
    gen = int(number(rec["generation"], f"{where}: generation", file=path, lo=-1, integer=True, fix=HISTORY_FIX))
    number(rec["index"], f"{where}: index", file=path, lo=0, hi=0 if gen < 0 else None, integer=True, fix=HISTORY_FIX)
    number(rec["cost"], f"{where}: cost", file=path, fix=HISTORY_FIX)
    if not isinstance(rec["scenarios"], list) or not all(isinstance(p, dict) for p in rec["scenarios"]):
        raise damaged("scenarios is not a list of objects")
    x = rec["x"]
    if gen < 0:
        if x is not None:
            raise damaged("the start's x is not null")
    elif not isinstance(x, list) or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in x):
        raise damaged("x is not a list of numbers")
    elif dim is not None and len(x) != dim:
        raise RetargetError(f"x has {len(x)} numbers; this run's design space has {dim}", file=path,
                            where=f"{where}: x", fix=HISTORY_FIX)
    elif not _finite(x):
        raise RetargetError("x holds a number that is not finite", file=path, where=f"{where}: x", fix=HISTORY_FIX)
    return rec


def _finite(x: list) -> bool:
    try:
        return bool(np.isfinite(np.asarray(x, dtype=float)).all())
    except (OverflowError, ValueError, TypeError):  # an integer too large for a float
        return False


def _history(path: Path, run: str | None = None, dim: int | None = None) -> tuple[list[dict], dict[tuple, int]]:
    """`read_history`'s records and the line of each (generation, index)."""
    if not path.is_file():
        return [], {}
    try:
        lines = path.read_bytes().split(b"\n")
    except OSError as exc:
        raise RetargetError(f"cannot read the history: {exc.strerror or exc}", file=path) from None
    while lines and not lines[-1].strip():
        lines.pop()
    out: list[dict] = []
    line_of: dict[tuple, int] = {}
    index_of: dict[tuple, int] = {}  # (generation, index) -> its place in `out`
    repeated: list[int] = []
    repair = False
    for k, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        try:
            rec = parse_json(raw.decode("utf-8"), file=path, what="history line")
        except UnicodeDecodeError:
            raise RetargetError("a damaged line (not text) in the history", file=path, where=f"line {k}",
                                fix=HISTORY_FIX) from None
        except RetargetError:
            if k < len(lines):
                raise RetargetError("a damaged line (not JSON) in the middle of the history", file=path,
                                    where=f"line {k}", fix=HISTORY_FIX) from None
            warn("cut off (the run stopped while writing it): that evaluation is redone", file=path,
                 where=f"line {k}")
            repair = True
            continue
        rec = _record(rec, f"line {k}", path, run, dim)
        key = (rec["generation"], rec["index"])
        if key in line_of:
            first = out[index_of[key]]
            if first["cost"] != rec["cost"] or first["x"] != rec["x"]:
                raise RetargetError(f"evaluation {key[1]} of generation {key[0]} is recorded twice, with other "
                                    f"numbers than on line {line_of[key]}", file=path, where=f"line {k}",
                                    fix=HISTORY_FIX)
            repeated.append(k)
            continue
        if not out and key != (-1, 0):
            raise RetargetError("the history does not begin with the start's evaluation (generation -1)", file=path,
                                where=f"line {k}", fix=HISTORY_FIX)
        line_of[key], index_of[key] = k, len(out)
        out.append(rec)
    if repeated:
        warn(f"{len(repeated)} evaluation(s) recorded twice (first on line {repeated[0]}): each is counted once and "
             "the history rewritten without the repeats", file=path, where=f"line {repeated[0]}")
        repair = True
    if repair:
        write_text_atomic(path, "".join(json.dumps(h) + "\n" for h in out))
    return out, line_of


def read_history(path: Path, run: str | None = None, dim: int | None = None) -> list[dict]:
    """The evaluations of a history file, each once: a last line cut by a crash is dropped with a warning (and the
    file rewritten without it), as is a record repeated with the same numbers; a damaged line elsewhere (not JSON,
    not a well-formed record: a cost that is not finite, x not of `dim` numbers) or one of another run than `run`
    (`run_identity`) is an error naming the line."""
    return _history(path, run, dim)[0]


def evaluations_in(path: Path) -> int:
    """How many distinct candidates (the start's own not counted) a history holds, as far as it can be read: for a
    progress bar, where a damaged history is left to the run that reads it to report."""
    seen = set()
    try:
        lines = path.read_bytes().splitlines() if path.is_file() else []
    except OSError:
        return 0
    for raw in lines:
        try:
            rec = json.loads(raw)
            key = (int(rec["generation"]), int(rec["index"]))
        except (ValueError, TypeError, KeyError, IndexError):
            continue
        if key[0] >= 0:
            seen.add(key)
    return len(seen)


def _layout(history: list[dict], line_of: dict[tuple, int], popsize: int, budget: int, path: Path) -> None:
    """Refuse a record the run would never ask for: the run's candidates are index < `popsize` of each generation,
    the first `budget` of them in order."""
    for h in history[1:]:
        g, i = h["generation"], h["index"]
        if i >= popsize or g * popsize + i >= budget:
            raise RetargetError(f"evaluation {i} of generation {g} is not one of this run's {budget} (generations of "
                                f"{popsize})", file=path, where=f"line {line_of[(g, i)]}", fix=HISTORY_FIX)


def _append(f, rec: dict, path: Path) -> None:
    try:
        f.write(json.dumps(rec) + "\n")
        f.flush()
        os.fsync(f.fileno())
    except OSError as exc:
        raise _history_write_error(path, exc) from None


def _history_write_error(path: Path, exc: OSError) -> RetargetError:
    return RetargetError(f"cannot append to the history: {exc.strerror or exc}", file=path,
                         fix="give a writable output folder with free space; the evaluations written before are kept "
                             "and a run with the same options resumes from them")


def optimize(robot: Robot, seed_seq: FallSequence, scenarios: list[Scenario], out: str | Path, *,
             budget: int = 3000, seed: int = 1, n_keyframes: int = 4, step: float = 0.25, sigma0: float = 0.3,
             popsize: int | None = None, parameterization: str = DEFAULT_PARAMETERIZATION, aggregate: str = "mean",
             penalties: Penalties = Penalties(),
             resume: bool = True, progress: Callable[[int, float], None] | None = None,
             nthread: int | None = None, evaluator: Evaluator | None = None) -> OptimizeResult:
    """CMA-ES over the keyframes and stiffness of `seed_seq`, `budget` evaluations besides the start's own (one
    evaluation = one candidate in every scenario). Writes out/history.jsonl, out/checkpoint.json, out/best.json,
    out/optimize.json. `evaluator`: reuse one (same robot, scenarios and penalties) across runs."""
    import cma

    budget, seed, popsize = check_budget(budget, "budget"), check_seed(seed, "seed"), check_popsize(popsize)
    out = writable_folder(out)
    push = next((sc.push for sc in scenarios if sc.push is not None), None)
    design = design_from_sequence(robot, seed_seq, n_keyframes=n_keyframes, step=step,
                                  parameterization=parameterization,
                                  direction=push.direction if push is not None else "front")
    params = {"budget": budget, "seed": seed, "n_keyframes": n_keyframes, "step": step, "sigma0": sigma0,
              "popsize": popsize, "parameterization": parameterization, "aggregate": aggregate,
              "penalties": asdict(penalties),
              "scenarios": [s.as_dict() for s in scenarios], "robot": robot.name, "dim": design.dim,
              "start": dict(seed_seq.provenance.get("parameters", seed_seq.provenance))}
    params = json.loads(json.dumps(params, default=str))
    run = run_identity(params)
    ckpt_path, hist_path = out / "checkpoint.json", out / "history.jsonl"
    history: list[dict] = []
    line_of: dict[tuple, int] = {}
    if resume and hist_path.is_file():  # checked before any rollout
        intact = _check_checkpoint(ckpt_path, params)
        history, line_of = _history(hist_path, run, design.dim)
        if not intact:
            warn("missing or damaged: rebuilt from the history (whose records say which run they belong to)",
                 file=ckpt_path)
    # cma draws a seed of its own from the clock for 0: nan leaves numpy's generator alone (seeded before each draw)
    opts = {"seed": seed or float("nan"), "verbose": -9, "bounds": [[-3.0] * design.dim, [3.0] * design.dim]}
    if popsize:
        opts["popsize"] = popsize
    es = cma.CMAEvolutionStrategy(np.zeros(design.dim), sigma0, opts)
    P = es.popsize
    _layout(history, line_of, P, budget, hist_path)
    evaluate = evaluator or Evaluator(robot, scenarios, penalties, aggregate, nthread)
    if not history and hist_path.exists():
        hist_path.unlink()
    write_json_atomic(ckpt_path, {"format": CHECKPOINT_FORMAT, "run": run, "params": params})
    try:
        hist = open(hist_path, "a")
    except OSError as exc:
        raise _history_write_error(hist_path, exc) from None
    with hist:
        if not history:
            seed_cost, seed_parts = evaluate([decode(design, robot, np.zeros(design.dim))])[0]
            history = [{"generation": -1, "index": 0, "cost": seed_cost, "scenarios": seed_parts, "x": None,
                        "run": run}]
            _append(hist, history[0], hist_path)
        seed_cost = history[0]["cost"]
        while es.countiter * P < budget:
            gen = es.countiter
            np.random.seed((seed + gen) % (MAX_SEED + 1))  # cma samples from numpy's global generator
            X = es.ask()
            done = {h["index"]: h for h in history if h["generation"] == gen}
            for i, h in done.items():  # the candidate the history holds is the one asked for
                if not np.allclose(h["x"], X[i], rtol=0.0, atol=1e-6):
                    raise RetargetError("this evaluation's x is not the candidate the run asks for (the history was "
                                        "edited, or written by other versions of cma or numpy)", file=hist_path,
                                        where=f"line {line_of[(gen, i)]}", fix=HISTORY_FIX)
            wanted = list(range(min(P, budget - gen * P)))  # the last generation is cut to the budget
            todo = [i for i in wanted if i not in done]
            if todo:
                for i, (c, parts) in zip(todo, evaluate([decode(design, robot, X[i]) for i in todo])):
                    rec = {"generation": gen, "index": i, "cost": c, "scenarios": parts,
                           "x": np.asarray(X[i]).round(8).tolist(), "run": run}
                    _append(hist, rec, hist_path)
                    history.append(rec)
                    done[i] = rec
                if progress:
                    progress(len(todo), min(h["cost"] for h in history))
            if len(wanted) < P:
                break  # the budget ends inside this generation: nothing to tell
            np.random.seed((seed + 100_003 + gen) % (MAX_SEED + 1))  # tell may draw too: the same after a resume
            es.tell(X, [done[i]["cost"] for i in range(P)])
    evals = sum(1 for h in history if h["generation"] >= 0)
    best_rec = min(history, key=lambda h: h["cost"])  # the start included: a search never returns worse
    x_best = np.asarray(best_rec["x"]) if best_rec["x"] is not None else np.zeros(design.dim)
    best = decode(design, robot, x_best)
    best = replace(best, provenance={**best.provenance, **provenance(None, **params),
                                     "seed_sequence": params["start"]},
                   diagnostics={"cost": best_rec["cost"], "seed_cost": seed_cost, "scenarios": best_rec["scenarios"]})
    save_sequence(best, out / "best.json")
    write_json_atomic(out / "optimize.json", {"params": params, "evaluations": evals, "seed_cost": seed_cost,
                                             "best_cost": best_rec["cost"], "best_generation": best_rec["generation"],
                                             "best_is_seed": best_rec["generation"] < 0,
                                             "best_scenarios": best_rec["scenarios"],
                                             "evaluations_to_90_percent": evaluations_to_fraction(history, 0.9)})
    return OptimizeResult(best, float(best_rec["cost"]), float(seed_cost), evals, history, out, design)


def _check_checkpoint(path: Path, params: dict) -> bool:
    """Refuse a checkpoint of other parameters; False where it is missing or damaged (it is rebuilt from the
    history, whose records carry the run's identity, checked line by line)."""
    try:
        ckpt = read_json_file(path, what="checkpoint")
    except RetargetError:
        ckpt = None
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT or not isinstance(ckpt.get("params"),
                                                                                                 dict):
        return False
    if ckpt["params"] != params:
        raise RetargetError("the checkpoint was made with other parameters", file=path,
                            fix="use the same options to resume, or another output folder (or --no-resume)")
    return True


def evaluations_to_fraction(history: list[dict], fraction: float) -> int | None:
    """How many evaluations the run needed to reach `fraction` of its final improvement over the seed."""
    seed = history[0]["cost"]
    costs = [h["cost"] for h in history if h["generation"] >= 0]
    if not costs:
        return None
    best = np.minimum.accumulate(costs)
    gain = seed - best[-1]
    if gain <= 0:
        return None
    return int(np.argmax(seed - best >= fraction * gain) + 1)
