"""Physics of the simulated falls and of the damage measurement."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from conftest import shipped_nao_fall, tiny_meta, write_robot

from retarget.damage.evaluate import evaluate_named
from retarget.damage.objective import objective
from retarget.damage.score import load_magnitudes, score
from retarget.retargeting.pipeline import retarget_file
from retarget.robots.model import load_robot
from retarget.robots.mujoco_model import MjIndex, mujoco_model, shaped_links, standing_state
from retarget.sim.result import energies
from retarget.sim.rollout import simulate, simulate_batch
from retarget.sim.scenarios import scenario

G = 9.81


def _cmu_seq():
    return shipped_nao_fall()


def test_paper_objective_reproduces_the_published_fitness():
    import re

    from conftest import SHARED, shared_or_skip

    text = shared_or_skip(SHARED / "method.md").read_text()
    for name in ("BackHead", "BackLow"):
        block = text[text.index(f"{name} (f ="):]
        published = float(re.search(r"\(f = ([\d.]+)\)", block).group(1))
        J = np.array([[float(x) for x in re.search(rf"- {k}:\s+([\d. ]+)", block).group(1).split()]
                      for k in ("axial", "radial", "rot", "rad")]).T
        assert J.shape == (22, 4)
        assert objective(J) == pytest.approx(published, rel=1e-3)


def test_dropped_robot_contact_impulse_equals_its_momentum_change(nao):
    """Drop the NAO from 0.2 m: the floor's impulse minus gravity's equals m Δv of the CoM."""
    model = mujoco_model(nao)
    data = standing_state(model, nao)
    data.qpos[2] += 0.2
    mujoco.mj_forward(model, data)
    links = shaped_links(nao)
    idx = MjIndex.of(model, nao)
    contact = np.array([np.arange(idx.sensors[f"contact:{ln}"].start + 1, idx.sensors[f"contact:{ln}"].start + 4)
                        for ln in links])
    vz, fz = [], []
    dt = model.opt.timestep
    for _ in range(int(round(0.8 / dt))):
        mujoco.mj_step(model, data)
        mujoco.mj_subtreeVel(model, data)  # from the step's start state, the instant the sensors describe
        vz.append(data.subtree_linvel[model.body(nao.root_link).id][2])
        fz.append(-data.sensordata[contact][:, 2].sum())  # force on the robot
    vz, fz = np.array(vz), np.array(fz)
    first = int(np.argmax(fz > 0))
    assert vz[first - 1] < -1.5  # it was falling at about sqrt(2 g h)
    k0, k1 = first - 5, first + int(round(0.2 / dt))
    impulse = (fz[k0:k1] - nao.mass * G).sum() * dt  # sensors hold the values at the start of each step
    assert impulse == pytest.approx(nao.mass * (vz[k1] - vz[k0]), rel=0.01)


def test_at_rest_the_ankle_wrenches_carry_the_weight(robot):
    model = mujoco_model(robot)
    data = standing_state(model, robot)
    for _ in range(1000):
        mujoco.mj_step(model, data)
    idx = MjIndex.of(model, robot)
    total = np.zeros(3)
    below = 0.0
    for foot in ("left_foot", "right_foot"):
        parent = {j.child: j for j in robot.joints + robot.fixed_joints}
        link = robot.frames[foot]
        while parent[link].kind == "fixed":
            link = parent[link].parent
        j = parent[link]
        R = data.site_xmat[model.site(f"jsite:{j.name}").id].reshape(3, 3)
        total += R @ data.sensordata[idx.sensors[f"force:{j.name}"]]
        below += model.body_subtreemass[model.body(j.child).id]
    assert abs(total[2]) == pytest.approx((robot.mass - below) * G, rel=0.005)
    assert np.hypot(total[0], total[1]) < 0.01 * robot.mass * G


def test_wrench_sensors_agree_with_mujoco_body_forces(nao):
    """The joint force/torque sensors against a recomputation from cfrc_int (MuJoCo's body interaction
    forces, expressed at the subtree CoM), moved to the joint site and into its frame."""
    model = mujoco_model(nao)
    res = None
    data = standing_state(model, nao)
    torso = model.body("torso").id
    for k in range(600):
        data.xfrc_applied[torso, 0] = -60.0 if 100 <= k < 150 else 0.0
        mujoco.mj_step(model, data)
        if k in (120, 300, 450):
            mujoco.mj_forward(model, data)  # sensors and cfrc_int of one and the same state
            idx = MjIndex.of(model, nao)
            for j in nao.joints:
                b = model.body(j.child).id
                site = model.site(f"jsite:{j.name}").id
                R = data.site_xmat[site].reshape(3, 3)
                c = data.subtree_com[model.body_rootid[b]]
                tau_c, f = data.cfrc_int[b, :3], data.cfrc_int[b, 3:]
                tau_site = tau_c - np.cross(data.site_xpos[site] - c, f)
                np.testing.assert_allclose(data.sensordata[idx.sensors[f"force:{j.name}"]], R.T @ f, atol=1e-9)
                np.testing.assert_allclose(data.sensordata[idx.sensors[f"torque:{j.name}"]], R.T @ tau_site,
                                           atol=1e-9)
                res = True
    assert res


def test_same_scenario_and_seed_give_identical_numbers(nao):
    a = score(simulate(nao, scenario("push-back", reaction="hold")), nao)
    b = score(simulate(nao, scenario("push-back", reaction="hold")), nao)
    assert a.objective == b.objective
    np.testing.assert_array_equal(a.impulses, b.impulses)


def test_batch_path_gives_the_same_numbers_as_the_single_path(nao):
    seq = _cmu_seq()
    slow = replace(seq, times=seq.times * 1.5)
    scen = scenario("push-front")
    singles = [simulate(nao, scen, s, engine="python") for s in (seq, slow)]
    batch = simulate_batch(nao, scen, [seq, slow, seq], nthread=2)
    for single, b in zip(singles + singles[:1], batch):
        np.testing.assert_array_equal(b.state_qpos, single.state_qpos)
        np.testing.assert_array_equal(b.state_qvel, single.state_qvel)
        np.testing.assert_array_equal(b.times, single.times)
        np.testing.assert_array_equal(b.sensordata, single.sensordata)
        assert score(b, nao).objective == score(single, nao).objective
    assert score(batch[0], nao).objective != score(batch[1], nao).objective


@pytest.mark.parametrize("name", ["push-back", "push-front"])
def test_nao_no_reaction_falls_hit_the_head_first(nao, name):
    hold = evaluate_named(nao, scenario(name), "hold").damage
    assert hold.status == "ok"
    assert hold.first_contact == "Head"
    assert any(c.part == "head" for c in hold.valuable_contacts)
    assert hold.impact_speed > 2.5
    # the largest force impulses sit on the head joints (paper IDs 1, 2)
    assert hold.worst_joint["axial"] in ("HeadYaw", "HeadPitch")
    assert hold.worst_joint["radial"] in ("HeadYaw", "HeadPitch")


def test_nao_front_no_reaction_scores_worse_than_limp(nao):
    hold = evaluate_named(nao, scenario("push-front"), "hold").damage
    limp = evaluate_named(nao, scenario("push-front"), "limp").damage
    assert hold.objective > limp.objective


def test_retargeted_fall_that_folds_the_legs_lands_slower(nao):
    """A LAFAN1 push-and-fall (the subject drops onto a knee) retargeted onto the NAO, pushed backwards: it folds
    the legs and the first impact is slower than the rigid robot's. (With self-collisions simulated, the raw human
    fall no longer scores better than no reaction: its limbs strike each other; designing it is the optimizer's
    job, see the case study.)"""
    from conftest import BVH_DIR, shared_or_skip

    seq = retarget_file(shared_or_skip(BVH_DIR / "lafan1_pushAndFall1_subject1.bvh"), nao, check_self_collisions=False)
    knee = seq.targets[:, nao.index("LKneePitch")]
    assert knee.max() > nao.standing[nao.index("LKneePitch")] + 0.3  # it folds the legs
    hold = evaluate_named(nao, scenario("push-back"), "hold").damage
    fall = evaluate_named(nao, scenario("push-back"), seq).damage
    assert fall.status == "ok"
    assert fall.impact_speed < 0.95 * hold.impact_speed


def test_shipped_demo_fall_lands_on_a_hand(nao):
    """The CMU forward dive retargeted onto the NAO lands on a wrist, far slower than the rigid robot lands on its
    head, and where the head touches afterwards it is slower than the rigid robot's head strike. With the servos'
    armature from their rotor inertias it is not under its limit (1.56 m/s against 0.5): keeping it off is the
    design's job (the demo and the case study)."""
    seq = _cmu_seq()
    hold = evaluate_named(nao, scenario("push-front"), "hold").damage
    fall = evaluate_named(nao, scenario("push-front"), seq).damage
    assert hold.first_contact == "Head" and any(c.part == "head" for c in hold.valuable_contacts)
    assert fall.first_contact in ("l_wrist", "r_wrist") and fall.impact_speed < 0.7 * hold.impact_speed
    rigid = max(c.vertical_speed for c in hold.valuable_contacts if c.part == "head")
    assert all(c.vertical_speed < 0.7 * rigid for c in fall.valuable_contacts if c.part == "head")


def test_energy_is_accounted_for_in_a_fall(nao):
    """Kinetic energy at the head impact cannot exceed the potential energy lost plus the push's work."""
    res = simulate(nao, scenario("push-back", reaction="hold"))
    d = score(res, nao)
    k = int(np.searchsorted(res.times, d.impacts[0].time))
    ke, pe = energies(res)
    push_work = 0.5 * nao.mass * 1.0 ** 2 * 2  # generous bound on the push's work (J)
    assert ke[k - 1] <= (pe[0] - pe[k - 1]) + push_work
    assert ke[k - 1] > 0.5 * (pe[0] - pe[k - 1])  # most of the lost height became speed


def test_diverging_simulation_is_reported_not_scored(tmp_path):
    meta = tiny_meta()
    meta["servo"]["default"].update(kp=1e12, kv=0.0, armature=0.0, damping=0.0)
    robot = load_robot(write_robot(tmp_path / "stiff", meta))
    res = simulate(robot, scenario("intentional", reaction="hold"))
    d = score(res, robot)
    assert res.status == "diverged" and d.status == "diverged"
    assert d.objective is None and d.problems and not d.violations


def test_loads_are_non_negative_magnitudes(nao):
    res = simulate(nao, scenario("push-left", reaction="hold"))
    L = load_magnitudes(res, nao)
    assert L.shape == (len(res.times), nao.n, 4) and (L >= 0).all()


def test_debounce_fills_only_short_gaps_between_contacts():
    from retarget.damage.impacts import debounce

    col = np.array([0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 0, 0], bool)  # gaps of 2 and 3 between contacts, open ends
    out = debounce(np.stack([col, col[::-1]], axis=1), 2)
    assert out[:, 0].astype(int).tolist() == [0, 1, 1, 1, 1, 1, 0, 0, 0, 1, 0, 0]
    assert out[:, 1].tolist() == out[::-1, 0].tolist()  # per column, direction-free
    assert not debounce(np.zeros((5, 1), bool), 3).any() and debounce(np.ones((5, 1), bool), 3).all()


def test_link_velocities_from_the_record_equal_mujocos_sensors(nao):
    """link_motion_at recomputes what framepos/framelinvel/frameangvel sensors would have read at each row."""
    from retarget.robots.mujoco_model import build_spec
    from retarget.sim.result import link_motion_at

    res = simulate(nao, scenario("push-back", reaction="hold"))
    spec = build_spec(nao, timestep=res.meta["timestep_s"])
    for tag, kind in (("p", mujoco.mjtSensor.mjSENS_FRAMEPOS), ("v", mujoco.mjtSensor.mjSENS_FRAMELINVEL),
                      ("w", mujoco.mjtSensor.mjSENS_FRAMEANGVEL)):
        spec.add_sensor(name=f"check_{tag}", type=kind, objtype=mujoco.mjtObj.mjOBJ_XBODY, objname="LForeArm")
    model = spec.compile()
    data = mujoco.MjData(model)
    rows = np.arange(1, len(res.times), 97)
    kin = link_motion_at(res, rows, "LForeArm")
    for i, k in enumerate(rows):
        data.qpos[:], data.qvel[:] = res.state_qpos[k - 1], res.state_qvel[k - 1]
        mujoco.mj_forward(model, data)
        for tag, key in (("p", "pos"), ("v", "linvel"), ("w", "angvel")):
            np.testing.assert_allclose(kin[key][i], data.sensor(f"check_{tag}").data, atol=1e-12)
    assert np.abs(kin["linvel"]).max() > 1.0  # the forearm really moves in this fall


def test_a_sequence_is_scored_until_it_has_ended_and_settled(nao):
    """A sequence longer than the scenario's span is simulated to its end and SETTLE_AFTER_SEQUENCE beyond (damage
    done late is scored: a search once rewarded falls whose last impact came after its span); a shorter one keeps
    the span; a candidate's record does not depend on the others in its batch; both engines agree."""
    from retarget.design.strategies import strategy_seeds
    from retarget.sim.rollout import SETTLE_AFTER_SEQUENCE, simulate, simulate_batch

    crouch = strategy_seeds(nao, "front")["crouch"]
    short, long = (replace(crouch, times=crouch.times * end / crouch.duration) for end in (1.5, 4.0))  # s
    scen = scenario("push-front", timestep=0.001)
    assert short.duration + SETTLE_AFTER_SEQUENCE < scen.after < long.duration
    a, b = simulate_batch(nao, scen, [short, long], stop_at_rest=False)  # every step, as the single path
    dt = scen.timestep
    assert a.times[-1] - a.start_time == pytest.approx(scen.after, abs=1.5 * dt)
    assert b.times[-1] - b.start_time == pytest.approx(long.duration + SETTLE_AFTER_SEQUENCE, abs=1.5 * dt)
    alone = simulate(nao, scen, short)
    np.testing.assert_array_equal(a.sensordata, alone.sensordata)  # the long companion changed nothing
    np.testing.assert_array_equal(b.sensordata, simulate(nao, scen, long, engine="python").sensordata)


def test_jobs_of_different_spans_share_rollout_calls_without_changing_a_record(nao, monkeypatch):
    """simulate_jobs sorts the candidates of all jobs on one model by span and cuts them into rollout calls (here
    forced to two candidates a call): a short candidate beside a longer one from another job, a job whose every
    candidate is shorter than the call it lands in, and a push of another strength each keep the record they
    have alone."""
    from retarget.design.strategies import strategy_seeds
    from retarget.sim import rollout
    from retarget.sim.rollout import run_to_trigger, simulate, simulate_jobs

    crouch = strategy_seeds(nao, "front")["crouch"]
    short, mid, long = (replace(crouch, times=crouch.times * end / crouch.duration) for end in (1.2, 2.6, 3.4))
    base = scenario("push-front", timestep=0.002)
    strong = replace(base, push=replace(base.push, speed=base.push.speed * 1.3))
    jobs = [(base, run_to_trigger(nao, base), [long, short]), (strong, run_to_trigger(nao, strong), [mid, short])]
    assert jobs[0][1].model is jobs[1][1].model  # one model: the four candidates are rolled out together
    monkeypatch.setattr(rollout, "BATCH_BYTES", 1.0)  # two candidates (the thread count) per rollout call
    together = simulate_jobs(nao, jobs, nthread=2, stop_at_rest=False)  # the calls of every step
    monkeypatch.undo()
    for (scen, _, seqs), results in zip(jobs, together):
        for seq, res in zip(seqs, results):
            alone = simulate(nao, scen, seq)
            np.testing.assert_array_equal(res.times, alone.times)
            np.testing.assert_array_equal(res.sensordata, alone.sensordata)
            np.testing.assert_array_equal(res.state_qpos, alone.state_qpos)
    assert len(together[0][0].times) > len(together[1][0].times) > len(together[0][1].times)


CONVERGENCE_TOLERANCE = 0.05  # relative: the convergence study's tolerance, what a faster simulation may change


def _report_numbers(rep) -> dict[str, float]:
    """A damage report's numbers: f, f*, every impulse, measure and feasibility amount (by name)."""
    out = {"f": rep.objective, "f*": rep.objective_unit_free, "impacts": len(rep.impacts),
           "overload_s": rep.feasibility.overload_s, "limit_torque": rep.feasibility.limit_torque_excess,
           "impact_speed": rep.feasibility.impact_speed_excess, "range": rep.feasibility.joint_range_excess}
    out.update({f"impulse{i}": v for i, v in enumerate(rep.impulses.ravel())})
    out.update({f"measure:{k}": v for k, v in rep.measures.items() if v is not None})
    out.update({f"amount:{k}": v for k, v in rep.feasibility.amounts.items()})
    return out


@pytest.mark.parametrize("robot_name,direction,seeds",
                         [("nao", "front", ("crouch", "brace")), ("h1", "back", ("hold",))])
def test_stopping_at_rest_keeps_the_damage_report(robot_name, direction, seeds, request):
    """A rollout stopped once the robot is at rest, its last state held to the end of its span, scores as the fall
    simulated to its end: every number of the report within the convergence tolerance (here: equal) and the same
    feasibility verdict; the NAO's braced arms, which press at their rating, are not stopped (REST_RATING_BAND);
    the others stop at least a second early."""
    from retarget.design.strategies import strategy_seeds
    from retarget.sim import rollout
    from retarget.sim.rollout import run_to_trigger, simulate_jobs

    robot = request.getfixturevalue(robot_name)
    scen = scenario(f"push-{direction}")
    pre = run_to_trigger(robot, scen)
    seqs = [strategy_seeds(robot, direction)[s] for s in seeds]
    simulated = []
    real = rollout.roll_until_rest
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rollout, "roll_until_rest", lambda *a: simulated.append((real(*a), len(a[3]))) or simulated[-1][0])
        fast = simulate_jobs(robot, [(scen, pre, seqs)], nthread=2)[0]
    full = simulate_jobs(robot, [(scen, pre, seqs)], nthread=1, stop_at_rest=False)[0]
    for name, a, b, (rows, span) in zip(seeds, full, fast, simulated):
        assert len(a.times) == len(b.times) and np.all(np.diff(b.times) > 0)
        ra, rb = score(a, robot), score(b, robot)
        assert ra.feasibility.feasible == rb.feasibility.feasible
        assert ra.feasibility.holds == rb.feasibility.holds
        na, nb = _report_numbers(ra), _report_numbers(rb)
        assert na.keys() == nb.keys()
        for k in na:
            assert nb[k] == pytest.approx(na[k], rel=CONVERGENCE_TOLERANCE, abs=1e-9), (name, k)
        if name == "brace":
            assert rows == span  # the arms press at their rating to the end
        else:
            assert rows < span - round(1.0 / scen.timestep), (name, rows, span)  # a second or more saved


def test_a_rollout_in_pieces_is_the_one_call_record(nao, monkeypatch):
    """Rolled out in pieces of REST_CHECK_S, each going on from the last one's state and solver warmstart, a fall
    that never comes to rest (REST_SPEED 0) is the single path's record bit for bit."""
    from retarget.design.strategies import strategy_seeds
    from retarget.sim import rollout

    seq = strategy_seeds(nao, "front")["crouch"]
    scen = scenario("push-front", timestep=0.001)
    monkeypatch.setattr(rollout, "REST_SPEED", 0.0)
    (pieces,) = simulate_batch(nao, scen, [seq])
    one = simulate(nao, scen, seq)
    np.testing.assert_array_equal(pieces.times, one.times)
    np.testing.assert_array_equal(pieces.state_qpos, one.state_qpos)
    np.testing.assert_array_equal(pieces.state_qvel, one.state_qvel)
    np.testing.assert_array_equal(pieces.sensordata, one.sensordata)


def test_a_failure_in_a_batch_stopped_at_rest_is_raised(nao, monkeypatch):
    """A candidate that fails while the worker threads roll out the others raises in the caller (the workers waiting
    for a record buffer are given theirs back, not left waiting)."""
    from retarget.design.strategies import strategy_seeds
    from retarget.sim import rollout

    seqs = list(strategy_seeds(nao, "front").values())
    real, calls = rollout._finish, []

    def failing(*args):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("the second record fails")
        return real(*args)

    monkeypatch.setattr(rollout, "_finish", failing)
    with pytest.raises(RuntimeError, match="second record"):
        simulate_batch(nao, scenario("push-front", timestep=0.002), seqs, nthread=2)


def test_held_targets_are_copied_not_stepped_with_the_same_commands():
    """rate_limited copies the commands through a run of held targets once they are reached: the commands are those
    of `rate_limit_step` stepped row by row, bit for bit (targets that move, hold before and after being reached,
    and move again)."""
    from retarget.sim.rollout import rate_limit_step, rate_limited

    rng = np.random.default_rng(3)
    held = np.repeat(rng.uniform(-1, 1, (2, 4, 3)), [5, 40, 1, 60], axis=1)  # (2, 106, 3): four held postures
    targets = np.concatenate([held, rng.uniform(-1, 1, (2, 20, 3))], axis=1)  # then moving at every row
    start, step = rng.uniform(-1, 1, (2, 3)), np.array([0.1, 0.2, 0.3])  # rad a row: held targets reached
    c, expected = start.copy(), []
    for k in range(targets.shape[1]):
        c = rate_limit_step(c, targets[:, k], step, -np.inf, np.inf)
        expected.append(c)
    assert np.stack(expected, axis=1).tobytes() == rate_limited(targets, start, step).tobytes()
