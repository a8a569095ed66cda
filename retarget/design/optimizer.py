"""Design better falls automatically: CMA-ES over the keyframes of a seed sequence.

Parameterisation: the seed's keyframes (times and the angles of every motor-driven joint), perturbed by
x (one value per keyframe and joint, in units of `step` times the joint's range) and one global log time scale;
decoded angles are clipped to the joint ranges, and the servos' rate limiter keeps the joint speeds. Coupled
joints (the NAO's RHipYawPitch) follow their leader.

Cost of a candidate in one scenario: the paper's objective f, relative to the no-reaction fall's, plus
penalties for every constraint it violates (impulse above threshold, impact speed above the limit, a valuable
part touching the ground, a joint leaving its range) and a smooth penalty when a valuable part comes closer to
the floor than a margin (its clearance); a candidate whose simulation diverged or where the robot did not fall
costs `FAIL_COST`. A cost below 1 is a fall better than not reacting. Over several scenarios the cost is their
mean (default) or worst case.

Runs are reproducible (fixed seed), show progress, write every evaluation to `history.jsonl` as it is made and a
checkpoint after every step, and resume from the checkpoint without re-running evaluations already made.
"""

from __future__ import annotations

import json
import pickle
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from retarget.damage.measures import penalties as measure_penalties
from retarget.damage.objective import objective, unit_free_objective
from retarget.damage.report import DamageReport
from retarget.damage.score import score
from retarget.errors import RetargetError
from retarget.io import provenance, write_bytes_atomic, write_json_atomic
from retarget.retargeting.sequence import FallSequence, extract_keyframes, save_sequence
from retarget.robots.model import Robot
from retarget.robots.pinocchio_model import damage_scales
from retarget.sim.rollout import run_to_trigger, simulate, simulate_batch
from retarget.sim.scenarios import Scenario

FAIL_COST = 1e3
CHECKPOINT_FORMAT = "retarget-optimize/1"


@dataclass(frozen=True)
class Penalties:
    """The design cost's parts. The cost is f / f_ref + penalties, with f the objective named by `objective`
    ("unit_free": f*, the default; "paper": the paper's f) and f_ref the same objective of the no-reaction fall
    in the same scenario, so the weights mean the same for every robot (1.0 = as bad as the whole no-reaction
    fall)."""

    objective: str = "unit_free"

    threshold: float = 0.2  # per unit of relative excess of an impulse over its threshold
    impact_speed: float = 0.4  # per m/s above the robot's max_impact_speed
    valuable_touch: float = 1.0  # per valuable part touching the ground ...
    valuable_speed: float = 1.0  # ... plus this per m/s of its vertical speed
    clearance: float = 2.0  # per valuable part, times the fraction of `clearance_margin` it lacks (a smooth
    clearance_margin: float = 0.05  # m; signal that leads the search away from touching)
    joint_range: float = 4.0  # per rad a joint leaves its range
    # joint importance weights beta_i used in the design cost (not in the reported objective, which keeps the
    # robot's own weights): a larger weight on the joints that carry a valuable part moves the load elsewhere
    joint_weights: tuple[tuple[str, float], ...] = ()


@dataclass(frozen=True)
class Design:
    """A fall design space. key_times (K,) s; key_q (K, m) rad for the motor joints `joints`; lower/upper (m,)."""

    robot: str
    seed: FallSequence
    joints: tuple[str, ...]
    key_times: np.ndarray
    key_q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    step: float  # perturbation unit, as a fraction of each joint's range

    @property
    def dim(self) -> int:
        return self.key_q.size + 1


def design_from_sequence(robot: Robot, seq: FallSequence, *, n_keyframes: int = 6, step: float = 0.15) -> Design:
    """The design space around a seed sequence: `n_keyframes` keyframes taken where they best describe it."""
    if seq.robot != robot.name:
        raise RetargetError(f"the seed sequence is for {seq.robot!r}, not {robot.name!r}")
    keys = extract_keyframes(seq, count=max(2, n_keyframes))
    joints = robot.actuated
    q = seq.for_robot(joints)[list(keys)]
    lower = np.array([robot.lower[robot.index(j)] for j in joints])
    upper = np.array([robot.upper[robot.index(j)] for j in joints])
    return Design(robot.name, seq, joints, seq.times[list(keys)], q, lower, upper, step)


def decode(design: Design, robot: Robot, x: np.ndarray) -> FallSequence:
    """The fall sequence of parameter vector x (dim,): keyframes perturbed, clipped to the ranges."""
    x = np.asarray(x, dtype=float)
    K, m = design.key_q.shape
    q = design.key_q + x[:-1].reshape(K, m) * design.step * (design.upper - design.lower)
    q = np.clip(q, design.lower, design.upper)
    times = design.key_times * float(np.exp(np.clip(x[-1], -1.0, 1.0) * 0.5))
    full = np.tile(robot.standing, (K, 1))
    for j, name in enumerate(design.joints):
        full[:, robot.index(name)] = q[:, j]
    for follower, leader in robot.couplings:
        full[:, robot.index(follower)] = full[:, robot.index(leader)]
    prov = {"designed_from": dict(design.seed.provenance.get("parameters", {})), "x": x.round(6).tolist()}
    return FallSequence(robot.name, robot.joint_names, times - times[0], full, tuple(range(K)), prov, {})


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
    """Objective (relative to `f_ref`) plus penalties of one scored fall, and the parts of the sum."""
    if d.status != "ok":
        return FAIL_COST, {"status": d.status}
    parts = {"objective": design_objective(d, robot, pen) / f_ref}
    thr = robot.thresholds()
    parts["threshold"] = pen.threshold * float(np.maximum(d.impulses / thr - 1.0, 0.0).sum())
    v_max = robot.damage.max_impact_speed
    parts["impact_speed"] = pen.impact_speed * max(0.0, (d.impact_speed or 0.0) - v_max)
    parts["valuable"] = sum(pen.valuable_touch + pen.valuable_speed * max(0.0, c.vertical_speed)
                            for c in d.valuable_contacts)
    parts["clearance"] = pen.clearance * sum(max(0.0, pen.clearance_margin - c) / pen.clearance_margin
                                             for c in d.clearance.values() if c is not None)
    parts["joint_range"] = pen.joint_range * sum(
        round(v.value, 3) for v in d.violations_of("joint_range"))  # to the mrad, as the shipped designs were made
    parts.update(measure_penalties(d.measures, robot))  # registered measures that declare a penalty
    return float(sum(parts.values())), parts


@dataclass
class Evaluator:
    """Scores candidate sequences in batches over a set of scenarios (the trigger state of each is shared)."""

    robot: Robot
    scenarios: list[Scenario]
    penalties: Penalties = field(default_factory=Penalties)
    aggregate: str = "mean"
    nthread: int | None = None

    def __post_init__(self) -> None:
        if self.aggregate not in ("mean", "max"):
            raise RetargetError(f"unknown aggregate {self.aggregate!r}", fix="use mean or max")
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

    def __call__(self, seqs: list[FallSequence]) -> list[tuple[float, list[dict]]]:
        per = []
        for scen, pre in zip(self.scenarios, self.pre):
            results = simulate_batch(self.robot, scen, seqs, nthread=self.nthread, pre=pre)
            f_ref = self.f_ref[len(per)]
            per.append([penalised_cost(score(r, self.robot), self.robot, self.penalties, f_ref) for r in results])
        out = []
        for i in range(len(seqs)):
            costs = [per[s][i][0] for s in range(len(self.scenarios))]
            agg = float(np.mean(costs) if self.aggregate == "mean" else np.max(costs))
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


def optimize(robot: Robot, seed_seq: FallSequence, scenarios: list[Scenario], out: str | Path, *,
             budget: int = 3000, seed: int = 1, n_keyframes: int = 6, step: float = 0.15, sigma0: float = 0.5,
             popsize: int | None = None, aggregate: str = "mean", penalties: Penalties = Penalties(),
             resume: bool = True, progress: Callable[[int, float], None] | None = None,
             nthread: int | None = None) -> OptimizeResult:
    """CMA-ES over the keyframes of `seed_seq`, `budget` evaluations (one evaluation = one candidate in every
    scenario). Writes out/history.jsonl, out/checkpoint.pkl, out/best.json, out/optimize.json."""
    import cma

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    design = design_from_sequence(robot, seed_seq, n_keyframes=n_keyframes, step=step)
    evaluate = Evaluator(robot, scenarios, penalties, aggregate, nthread)
    params = {"budget": budget, "seed": seed, "n_keyframes": n_keyframes, "step": step, "sigma0": sigma0,
              "popsize": popsize, "aggregate": aggregate, "penalties": asdict(penalties),
              "scenarios": [s.as_dict() for s in scenarios], "robot": robot.name, "dim": design.dim}
    ckpt_path, hist_path = out / "checkpoint.pkl", out / "history.jsonl"
    history: list[dict] = []
    state = None
    if resume and ckpt_path.is_file():
        state = pickle.loads(ckpt_path.read_bytes())
        if state.get("format") != CHECKPOINT_FORMAT or state.get("params") != params:
            raise RetargetError("the checkpoint was made with other parameters", file=ckpt_path,
                                fix="use the same options to resume, or another output folder (or --no-resume)")
        if hist_path.is_file():
            history = [json.loads(line) for line in hist_path.read_text().splitlines() if line.strip()]
    if state is None:
        opts = {"seed": seed, "verbose": -9, "bounds": [[-3.0] * design.dim, [3.0] * design.dim]}
        if popsize:
            opts["popsize"] = popsize
        es = cma.CMAEvolutionStrategy(np.zeros(design.dim), sigma0, opts)
        seed_cost, seed_parts = evaluate([decode(design, robot, np.zeros(design.dim))])[0]
        history = [{"generation": -1, "index": 0, "cost": seed_cost, "scenarios": seed_parts, "x": None}]
        hist_path.write_text(json.dumps(history[0]) + "\n")
        state = {"format": CHECKPOINT_FORMAT, "params": params, "es": es, "pending": None,
                 "np_random": None, "seed_cost": seed_cost}
        write_bytes_atomic(ckpt_path, pickle.dumps(state))
    es = state["es"]
    seed_cost = state["seed_cost"]
    evals = sum(1 for h in history if h["generation"] >= 0)
    with open(hist_path, "a") as hist:
        while evals < budget:
            if state["pending"] is None:
                np.random.seed(seed + es.countiter)  # cma samples from numpy's global generator
                X = es.ask()
                state["pending"] = {"generation": es.countiter, "X": [np.asarray(x) for x in X]}
                state = _checkpoint(ckpt_path, state)
                es = state["es"]
            gen, X = state["pending"]["generation"], state["pending"]["X"]
            done = {h["index"]: h for h in history if h["generation"] == gen}
            todo = [i for i in range(len(X)) if i not in done]
            if todo:
                for i, (c, parts) in zip(todo, evaluate([decode(design, robot, X[i]) for i in todo])):
                    rec = {"generation": gen, "index": i, "cost": c, "scenarios": parts,
                           "x": np.asarray(X[i]).round(8).tolist()}
                    hist.write(json.dumps(rec) + "\n")
                    history.append(rec)
                    done[i] = rec
                hist.flush()
                evals += len(todo)
                if progress:
                    progress(len(todo), min(h["cost"] for h in history))
            np.random.seed(seed + 100_003 + gen)  # tell may draw too: the same numbers after a resume
            es.tell(X, [done[i]["cost"] for i in range(len(X))])
            state["pending"] = None
            state = _checkpoint(ckpt_path, state)
            es = state["es"]
    ranked = [h for h in history if h["generation"] >= 0]
    best_rec = min(ranked, key=lambda h: h["cost"]) if ranked else history[0]
    x_best = np.asarray(best_rec["x"]) if best_rec["x"] is not None else np.zeros(design.dim)
    best = decode(design, robot, x_best)
    best = replace(best, provenance={**best.provenance, **provenance(None, **params),
                                     "seed_sequence": dict(seed_seq.provenance.get("parameters", {}))},
                   diagnostics={"cost": best_rec["cost"], "seed_cost": seed_cost, "scenarios": best_rec["scenarios"]})
    save_sequence(best, out / "best.json")
    write_json_atomic(out / "optimize.json", {"params": params, "evaluations": evals, "seed_cost": seed_cost,
                                             "best_cost": best_rec["cost"], "best_generation": best_rec["generation"],
                                             "best_scenarios": best_rec["scenarios"],
                                             "evaluations_to_90_percent": evaluations_to_fraction(history, 0.9)})
    return OptimizeResult(best, float(best_rec["cost"]), float(seed_cost), evals, history, out)


def _checkpoint(path: Path, state: dict) -> dict:
    """Write the checkpoint and continue from what was written: a resumed run and an uninterrupted one then
    work on the very same (unpickled) optimizer state, so they give the same numbers."""
    blob = pickle.dumps(state)
    write_bytes_atomic(path, blob)
    return pickle.loads(blob)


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
