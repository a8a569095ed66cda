"""The fall designer's server and actions, through its HTTP API (the browser tests drive the page itself)."""

from __future__ import annotations

import json
import time

import numpy as np
from click.testing import CliRunner
from conftest import tiny_meta, write_robot
from designer_fixtures import call, cmu_nao_sequence, nao_session, running

from retarget.cli import cli
from retarget.design import session as designer
from retarget.retargeting.sequence import load_sequence, sequence_from_dict, sequence_to_dict
from retarget.robots.model import load_robot
from retarget.sim.scenarios import scenario


def _score_cli(path, tmp_path, name="push-back") -> dict:
    res = CliRunner().invoke(cli, ["score", str(path), "--scenario", name, "-o", str(tmp_path / "score")])
    assert res.exit_code == 0, res.output
    falls = json.loads((tmp_path / "score" / "damage.json").read_text())["falls"]
    return {f["label"]: f["damage"] for f in falls}


def assert_same_damage(page: dict, cli_damage: dict) -> None:
    """The page's numbers are exactly the CLI's (same floats, not merely close)."""
    assert page["status"] == cli_damage["status"] == "ok"
    assert page["objective"] == cli_damage["objective"]
    assert page["impact_speed"] == cli_damage["impact_speed"]
    assert page["first_contact"] == cli_damage["first_contact"]
    assert page["violations"] == cli_damage["violations"]
    assert [(i["time"], i["link"], i["speed"]) for i in page["impacts"]] == \
        [(i["time"], i["link"], i["speed"]) for i in cli_damage["impacts"]]
    for j in page["joints"]:
        assert j["impulses"] == cli_damage["impulses"][j["name"]], j["name"]


def test_edited_design_runs_and_scores_like_retarget_score(tmp_path):
    s = nao_session(tmp_path / "design")
    with running(s) as base:
        st, d = call(base, "GET", "/api/design")
        assert st == 200 and len(d["times"]) >= 3 and d["times"][0] == 0.0
        targets = np.array(d["targets"])
        j = load_robot("nao").index("LKneePitch")
        targets[2, j] = 1.2  # fold the left knee at the third keyframe
        st, d2 = call(base, "PUT", "/api/design", {"times": d["times"], "targets": targets.tolist()})
        assert st == 200 and d2["targets"][2][j] == 1.2
        st, r1 = call(base, "POST", "/api/run", {})
        assert st == 200 and r1["message"] is None and r1["previous"] is None
        dmg = r1["damage"]
        assert dmg["status"] == "ok" and dmg["objective"] > 0 and len(dmg["joints"]) == 24
        assert set(dmg["worst_joints"]) <= {x["name"] for x in dmg["joints"]} and len(dmg["worst_joints"]) == 3
        # playback: times increasing, one pose (12 numbers) per robot shape, starting standing
        pb = r1["playback"]
        assert np.all(np.diff(pb["times"]) > 0) and len(pb["times"]) > 100
        assert np.array(pb["poses"]).shape[1:] == (len(call(base, "GET", "/api/robot")[1]["geoms"]), 12)
        st, saved = call(base, "POST", "/api/save", {"name": "edited.json"})
        assert st == 200
        # a second run: the previous run's numbers come back beside the new ones
        st, r2 = call(base, "POST", "/api/run", {})
        assert r2["previous"]["objective"] == dmg["objective"] and r2["damage"]["objective"] == dmg["objective"]
    seq = load_sequence(saved["path"])
    assert seq.targets[2, j] == 1.2 and seq.keyframes == tuple(range(len(seq.times)))
    cli_damage = _score_cli(saved["path"], tmp_path)
    assert_same_damage(dmg, cli_damage["sequence"])
    assert r1["baseline"]["objective"] == cli_damage["no reaction"]["objective"]


def test_bad_input_gets_a_message_and_the_server_keeps_running(tmp_path):
    s = nao_session(tmp_path / "design")
    with running(s) as base:
        _, d = call(base, "GET", "/api/design")
        bad = np.array(d["targets"])
        bad[1, 1] = 3.0  # HeadPitch far past its range
        st, e = call(base, "PUT", "/api/design", {"times": d["times"], "targets": bad.tolist()})
        assert st == 400 and "HeadPitch" in e["error"] and "outside its range" in e["error"]
        assert "keyframe 2" in e["error"]
        times = list(d["times"])
        times[2] = times[1]
        st, e = call(base, "PUT", "/api/design", {"times": times, "targets": d["targets"]})
        assert st == 400 and "keyframe 3" in e["error"] and "not after" in e["error"]
        st, e = call(base, "PUT", "/api/design", {"times": d["times"][:1], "targets": d["targets"][:1]})
        assert st == 400 and "at least 2 keyframes" in e["error"]
        for name in ("../escape.json", "/tmp/x.json", "x.txt", ""):
            st, e = call(base, "POST", "/api/save", {"name": name})
            assert st == 400, name
        st, e = call(base, "PUT", "/api/scenario", {"name": "push-up"})
        assert st == 400 and "unknown scenario" in e["error"]
        st, e = call(base, "PUT", "/api/scenario", {"name": "push-back", "push_speed": -1})
        assert st == 400 and "push speed" in e["error"]
        st, e = call(base, "POST", "/api/load", {"name": "fall.txt", "text": "hello"})
        assert st == 400 and "cannot start from" in e["error"]
        st, e = call(base, "POST", "/api/load", {"name": "broken.bvh", "text": "HIERARCHY\nROOT Hips\n{"})
        assert st == 400 and "broken.bvh" in e["error"]
        st, e = call(base, "POST", "/api/nothing", {})
        assert st == 404
        # nothing of that changed the design, and the server still answers
        st, d_after = call(base, "GET", "/api/design")
        assert st == 200 and d_after["targets"] == d["targets"] and d_after["times"] == d["times"]


def test_a_diverging_simulation_is_reported_on_the_page_not_scored(tmp_path):
    meta = tiny_meta()
    meta["servo"]["default"].update(kp=1e12, kv=0.0, armature=0.0, damping=0.0)
    robot = load_robot(write_robot(tmp_path / "stiff", meta))
    seq = designer.FallSequence(robot.name, robot.joint_names, np.array([0.0, 0.5]), np.zeros((2, robot.n)))
    s = designer.new_session(robot, seq, scenario("intentional"), tmp_path / "design")
    with running(s) as base:
        st, r = call(base, "POST", "/api/run", {})
        assert st == 200 and r["damage"]["status"] == "diverged" and r["damage"]["objective"] is None
        assert "diverged" in r["message"]
        assert call(base, "GET", "/api/design")[0] == 200


def test_start_from_an_uploaded_bvh_or_sequence_and_export(tmp_path):
    from retarget.mocap.shipped import shipped_clip

    s = nao_session(tmp_path / "design")
    with running(s) as base:
        st, d = call(base, "POST", "/api/load", {"name": "cmu.bvh", "text": shipped_clip().read_text()})
        assert st == 200
        ref = designer.new_session(load_robot("nao"), cmu_nao_sequence(), scenario("push-back"), tmp_path)
        np.testing.assert_allclose(d["targets"], ref.targets, atol=1e-9)
        other = sequence_to_dict(designer.FallSequence("nao", ref.robot.joint_names, np.array([0.0, 0.4, 0.9]),
                                                       np.tile(ref.robot.standing, (3, 1)), (0, 1, 2)))
        st, d = call(base, "POST", "/api/load", {"name": "mine.json", "text": json.dumps(other)})
        assert st == 200 and d["times"] == [0.0, 0.4, 0.9]
        st, e = call(base, "POST", "/api/load", {"name": "h1.json", "text": json.dumps({**other, "robot": "h1"})})
        assert st == 400 and "robot 'h1'" in e["error"]
        for name in ("mine.csv", "mine.naoqi.json"):
            st, r = call(base, "POST", "/api/export", {"name": name})
            assert st == 200
    csv_lines = (tmp_path / "design" / "mine.csv").read_text().splitlines()
    assert csv_lines[0].startswith("time_s,HeadYaw") and len(csv_lines) == 4
    naoqi = json.loads((tmp_path / "design" / "mine.naoqi.json").read_text())
    assert "RHipYawPitch" not in naoqi["names"] and naoqi["timeLists"][0][0] > 0


def test_coupled_joint_follows_its_leader(tmp_path):
    s = nao_session(tmp_path)
    r = s.robot
    q = s.targets.copy()
    q[1, r.index("LHipYawPitch")] = -0.5
    q[1, r.index("RHipYawPitch")] = 0.3  # ignored: the right hip is driven by the left's motor
    designer.set_keyframes(s, s.times.tolist(), q.tolist())
    assert s.targets[1, r.index("RHipYawPitch")] == -0.5


def test_session_sequence_reads_back_exactly_as_its_saved_file(tmp_path):
    s = nao_session(tmp_path)
    seq = designer.current_sequence(s)
    back = load_sequence(designer.save(s, "x.json"))
    assert np.array_equal(seq.times, back.times) and np.array_equal(seq.targets, back.targets)
    assert sequence_from_dict(sequence_to_dict(back)).keyframes == back.keyframes


def test_design_handed_to_the_optimizer_comes_back_improved(tmp_path):
    s = nao_session(tmp_path / "design", "push-front")
    with running(s) as base:
        st, o = call(base, "POST", "/api/optimize", {"budget": 24})
        assert st == 200 and o["state"] == "running"
        st, e = call(base, "POST", "/api/optimize", {"budget": 24})
        assert st == 400 and "already running" in e["error"]
        deadline = time.time() + 240
        while (o := call(base, "GET", "/api/optimize")[1])["state"] == "running":
            assert time.time() < deadline
            time.sleep(0.5)
        assert o["state"] == "done", o
        assert o["evaluations"] >= 24 and o["best_cost"] <= o["seed_cost"]
        st, d = call(base, "POST", "/api/optimize/take", {})
        assert st == 200
    best = load_sequence(o["result"])
    np.testing.assert_allclose(d["targets"], best.targets, atol=1e-9)
    assert (tmp_path / "design" / "optimize" / "history.jsonl").is_file()


def test_cli_says_when_the_port_is_taken(tmp_path):
    import socket

    from retarget.retargeting.sequence import save_sequence

    path = save_sequence(cmu_nao_sequence(), tmp_path / "fall.json")
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        res = CliRunner().invoke(cli, ["design", str(path), "--port", str(port), "-o", str(tmp_path / "d")])
    assert res.exit_code == 2 and f"cannot listen on 127.0.0.1:{port}" in res.output and "Traceback" not in res.output


def test_cli_serves_the_page_and_prints_its_address(tmp_path):
    import re
    import subprocess
    import sys
    import urllib.request

    from retarget.retargeting.sequence import save_sequence

    path = save_sequence(cmu_nao_sequence(), tmp_path / "fall.json")
    proc = subprocess.Popen([sys.executable, "-m", "retarget.cli", "design", str(path), "--port", "0", "-o",
                             str(tmp_path / "d")], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/", line).group(0)
        texts = {}
        for asset in ("", "app.js", "view3d.js", "app.css"):
            with urllib.request.urlopen(url + asset, timeout=30) as res:
                assert res.status == 200
                texts[asset] = res.read().decode()
        assert "Fall designer" in texts[""]
        for asset, text in texts.items():  # works offline: nothing is fetched from elsewhere
            assert not re.search(r"https?://|(src|href)=\"//|@import", text), asset
    finally:
        proc.terminate()
        proc.wait(timeout=30)
