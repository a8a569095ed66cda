"""The fall library: the tilt direction's known answers, the file's round trip and its refusals, the pick by
direction, the numpy-only runtime against the sequences it plays, the closed loop against the open-loop playback,
the evaluation over directions, and the NAOqi module run against a fake ALProxy."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.spatial.transform import Rotation

from retarget.cli import cli
from retarget.damage.evaluate import evaluate_named
from retarget.damage.feasibility import order_cost
from retarget.detector import Detector, tilt_deg, tilt_direction_deg
from retarget.errors import RetargetError, RetargetWarning
from retarget.library.closed_loop import simulate_library
from retarget.library.deploy import IMU_KEYS, naoqi_library, naoqi_module, write_servo_tables
from retarget.library.evaluate import evaluate_library, library_push
from retarget.library.export import to_naoqi
from retarget.library.library import (
    FallLibrary,
    LibraryFall,
    build_library,
    library_from_dict,
    library_to_dict,
    load_library,
    save_library,
)
from retarget.library.report import load_evaluation, summary_lines, write_evaluation
from retarget.library.runtime import FallRuntime
from retarget.sequence import FallSequence, Stiffness
from retarget.sim.rollout import simulate
from retarget.sim.scenarios import scenario

ROOT = Path(__file__).resolve().parents[1]
CASE_STUDY = ROOT / "docs" / "case_study"
DIRECTIONS = {"front": 0.0, "left": 90.0, "back": 180.0, "right": -90.0}


def _lean(direction_deg: float, tilt: float, heading: float = 0.0) -> list[float]:
    """w-x-y-z quaternion of a body turned to `heading` (deg) and leaning `tilt` (deg) towards `direction_deg`
    (in its heading)."""
    d = math.radians(direction_deg)
    r = (Rotation.from_euler("z", heading, degrees=True)
         * Rotation.from_rotvec(np.array([-math.sin(d), math.cos(d), 0.0]) * math.radians(tilt)))
    x, y, z, w = r.as_quat()
    return [w, x, y, z]


@pytest.fixture(scope="module")
def nao_library(nao) -> FallLibrary:
    """The NAO's library from the case study's four designs."""
    return build_library("nao", nao.joint_names, {d: CASE_STUDY / "nao" / d / "search" for d in DIRECTIONS})


def test_tilt_and_its_direction_have_known_answers():
    """A body leaning by 30 deg towards each direction, whatever its heading: tilt 30, direction as leaned; an
    upright body tilts 0 towards 0."""
    for heading in (0.0, 70.0, -130.0, 179.0):
        for d in (0.0, 45.0, 90.0, 180.0, -90.0, -135.0, 10.0):
            q = _lean(d, 30.0, heading)
            assert tilt_deg(q) == pytest.approx(30.0)
            assert tilt_direction_deg(q) == pytest.approx(d if d != -180 else 180.0, abs=1e-9)
    assert tilt_deg([1, 0, 0, 0]) == 0.0 and tilt_direction_deg([1, 0, 0, 0]) == 0.0


def test_the_library_round_trips_and_picks_by_direction(nao_library, tmp_path):
    """Saved and read back, the library is the same; each direction goes to its range (the back range wraps
    through 180 deg), and a direction in a gap goes to the nearest range."""
    path = save_library(nao_library, tmp_path / "lib.json")
    back = load_library(path)
    assert library_to_dict(back) == library_to_dict(nao_library)
    for name, d in DIRECTIONS.items():
        for off in (-44.0, 0.0, 44.0):
            assert back.pick(d + off).name == name
    assert back.pick(-179.5).name == back.pick(179.5).name == "back"
    assert back.gaps() == [] and back.overlaps() == []
    narrow = FallLibrary("nao", back.joint_names, (LibraryFall("front", -10, 10, back.falls[0].sequence),
                                                    LibraryFall("left", 80, 100, back.falls[1].sequence)))
    assert narrow.pick(30.0).name == "front" and narrow.pick(60.0).name == "left"
    with pytest.warns(RetargetWarning, match="no fall covers"):
        library_from_dict(library_to_dict(narrow))


@pytest.mark.parametrize("edit, says", [
    (lambda d: d.update(format="retarget-library/9"), "format"),
    (lambda d: d.pop("falls"), "falls"),
    (lambda d: d.update(falls=[]), "falls"),
    (lambda d: d["detector"].update(latency="0.02"), "detector.latency"),
    (lambda d: d["detector"].pop("rate"), "detector"),
    (lambda d: d["falls"][1].update(from_deg=float("nan")), "falls[1].from_deg"),
    (lambda d: d["falls"][2]["sequence"].update(robot="h1"), "falls[2]"),
    (lambda d: d["falls"][0]["sequence"]["targets"][1].pop(), "targets[1]"),
    (lambda d: d.update(control_period_s=0), "control_period_s"),
])
def test_a_bad_library_file_is_refused_naming_the_place(nao_library, tmp_path, edit, says):
    d = json.loads(json.dumps(library_to_dict(nao_library)))
    edit(d)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(RetargetError) as exc:
        load_library(path)
    assert says in exc.value.render() and str(path) in exc.value.render()


def test_the_runtime_imports_numpy_only():
    """The runtime needs no simulator, IK, robot model, SciPy or OpenCV."""
    code = ("import sys, retarget.library.runtime; print(sorted(m for m in ('mujoco', 'pinocchio', 'placo', 'pink', "
            "'coal', 'scipy', 'cv2', 'matplotlib', 'retarget.sim', 'retarget.robots') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_runtime_detects_picks_and_plays_the_sequence_open_loop(nao_library):
    """Upright: no command. Leaning left past the detector: it picks the left fall and, from the latency on, returns
    the sequence's targets and stiffness at the time since the start, whatever the IMU says after the pick, and
    holds the last keyframe after the end."""
    lib = nao_library
    rt = FallRuntime(lib)
    for k in range(20):
        assert rt.step(0.01 * k, [1.0, 0, 0, 0], [0.0, 0.0, 0.0]) is None
    assert rt.step(0.2, _lean(95.0, 25.0, heading=40.0), [0.5, 0, 0]) is None  # detected; latency not over
    assert rt.fall.name == "left" and rt.direction_deg == pytest.approx(95.0)
    assert rt.start == pytest.approx(0.2 + lib.detector.latency)
    seq = next(f for f in lib.falls if f.name == "left").sequence
    for u in (0.0, 0.013, 0.4, 1.7, seq.duration, seq.duration + 1.0):
        cmd = rt.step(rt.start + u, _lean(-90.0, 60.0), [9.0, 9.0, 9.0])  # the IMU after the pick changes nothing
        assert cmd.fall == "left"
        np.testing.assert_allclose(cmd.targets, seq.sample([u])[0], atol=1e-12)
        np.testing.assert_allclose(cmd.stiffness, seq.stiffness.per_joint(lib.joint_names, seq.times, [u])[0],
                                   atol=1e-12)


def test_the_closed_loop_at_the_simulation_rate_is_the_open_loop_playback(nao, nao_library):
    """Fed at every simulation step with the scenario's own detector, the runtime in the loop gives the same fall
    as playing its picked sequence open-loop (`simulate`, Python engine); at 100 Hz it picks the same fall."""
    scen = scenario("push-front", angle_deg=90.0, after=1.0)
    fine = FallLibrary(nao_library.robot, nao_library.joint_names, nao_library.falls, Detector(), scen.timestep)
    result, rt = simulate_library(nao, scen, fine)
    assert rt.fall.name == "left"
    ref = simulate(nao, scen, rt.fall.sequence, engine="python")
    assert result.start_time == pytest.approx(ref.start_time)
    np.testing.assert_allclose(result.qpos, ref.qpos, atol=1e-9)
    coarse, rt100 = simulate_library(nao, scen, nao_library)
    assert rt100.fall.name == "left" and coarse.status == "ok"
    assert coarse.trigger_time == pytest.approx(round(coarse.trigger_time / 0.01) * 0.01)  # on a control step


def test_a_scenario_s_control_period_plays_as_the_runtime_does(nao, nao_library):
    """A scenario with the library's control period (detector and targets at 100 Hz, held in between) gives exactly
    the fall the runtime in the loop gives, in both simulation paths."""
    from dataclasses import replace

    scen = scenario("push-front", angle_deg=180.0, after=1.0, control_period=nao_library.control_period_s)
    result, rt = simulate_library(nao, scen, nao_library)
    for engine in ("python", "rollout"):
        ref = simulate(nao, scen, rt.fall.sequence, engine=engine)
        assert ref.trigger_time == pytest.approx(rt.detected_at)
        np.testing.assert_allclose(ref.qpos, result.qpos, atol=1e-9)
    ideal = simulate(nao, replace(scen, control_period=None), rt.fall.sequence)
    assert ideal.trigger_time < rt.detected_at  # the detector at every step fires earlier
    with pytest.raises(RetargetError, match="control period"):
        scenario("push-front", control_period=1e-5)


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_the_evaluation_pushes_every_direction_and_compares(nao, nao_library, tmp_path):
    """Four directions: the library picks each direction's fall, its ratios to no reaction are the f* ratios, the
    best single fall is the one with the highest median ratio, and the files are written."""
    ev = evaluate_library(nao, nao_library, directions=4, strengths=(1.0,), floors=("hard",),
                          base=scenario("push-front", after=1.5))
    assert [c.picked for c in ev.cases] == ["front", "left", "back", "right"]
    for c in ev.cases:
        assert c.f_library > 0 and c.f_none > 0 and c.ratio(c.f_library) == pytest.approx(c.f_none / c.f_library)
    medians = ev.summary["single_medians"]
    assert ev.best_single == max(medians, key=medians.get)
    lib_ratios = [c.ratio(c.f_library) for c in ev.cases]
    assert ev.summary["library"]["min"] == pytest.approx(min(lib_ratios))
    assert ev.summary["valuable_on_floor"] == sum(1 for c in ev.cases if c.library_valuable)
    files = write_evaluation(ev, tmp_path, {"test": True})
    assert (tmp_path / "polar.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "evaluation.json").read_text())["best_single"] == ev.best_single
    assert len(files) == 3
    again, prov = load_evaluation(tmp_path / "evaluation.json")  # read back: the same cases and summary
    assert again.cases == ev.cases and prov == {"test": True}
    assert json.loads(json.dumps(again.summary)) == json.loads(json.dumps(ev.summary))
    # constraints first: each fall's violation is its score's, and the summary counts them
    front = replace(library_push(scenario("push-front", after=1.5), 0.0, 1.0, "hard"), detector=nao_library.detector,
                    control_period=nao_library.control_period_s)
    assert ev.cases[0].v_none == evaluate_named(nao, front, "hold").damage.feasibility.violation
    c = ev.summary["constraints"]
    assert c["judged"] == 4 and c["library_feasible"] == sum(x.v_library == 0.0 for x in ev.cases)
    assert c["above_no_reaction"] == sum(order_cost(x.v_library, x.f_library) < order_cost(x.v_none, x.f_none)
                                         for x in ev.cases)
    assert any(ln.startswith("constraints first, over 4 pushes") for ln in summary_lines(ev))
    # an evaluation written before the violations were kept still loads, and says nothing of them
    old = json.loads((tmp_path / "evaluation.json").read_text())
    for case in old["cases"]:
        for k in ("v_library", "v_none", "v_single"):
            del case[k]
    (tmp_path / "evaluation.json").write_text(json.dumps(old))
    before, _ = load_evaluation(tmp_path / "evaluation.json")
    assert before.summary["constraints"]["judged"] == 0
    assert not any(ln.startswith("constraints first") for ln in summary_lines(before))


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_workers_share_the_pushes_and_give_the_same_numbers(nao, nao_library):
    base = scenario("push-front", after=1.0)
    one = evaluate_library(nao, nao_library, directions=2, strengths=(1.0,), floors=("hard",), base=base)
    two = evaluate_library(nao, nao_library, directions=2, strengths=(1.0,), floors=("hard",), base=base, workers=2)
    assert one.cases == two.cases and one.summary == two.summary


class _Fake:
    """A stand-in for NAOqi's ALProxy: records every call; `post` records asynchronous calls."""

    def __init__(self, calls, name, replies=None):
        self._calls, self._name, self._replies = calls, name, replies or {}
        self.post = self

    def __getattr__(self, method):
        def call(*args):
            self._calls.append((self._name, method, args))
            reply = self._replies.get(method)
            return reply(*args) if callable(reply) else reply
        return call


def test_the_naoqi_module_plays_the_library_s_timelines(nao_library, tmp_path):
    """The generated module, run against fake ALMemory and ALMotion proxies fed a fall to the right: it disables
    the fall manager, plays the right fall's stiffness and angle timelines exactly as the library's, and restores
    the fall manager."""
    path = tmp_path / "fall_library.py"
    path.write_text(naoqi_module(nao_library, path.name))
    namespace: dict = {"__name__": "fall_library"}
    exec(compile(path.read_text(), str(path), "exec"), namespace)
    assert namespace["LIBRARY"] == naoqi_library(nao_library)
    samples = iter([[0.0, 0.0, 0.3, 0, 0, 0]] * 5 + [[0.1, 0.0, 0.3, 0.5, 0, 0], [0.3, 0.05, 0.3, 2.5, 0, 0]])
    calls: list = []
    memory = _Fake(calls, "ALMemory", {"getListData": lambda keys: next(samples)})
    motion = _Fake(calls, "ALMotion", {"getFallManagerEnabled": True,
                                        "getBodyNames": lambda chain: [*nao_library.joint_names, "LHand", "RHand"]})
    clock = iter(range(1000))
    assert namespace["run"](memory, motion, clock=lambda: next(clock), sleep=lambda s: None) == "right"
    seq = next(f for f in nao_library.falls if f.name == "right").sequence
    expected = to_naoqi(seq)
    motion_calls = [(m, a) for n, m, a in calls if n == "ALMotion"]
    assert motion_calls.pop(0) == ("getBodyNames", ("Body",))  # the joints checked before the fall manager is touched
    assert motion_calls[0] == ("getFallManagerEnabled", ()) and motion_calls[1] == ("setFallManagerEnabled", (False,))
    assert motion_calls[2] == ("stiffnessInterpolation", (expected["stiffness"]["names"],
                                                          expected["stiffness"]["stiffnessLists"],
                                                          expected["stiffness"]["timeLists"]))
    assert motion_calls[3] == ("angleInterpolation", (expected["names"], expected["angleLists"],
                                                      expected["timeLists"], True))
    assert motion_calls[-1] == ("setFallManagerEnabled", (True,))
    assert all(a == (IMU_KEYS,) for n, m, a in calls if n == "ALMemory")


def test_servo_tables_hold_each_fall_and_its_range(nao, nao_library, tmp_path):
    kp = np.array([s.kp for s in nao.servos])
    files = write_servo_tables(nao_library, kp, kp * 0.1, tmp_path, 0.01)
    ranges = json.loads((tmp_path / "ranges.json").read_text())
    assert [f["name"] for f in ranges["falls"]] == [f.name for f in nao_library.falls] and len(files) == 5
    rows = (tmp_path / "front.csv").read_text().splitlines()
    seq = nao_library.falls[0].sequence
    assert len(rows) - 1 == len(np.arange(0.0, seq.times[-1] + 1e-12, 0.01))
    first = rows[1].split(",")
    assert float(first[1]) == pytest.approx(seq.targets[0, 0], abs=1e-5)


def test_the_cli_builds_shows_exports_and_evaluates(tmp_path):
    runner = CliRunner()
    lib = tmp_path / "nao.json"
    args = ["library", "build", "--robot", "nao", "-o", str(lib)]
    for d in DIRECTIONS:
        args += ["--design", f"{d}={CASE_STUDY / 'nao' / d / 'search'}"]
    res = runner.invoke(cli, args)
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, ["library", "show", str(lib)])
    assert res.exit_code == 0 and "back" in res.output and "135 .. -135" in res.output
    res = runner.invoke(cli, ["library", "export", str(lib), "--naoqi", str(tmp_path / "nao_falls.py"),
                              "--table", str(tmp_path / "tables")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "nao_falls.py").is_file() and (tmp_path / "tables" / "left.csv").is_file()
    res = runner.invoke(cli, ["library", "evaluate", str(lib), "--directions", "2", "--strengths", "1",
                              "--floors", "hard", "-o", str(tmp_path / "ev")])
    assert res.exit_code == 0, res.output
    assert "worst direction" in res.output and (tmp_path / "ev" / "polar.png").is_file()


def test_a_library_missing_directions_warns_and_still_picks(nao, tmp_path):
    """Two designs only: the library warns about the uncovered directions, and every direction still gets a fall."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lib = build_library("nao", nao.joint_names, {d: CASE_STUDY / "nao" / d / "search" for d in ("front", "back")})
    assert any("no fall covers" in str(w.message) for w in caught)
    assert lib.pick(90.0).name in ("front", "back") and lib.pick(60.0).name == "front"


def test_a_sequence_without_stiffness_plays_at_full_stiffness(nao, nao_library):
    seq = nao_library.falls[0].sequence
    plain = FallSequence("nao", seq.joint_names, seq.times, seq.targets)
    lib = FallLibrary("nao", nao.joint_names, (LibraryFall("all", -180, 180, plain),))
    rt = FallRuntime(lib)
    rt.step(0.0, _lean(10.0, 40.0), [0, 0, 0])
    cmd = rt.step(1.0, [1, 0, 0, 0], [0, 0, 0])
    assert (cmd.stiffness == 1.0).all()
    assert isinstance(nao_library.falls[0].sequence.stiffness, Stiffness)


def test_the_designer_opens_a_library_switches_falls_and_replaces_one(nao, nao_library, tmp_path):
    """Through the designer's API: the library's falls are listed, opening one loads its keyframes and its push,
    an edited design replaces that fall in the file (the others untouched), and a fall it lacks is refused."""
    from designer_fixtures import call, running

    from retarget.designer import session as designer

    path = save_library(nao_library, tmp_path / "lib.json")
    session = designer.new_session(nao, nao_library.falls[0].sequence, scenario("push-front"), tmp_path / "out")
    designer.open_library(session, path)
    with running(session) as base:
        status, lib = call(base, "GET", "/api/library")
        assert status == 200 and [f["name"] for f in lib["falls"]] == ["front", "left", "back", "right"]
        assert lib["current"] == "front"
        status, d = call(base, "POST", "/api/library/open", {"name": "back"})
        left_before = load_library(path).falls[1].sequence
        back = load_library(path).falls[2].sequence
        assert status == 200 and d["scenario"]["name"] == "push-back"
        np.testing.assert_allclose(d["targets"], back.targets, atol=1e-9)
        d["targets"][-1][nao.index("LKneePitch")] = 1.2
        assert call(base, "PUT", "/api/design", {"times": d["times"], "targets": d["targets"]})[0] == 200
        status, r = call(base, "POST", "/api/library/replace", {})
        assert status == 200 and r["path"] == str(path.resolve())
        status, err = call(base, "POST", "/api/library/open", {"name": "up"})
        assert status == 400 and "front, left, back, right" in err["error"]
    after = load_library(path)
    assert after.falls[2].sequence.targets[-1][nao.index("LKneePitch")] == pytest.approx(1.2)
    assert after.falls[2].source["edited_with"] == "retarget design"
    np.testing.assert_array_equal(after.falls[1].sequence.targets, left_before.targets)


def test_retarget_design_opens_a_library_file(tmp_path, nao_library, monkeypatch):
    """`retarget design LIBRARY.json --fall left` opens that fall before serving; an unknown fall is refused."""
    path = save_library(nao_library, tmp_path / "lib.json")
    served = {}

    def fake_server(session, port):
        served["fall"] = session.library_fall

        class Stop:
            url = "http://127.0.0.1:0/"

            def serve_forever(self):
                raise KeyboardInterrupt

            def server_close(self):
                pass
        return Stop()

    monkeypatch.setattr("retarget.designer.webapp.make_server", fake_server)
    res = CliRunner().invoke(cli, ["design", str(path), "--fall", "left", "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert served["fall"] == "left" and "designing left" in res.output
    res = CliRunner().invoke(cli, ["design", str(path), "--fall", "up", "-o", str(tmp_path / "out")])
    assert res.exit_code == 2 and "no fall 'up'" in res.output


def test_a_blending_library_interpolates_between_the_falls_around_the_direction(nao_library, tmp_path):
    """Between two range middles the weight grows linearly with the angle; the runtime's command is that mix of
    the two falls at the same time since the start; the NAOqi export, which plays one fall, refuses it."""
    from dataclasses import replace

    lib = replace(nao_library, blend=True)
    assert [(a.name, b.name, round(w, 6)) for a, b, w in map(lib.neighbours, (0.0, 30.0, 135.0, -30.0))] == \
        [("front", "left", 0.0), ("front", "left", 0.333333), ("left", "back", 0.5), ("right", "front", 0.666667)]
    rt = FallRuntime(lib)
    rt.step(0.0, _lean(30.0, 25.0), [0, 0, 0])
    fall = {f.name: f.sequence for f in lib.falls}
    u = 0.37
    cmd = rt.step(rt.start + u, [1, 0, 0, 0], [0, 0, 0])
    w = 1 / 3
    np.testing.assert_allclose(cmd.targets, (1 - w) * fall["front"].sample([u])[0] + w * fall["left"].sample([u])[0],
                               atol=1e-9)
    assert cmd.fall == "front"
    path = save_library(lib, tmp_path / "blend.json")
    assert load_library(path).blend
    res = CliRunner().invoke(cli, ["library", "export", str(path), "--naoqi", str(tmp_path / "m.py")])
    assert res.exit_code == 2 and "interpolates" in res.output and not (tmp_path / "m.py").exists()


@pytest.mark.slow
def test_build_designs_the_missing_direction(tmp_path):
    """`library build --design-missing` runs the optimizer for the direction not given and puts its design in (a
    budget of the eight strategy starts and one candidate for each of the two refined)."""
    args = ["library", "build", "--robot", "nao", "--design-missing", "--budget", "10", "-o", str(tmp_path / "l.json")]
    for d in ("front", "back", "left"):
        args += ["--design", f"{d}={CASE_STUDY / 'nao' / d / 'search'}"]
    res = CliRunner().invoke(cli, args)
    assert res.exit_code == 0, res.output
    lib = load_library(tmp_path / "l.json")
    right = next(f for f in lib.falls if f.name == "right")
    assert right.source["file"] == str(tmp_path / "l" / "design-right" / "best.json")
    assert right.source["scenario"] == "push-right" and "spreads" in right.source


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_an_interrupted_evaluation_resumes_from_its_journal(nao, nao_library, tmp_path):
    """Every finished push is in the journal at once; run again after an interruption (here: the journal cut in its
    last line) it simulates only the pushes missing and gives the same numbers; other settings start again."""
    base = scenario("push-front", after=1.0)
    journal = tmp_path / "pushes.jsonl"
    full = evaluate_library(nao, nao_library, directions=3, strengths=(1.0,), floors=("hard",), base=base,
                            journal=journal)
    lines = journal.read_text().splitlines()
    assert len(lines) == 4  # the fingerprint and three pushes
    journal.write_text("\n".join(lines[:2]) + "\n" + lines[2][:25])  # one push kept, the next cut mid-line
    ran = []
    with pytest.warns(RetargetWarning, match="cut or damaged"):
        again = evaluate_library(nao, nao_library, directions=3, strengths=(1.0,), floors=("hard",), base=base,
                                 journal=journal, progress=lambda done, n: ran.append(done))
    assert ran == [1, 2, 3] and again.cases == full.cases
    assert len(journal.read_text().splitlines()) == 4
    with pytest.warns(RetargetWarning, match="another library or other settings"):
        other = evaluate_library(nao, nao_library, directions=1, strengths=(1.0,), floors=("hard",),
                                 base=scenario("push-front", after=0.8), journal=journal)
    assert len(other.cases) == 1 and len(journal.read_text().splitlines()) == 2
