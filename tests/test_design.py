"""Fall design: parameterisation, reproducibility, resuming without losing evaluations, improvement."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from retarget.design import optimizer as design_mod
from retarget.design.optimizer import decode, design_from_sequence, optimize
from retarget.design.strategies import strategy_seeds
from retarget.mocap.shipped import shipped_clip
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.sequence import save_sequence
from retarget.sim.scenarios import scenario


@cache
def _seed():
    nao = load_robot("nao")
    return retarget_file(shipped_clip(), nao, check_self_collisions=False)


def test_zero_parameters_decode_to_the_keyframed_seed(nao):
    seq = _seed()
    d = design_from_sequence(nao, seq, n_keyframes=6)
    s0 = decode(d, nao, np.zeros(d.dim))
    assert len(s0.times) == 6 and s0.times[0] == 0
    keyed = seq.sample(d.key_times)
    np.testing.assert_allclose(s0.targets, keyed, atol=1e-12)
    x = np.full(d.dim, 10.0)  # far outside: clipped to the joint ranges
    s1 = decode(d, nao, x)
    assert (s1.targets <= nao.upper + 1e-12).all() and (s1.targets >= nao.lower - 1e-12).all()
    np.testing.assert_array_equal(s1.targets[:, nao.index("RHipYawPitch")], s1.targets[:, nao.index("LHipYawPitch")])


def _run(out, budget, **kw):
    return optimize(load_robot("nao"), _seed(), [scenario("push-front")], out, budget=budget, popsize=8, seed=3,
                    nthread=2, **kw)


def test_same_seed_same_result(tmp_path):
    a = _run(tmp_path / "a", 16)
    b = _run(tmp_path / "b", 16)
    assert [h["cost"] for h in a.history] == [h["cost"] for h in b.history]
    np.testing.assert_array_equal(a.best.targets, b.best.targets)
    lines = (tmp_path / "a" / "history.jsonl").read_text().splitlines()
    assert len(lines) == 1 + 16 and json.loads(lines[0])["generation"] == -1


def test_stopped_run_resumes_without_losing_evaluations(tmp_path, monkeypatch):
    full = _run(tmp_path / "full", 24)
    calls = {"n": 0}

    def stop_after_second_generation(n, best):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(tmp_path / "cut", 24, progress=stop_after_second_generation)
    done = (tmp_path / "cut" / "history.jsonl").read_text().splitlines()
    assert len(done) == 1 + 16  # seed + two generations, the second not yet told to CMA-ES
    evaluated = []
    original = design_mod.Evaluator.__call__
    monkeypatch.setattr(design_mod.Evaluator, "__call__",
                        lambda self, seqs: evaluated.append(len(seqs)) or original(self, seqs))
    resumed = _run(tmp_path / "cut", 24)
    assert evaluated == [8]  # only the third generation: nothing already evaluated ran again
    assert [h["cost"] for h in resumed.history] == [h["cost"] for h in full.history]
    np.testing.assert_array_equal(resumed.best.targets, full.best.targets)


def test_checkpoint_of_other_parameters_is_refused(tmp_path):
    from retarget.errors import RetargetError

    _run(tmp_path / "x", 8)
    with pytest.raises(RetargetError, match="other parameters"):
        optimize(load_robot("nao"), _seed(), [scenario("push-back")], tmp_path / "x", budget=8, popsize=8, seed=3)


def test_optimizer_improves_on_its_human_seed(tmp_path):
    res = _run(tmp_path / "imp", 48)
    assert res.best_cost < res.seed_cost
    assert res.best.provenance["parameters"]["budget"] == 48


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_cli_optimize(tmp_path):
    save_sequence(_seed(), tmp_path / "seed.json")
    res = subprocess.run([sys.executable, "-m", "retarget.cli", "optimize", str(tmp_path / "seed.json"),
                          "--scenario", "push-front", "--budget", "12", "--starts", "1", "--no-strategies",
                          "--no-spread", "--aggregate", "max", "-o", str(tmp_path / "out")], capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "best start seed" in res.stdout and "designed: f =" in res.stdout
    assert "(cost: its worst variant)" in res.stdout
    assert json.loads((tmp_path / "out" / "search.json").read_text())["aggregate"] == "max"
    for name in ("best.json", "search.json", "verdict.json", "start_seed/history.jsonl", "start_seed/checkpoint.json",
                 "report/report.html"):
        assert (tmp_path / "out" / name).is_file(), name
    history = (tmp_path / "out" / "start_seed" / "history.jsonl").read_text().splitlines()
    assert len(history) == 1 + 11  # the budget is exact: 12 in all, the start's own evaluation counted by the search


def test_the_budget_is_exact_and_the_start_is_a_candidate(tmp_path):
    res = _run(tmp_path / "b", 12)  # popsize 8: the second generation is cut to 4
    assert res.evaluations == 12 and len(res.history) == 1 + 12
    assert res.best_cost == min(h["cost"] for h in res.history)  # the start included


def test_a_cut_history_line_is_redone_and_a_damaged_checkpoint_rebuilt(tmp_path):
    full = _run(tmp_path / "full", 16)
    cut = tmp_path / "cut"
    _run(cut, 16)
    lines = (cut / "history.jsonl").read_text().splitlines()
    (cut / "history.jsonl").write_text("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2])
    (cut / "checkpoint.json").write_text("{ not json")
    with pytest.warns(UserWarning, match="cut off"):
        resumed = _run(cut, 16)
    assert [h["cost"] for h in resumed.history] == [h["cost"] for h in full.history]
    assert json.loads((cut / "checkpoint.json").read_text())["format"] == "retarget-optimize/2"


def test_the_checkpoint_is_data_not_code(tmp_path):
    _run(tmp_path / "d", 8)
    assert not list((tmp_path / "d").glob("*.pkl"))
    json.loads((tmp_path / "d" / "checkpoint.json").read_text())  # plain JSON


def test_strategy_seeds_exist_for_any_robot_folder(tiny_robot_dir):
    from retarget.design.strategies import STRATEGIES, strategy_seeds

    robot = load_robot(tiny_robot_dir)
    seeds = strategy_seeds(robot, "back")
    assert tuple(seeds) == STRATEGIES
    for name, seq in seeds.items():
        assert seq.robot == "tiny" and seq.stiffness is not None, name
        assert (seq.targets >= robot.lower - 1e-9).all() and (seq.targets <= robot.upper + 1e-9).all()
    assert seeds["limp"].stiffness.values[-1].max() == 0.0 and seeds["hold"].stiffness.values.min() == 1.0
    knee = robot.index("knee_l")
    assert seeds["crouch"].targets[-1, knee] > 0.2  # the crouch bends the knees


def test_stiffness_timeline_reaches_the_servos(nao):
    """A full-stiffness timeline is the plain sequence, bit for bit; going limp takes the joint torques down."""
    from retarget.design.strategies import strategy_seeds
    from retarget.sim.rollout import simulate, simulate_batch

    seeds = strategy_seeds(nao, "front")
    hold, limp = seeds["hold"], seeds["limp"]
    plain = replace(hold, stiffness=None)
    scen = scenario("push-front")
    a, b = simulate_batch(nao, scen, [hold, plain])
    np.testing.assert_array_equal(a.sensordata, b.sensordata)
    single = simulate(nao, scen, limp, engine="python")
    batch = simulate(nao, scen, limp)
    np.testing.assert_array_equal(single.sensordata, batch.sensordata)  # the rate-limited stiffness, both paths
    from retarget.damage.score import score

    assert score(batch, nao).measures["peak_joint_torque"] < score(a, nao).measures["peak_joint_torque"]


def test_a_search_never_returns_worse_than_its_best_start(tmp_path, nao):
    from retarget.design.search import DesignConfig, design_fall

    res = design_fall(nao, scenario("push-front"), tmp_path / "s",
                      DesignConfig(strategies=False, budget=6, n_starts=1), seeds={"human": _seed()})
    assert res.best_cost <= res.start_costs["human"]
    saved = json.loads((tmp_path / "s" / "search.json").read_text())
    assert saved["winner"] == res.winner and saved["best_cost"] == res.best_cost
    assert saved["runs"]["human"]["parameterization"] == "joints"  # the portfolio's first run


def test_the_search_samples_of_the_uncertainty_set():
    """The fast sample is the audit's four variants; the broad one adds the turned pushes, the other floor (whichever
    that is) and the damping, all variants of the set; an intentional fall has no push to vary; the CLI offers the
    same names, and an unknown one is refused."""
    from retarget.cli.optimize import optimize as optimize_cli
    from retarget.errors import RetargetError
    from retarget.sim.uncertainty import SAMPLES, sample, uncertainty_set

    fast = [k for k, _ in sample(scenario("push-front"))]
    assert fast == ["nominal", "push x0.7", "push x1.3", "friction 0.5"]
    for floor, other in (("hard", "floor carpet"), ("carpet", "floor hard")):
        scen = scenario("push-left", floor=floor)
        broad = dict(sample(scen, "broad"))
        assert set(fast) < set(broad) and other in broad and len(broad) == 9
        assert {"push -20 deg", "push +20 deg", "damping x0.5", "damping x1.5"} <= set(broad)
        full = dict(uncertainty_set(scen))
        assert all(broad[k] == full[k] for k in broad)
    assert [k for k, _ in sample(scenario("intentional"), "broad")] == [
        "nominal", "friction 0.5", "floor carpet", "damping x0.5", "damping x1.5"]
    choice = next(p for p in optimize_cli.params if p.name == "sample_name").type
    assert list(choice.choices) == list(SAMPLES)
    with pytest.raises(RetargetError, match="unknown sample"):
        sample(scenario("push-front"), "everything")


def _tiny_search(robot, tmp_path, scenarios=None, **options):
    """A three-candidate search of the NAO's front fall from the human seed alone, and its saved search.json."""
    from retarget.design.search import DesignConfig, design_fall

    res = design_fall(robot, scenario("push-front"), tmp_path / "s",
                      DesignConfig(strategies=False, budget=3, n_starts=1, **options), seeds={"human": _seed()},
                      scenarios=scenarios)
    return res, json.loads((tmp_path / "s" / "search.json").read_text())


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_a_broad_search_scores_its_candidates_on_the_broad_sample(tmp_path, nao):
    from retarget.design.search import search_scenarios

    scen = scenario("push-front")
    res, saved = _tiny_search(nao, tmp_path, sample="broad")
    assert saved["sample"] == "broad" and res.best.provenance["search"]["sample"] == "broad"
    assert saved["search_scenarios"] == [s.as_dict() for s in search_scenarios(scen, "broad")]
    assert len(saved["search_scenarios"]) == 9
    assert len(res.best.diagnostics["scenarios"]) == 9  # the best candidate's cost parts, one per variant


def test_a_search_at_the_judged_step_scores_its_candidates_as_they_are_judged(tmp_path, nao):
    """With `search_timestep` at the scenario's own 0.5 ms the candidates are scored at that step (the default 1 ms
    is coarser) and the step is recorded; a step that is not positive is refused."""
    from retarget.design.search import SEARCH_TIMESTEP, search_scenarios
    from retarget.errors import RetargetError

    scen = scenario("push-front")
    assert scen.timestep == 0.0005 < SEARCH_TIMESTEP
    assert {s.timestep for s in search_scenarios(scen, "fast")} == {SEARCH_TIMESTEP}
    assert {s.timestep for s in search_scenarios(scen, "fast", 0.0005)} == {0.0005}
    res, saved = _tiny_search(nao, tmp_path, search_timestep=0.0005)
    assert {s["timestep"] for s in saved["search_scenarios"]} == {0.0005}
    assert res.best.provenance["search"]["search_timestep"] == 0.0005
    with pytest.raises(RetargetError, match="not positive"):
        search_scenarios(scen, "fast", 0.0)


def test_a_search_given_one_variant_scores_its_candidates_there_alone(tmp_path, nao):
    """The reachability study tunes a fall to one variant: the candidates are scored in it alone, so the best's
    saved cost is its cost in that variant, scored again from scratch."""
    from retarget.design.optimizer import Evaluator
    from retarget.design.search import DEFAULT_PENALTIES, search_scenarios
    from retarget.sim.uncertainty import uncertainty_set

    target = search_scenarios(dict(uncertainty_set(scenario("push-front")))["push x1.3"], "fast")[:1]
    res, saved = _tiny_search(nao, tmp_path, scenarios=target)
    assert saved["sample"] == "given" and saved["search_scenarios"] == [target[0].as_dict()]
    assert len(res.best.diagnostics["scenarios"]) == 1
    again = Evaluator(nao, target, DEFAULT_PENALTIES, "mean")([res.best])[0][0]
    assert again == pytest.approx(res.search_cost, rel=1e-6)  # the history keeps x to 8 decimals
    judged = [replace(target[0], timestep=0.0005, after=2.5)]  # the variant as it is judged
    assert Evaluator(nao, judged, DEFAULT_PENALTIES, "mean")([res.best])[0][0] == pytest.approx(res.best_cost,
                                                                                                 rel=1e-6)
    nominal = Evaluator(nao, search_scenarios(scenario("push-front"), "fast")[:1], DEFAULT_PENALTIES, "mean")
    assert nominal([res.best])[0][0] != pytest.approx(res.best_cost, rel=1e-3)  # not the nominal push's cost


def test_a_worst_case_search_ranks_candidates_by_their_worst_scenario(tmp_path, nao):
    from retarget.design.optimizer import Evaluator
    from retarget.design.search import DEFAULT_PENALTIES, search_scenarios

    scen = scenario("push-front")
    res, saved = _tiny_search(nao, tmp_path, aggregate="max")
    assert saved["aggregate"] == "max" and res.best.provenance["search"]["aggregate"] == "max"
    cost, parts = Evaluator(nao, search_scenarios(scen), DEFAULT_PENALTIES, "max")([res.best])[0]
    assert cost == pytest.approx(res.search_cost, rel=1e-6)
    assert cost == max(p["cost"] for p in parts) > min(p["cost"] for p in parts)


def test_an_aggregate_registered_by_name_is_a_search_cost():
    """A study's own aggregate (e.g. its goal's margin) is registered by name, then named like mean and max; a name
    taken is refused, an unknown one names the choices."""
    from retarget.design import optimizer
    from retarget.design.optimizer import AGGREGATES, aggregate_costs, register_aggregate
    from retarget.errors import RetargetError

    costs = [0.3, 0.4, 0.5]
    assert aggregate_costs(costs, "mean") == pytest.approx(0.4) and aggregate_costs(costs, "max") == 0.5
    register_aggregate("second", "second best", lambda c: sorted(c)[1])
    try:
        assert aggregate_costs([0.5, 0.3, 0.4], "second") == 0.4 and AGGREGATES["second"] == "second best"
        with pytest.raises(ValueError, match="already registered"):
            register_aggregate("mean", "mean", lambda c: 0.0)
    finally:
        AGGREGATES.pop("second"), optimizer._AGGREGATE_FUNCTIONS.pop("second")
    with pytest.raises(RetargetError, match="unknown aggregate 'second'"):
        aggregate_costs(costs, "second")


def test_an_unknown_aggregate_is_refused_with_the_choices(nao):
    from retarget.design.optimizer import Evaluator, aggregate_costs
    from retarget.design.search import DEFAULT_PENALTIES
    from retarget.errors import RetargetError

    with pytest.raises(RetargetError, match="use one of mean, max"):
        aggregate_costs([1.0], "median")
    with pytest.raises(RetargetError, match="unknown aggregate 'median'"):  # before any rollout
        Evaluator(nao, [scenario("push-front")], DEFAULT_PENALTIES, "median")


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_the_best_is_chosen_at_the_judged_step_among_the_starts_and_each_runs_leaders(tmp_path, nao):
    """The 1 ms search step ranks some falls wrongly, so the starts and each run's best candidates are scored again
    at the scenario's own step: the best is the cheapest there, its saved cost is its cost there scored from scratch,
    and it is never worse there than any start; without the confirmation the search's ranking stands."""
    from retarget.damage.feasibility import FEASIBLE_CEILING
    from retarget.design.optimizer import Evaluator
    from retarget.design.search import DEFAULT_PENALTIES, DesignConfig, design_fall, search_scenarios
    from retarget.sim.uncertainty import sample

    scen = scenario("push-front")
    starts = {"human": _seed(), **{k: v for k, v in strategy_seeds(nao, "front").items() if k in ("hold", "limp")}}
    res = design_fall(nao, scen, tmp_path / "s", DesignConfig(strategies=False, budget=9, n_starts=2, confirm=2),
                      seeds=starts)
    saved = json.loads((tmp_path / "s" / "search.json").read_text())
    conf = saved["confirmation"]
    assert conf["timestep"] == scen.timestep and len(conf["candidates"]) == 3 + 2 * 2
    costs = [c["cost"] for c in conf["candidates"]]
    assert res.best_cost == min(costs) == saved["best_cost"]
    picked = conf["candidates"][conf["pick"]]
    assert (picked["start"], picked["refined"]) == (res.winner, res.refined)
    assert res.search_cost == picked["search_cost"] == saved["search_cost"]
    # two models: every candidate's cost differs between them, but holding's (no reaction is the unit of both), and
    # some by more than 0.1 %; an infeasible fall's cost is FEASIBLE_CEILING + its violation + a tie-break, and a
    # violation (a speed over a limit) can agree between the steps closer than its damage does: the ceiling apart
    def part(cost: float) -> float:
        return cost - FEASIBLE_CEILING if cost > FEASIBLE_CEILING else cost

    moved = [c for c in conf["candidates"] if c["refined"] or c["start"] != "hold"]
    assert all(c["cost"] != c["search_cost"] for c in moved)
    assert any(part(c["cost"]) != pytest.approx(part(c["search_cost"]), rel=1e-3) for c in moved)
    judged = [v for _, v in sample(scen)]
    again = Evaluator(nao, judged, DEFAULT_PENALTIES, "mean")([res.best, *starts.values()])
    assert again[0][0] == pytest.approx(res.best_cost, rel=1e-6)
    assert all(again[0][0] <= c for c, _ in again[1:])
    plain = design_fall(nao, scen, tmp_path / "p", DesignConfig(strategies=False, budget=9, n_starts=2, confirm=0),
                        seeds=starts)
    search_costs = [c["search_cost"] for c in conf["candidates"]]
    assert plain.best_cost == plain.search_cost == pytest.approx(min(search_costs), rel=1e-9)
    assert plain.best_cost == min([*plain.start_costs.values(), *(r.best_cost for r in plain.runs.values())])
    assert json.loads((tmp_path / "p" / "search.json").read_text())["confirmation"] is None
    assert Evaluator(nao, search_scenarios(scen), DEFAULT_PENALTIES, "mean")([plain.best])[0][0] == pytest.approx(
        plain.best_cost, rel=1e-6)


def test_the_portfolio_alternates_parameterizations():
    from retarget.design.search import run_parameterizations
    from retarget.errors import RetargetError

    assert run_parameterizations("portfolio", 3) == ["joints", "basis", "joints"]
    assert run_parameterizations("basis", 2) == ["basis", "basis"]
    with pytest.raises(RetargetError, match="unknown parameterization"):
        run_parameterizations("pca", 2)


def test_exports_carry_the_stiffness(tmp_path, nao):
    from retarget.design.strategies import strategy_seeds
    from retarget.library.export import servo_table, to_naoqi
    from retarget.sequence import load_sequence

    seq = strategy_seeds(nao, "back")["crouch_then_limp"]
    back = load_sequence(save_sequence(seq, tmp_path / "s.json"))
    np.testing.assert_array_equal(back.stiffness.values, np.round(seq.stiffness.values, 6))
    nq = to_naoqi(seq)
    assert nq["stiffness"]["names"] == nq["names"] and min(nq["stiffness"]["stiffnessLists"][0]) == 0.0
    kp = np.array([s.kp for s in nao.servos])
    table = servo_table(seq, kp, kp * 0, 0.01).splitlines()
    assert table[0].startswith("time_s,HeadYaw_target_rad,HeadYaw_kp,HeadYaw_kd")
    assert float(table[-1].split(",")[2]) == 0.0  # limp at the end: kp 0


def test_the_strategy_basis_moves_one_group_per_direction_and_no_two_alike(nao):
    from retarget.design.strategies import strategy_basis

    groups = nao.joint_groups()
    for direction in ("front", "back", "left"):
        names, B = strategy_basis(nao, direction, nao.actuated)
        assert B.shape == (len(names), len(nao.actuated)) and len(names) >= 3
        for name, row in zip(names, B):
            group = name.split(":")[1]
            outside = [k for k, j in enumerate(nao.actuated) if j not in groups[group]]
            assert not row[outside].any(), name  # a direction moves its own group only
        unit = B / np.linalg.norm(B, axis=1, keepdims=True)
        cos = np.abs(unit @ unit.T) - np.eye(len(B))
        assert cos.max() < 0.98  # no two directions alike


def test_basis_coefficients_decode_to_the_strategy_posture(nao):
    """x = 0 is the start's keyframes; a coefficient of 1 on crouch:legs at every keyframe of the hold start puts
    the legs in the crouch posture and leaves the other joints standing."""
    from retarget.design.strategies import strategy_postures, strategy_seeds

    hold = strategy_seeds(nao, "front")["hold"]
    d = design_from_sequence(nao, hold, parameterization="basis", direction="front")
    joints_d = design_from_sequence(nao, hold)
    assert d.dim < joints_d.dim / 3
    K, b = len(d.key_q), list(d.basis_names).index("crouch:legs")
    np.testing.assert_allclose(decode(d, nao, np.zeros(d.dim)).targets, decode(joints_d, nao, np.zeros(
        joints_d.dim)).targets, atol=1e-12)
    x = np.zeros(d.dim)
    x[[k * len(d.basis) + b for k in range(K)]] = 1.0
    q = decode(d, nao, x).targets
    crouch = strategy_postures(nao, "front")["crouch"]
    legs = [nao.index(j) for j in nao.joint_groups()["legs"]]
    rest = [i for i in range(len(nao.joint_names)) if i not in legs]
    np.testing.assert_allclose(q[:, legs], np.tile(np.clip(crouch, nao.lower, nao.upper)[legs], (K, 1)), atol=1e-9)
    np.testing.assert_allclose(q[:, rest], np.tile(nao.standing[rest], (K, 1)), atol=1e-12)


def test_unknown_parameterization_is_refused(nao):
    from retarget.errors import RetargetError

    with pytest.raises(RetargetError, match="parameterization"):
        design_from_sequence(nao, _seed(), parameterization="pca")


def test_the_cost_without_the_valuable_goal_has_no_valuable_terms(nao):
    """The NAO's stiff backward fall lands on its head: the default cost counts it, NO_VALUABLE_GOAL does not, and
    the objective part is the same."""
    from retarget.damage.score import score
    from retarget.design.optimizer import penalised_cost
    from retarget.design.search import DEFAULT_PENALTIES, NO_VALUABLE_GOAL
    from retarget.sim.rollout import simulate

    d = score(simulate(nao, scenario("push-back", reaction="hold")), nao)
    assert [c.part for c in d.valuable_contacts] == ["head"]
    with_goal, parts = penalised_cost(d, nao, DEFAULT_PENALTIES, 1.0)
    without, free = penalised_cost(d, nao, NO_VALUABLE_GOAL, 1.0)
    assert parts["valuable"] > 0.4 and free["valuable"] == 0.0 and free["clearance"] == 0.0
    assert free["objective"] == parts["objective"] and without < with_goal


def test_every_design_command_shares_the_one_set_of_defaults():
    """`retarget optimize`, `library build` and a sweep's settings take DesignConfig's defaults (budget, starts,
    seed, parameterisation, sample, aggregate): one design workflow, one set of defaults."""
    from retarget.cli.library import library
    from retarget.cli.optimize import optimize as optimize_cli
    from retarget.design.search import DesignConfig
    from retarget.design.sweep import DEFAULTS

    config = DesignConfig()
    opts = {p.name: p.default for p in optimize_cli.params}
    assert (opts["budget"], opts["n_starts"], opts["seed"], opts["parameterization"], opts["sample_name"],
            opts["aggregate"], opts["strategies"], opts["resume"]) == (
        config.budget, config.n_starts, config.seed, config.parameterization, config.sample, config.aggregate,
        config.strategies, config.resume)
    build = library.commands["build"]
    assert next(p.default for p in build.params if p.name == "budget") == config.budget
    assert all(DEFAULTS[k] == v for k, v in config.__dict__.items())


def test_the_design_workflow_writes_the_design_its_verdict_and_report(tmp_path, nao):
    """`design`: the search, then the verdict (no reaction, the start, the design), best.json, verdict.json and the
    report; a search whose best is its start says so and shows that start once, as the design."""
    from retarget.design.search import DesignConfig
    from retarget.design.workflow import run_design
    from retarget.sequence import load_sequence

    config = DesignConfig(strategies=False, budget=3, n_starts=1)
    made = run_design(nao, scenario("push-front"), tmp_path / "d", config, seeds={"human": _seed()},
                      with_spread=False, inputs={"fall": tmp_path / "none.json"})
    saved = json.loads((tmp_path / "d" / "verdict.json").read_text())
    assert load_sequence(tmp_path / "d" / "best.json").targets.shape == made.best.targets.shape
    assert (made.report / "report.html").is_file() and (made.report / "damage.json").is_file()
    assert saved["provenance"]["parameters"]["design"] == json.loads(json.dumps(config.as_dict()))
    assert [f.label for f in made.verdict.falls] == ["no reaction", "start: human", "designed"]
    shown = [f.label for f in made.verdict.shown()]
    page = json.loads((made.report / "damage.json").read_text())
    assert [f["label"] for f in page["falls"]] == shown and saved["verdict"] == made.verdict.lines()
    assert made.goal is None and saved["goal"] is None and "notes" not in page  # the goal needs the spread
    if made.search.refined:
        assert shown == ["no reaction", "start: human", "designed"]
        assert "nothing better" not in made.search_line()
    else:  # the design is the start: shown once, and said first
        assert shown == ["no reaction", "start: human"]
        assert any("found nothing better than its start (human)" in w for w in made.verdict.warnings)
        assert made.search_line().endswith("the search found nothing better than its start")
        assert made.verdict.lines()[0].startswith("The search found nothing better than its start")
    assert saved["refined"] == made.search.refined and saved["winner"] == "human"
