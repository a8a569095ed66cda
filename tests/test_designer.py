"""The fall designer's server and actions, through its HTTP API (the browser tests drive the page itself)."""

from __future__ import annotations

import json
import socket
import tempfile
import threading
import time

import numpy as np
import pytest
from click.testing import CliRunner
from conftest import tiny_meta, write_robot
from designer_fixtures import TOKENS, call, cmu_nao_sequence, nao_session, raw, running

from retarget.cli import cli
from retarget.designer import session as designer
from retarget.errors import RetargetError
from retarget.robots.model import load_robot
from retarget.sequence import keyframe_sequence, load_sequence, save_sequence, sequence_from_dict, sequence_to_dict
from retarget.sim.scenarios import scenario


def _score_json(path, tmp_path, name="push-back") -> dict:
    """`retarget score PATH --scenario NAME`'s damage.json (the fall labelled "sequence", no reaction first)."""
    res = CliRunner().invoke(cli, ["score", str(path), "--scenario", name, "-o", str(tmp_path / "score")])
    assert res.exit_code == 0, res.output
    return json.loads((tmp_path / "score" / "damage.json").read_text())


def _score_cli(path, tmp_path, name="push-back") -> dict:
    """Per fall label, its damage in `retarget score`'s damage.json."""
    return {f["label"]: f["damage"] for f in _score_json(path, tmp_path, name)["falls"]}


def assert_same_damage(page: dict, cli_damage: dict) -> None:
    """The page's numbers are exactly the CLI's (same floats, not merely close)."""
    assert page["status"] == cli_damage["status"] == "ok"
    assert page["objective_unit_free"] == cli_damage["objective_unit_free"]
    assert page["feasibility"] == cli_damage["feasibility"]
    assert page["objective"] == cli_damage["objective"]
    assert page["measures"] == [{"name": k, **v, "description": m["description"]}
                                for (k, v), m in zip(cli_damage["measures"].items(), page["measures"])]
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


def test_an_unedited_file_plays_and_scores_exactly_as_retarget_score(tmp_path):
    """The shipped clip retargeted onto the NAO and saved (103 frames, 32 keyframes): the designer started on the
    file plays the file's frames, not its keyframes re-interpolated, so its /api/run answer is `retarget score`'s
    damage.json to the last bit: f*, f, feasibility, measures, impulses, the ratios to no reaction (f*(no reaction)
    / f*, > 1: less damage) and the verdict in words. An edit plays the keyframes; undoing it plays the file again."""
    path = save_sequence(cmu_nao_sequence(), tmp_path / "fall.json")
    seq = load_sequence(path)
    s = designer.new_session(load_robot("nao"), seq, scenario("push-back"), tmp_path / "design")
    with running(s) as base:
        st, d = call(base, "GET", "/api/design")
        assert st == 200 and d["plays"]["edited"] is False
        assert d["plays"]["frames"] == len(seq.times) > d["plays"]["keyframes"] == len(d["times"]) == len(seq.keyframes)
        st, r = call(base, "POST", "/api/run", {})
        assert st == 200 and r["plays"] == d["plays"] and r["elapsed_s"] > 0
        edited = np.array(d["targets"])
        edited[2, s.robot.index("LKneePitch")] += 0.01
        assert call(base, "PUT", "/api/design", {"times": d["times"], "targets": edited.tolist()})[1]["plays"] == \
            {**d["plays"], "edited": True, "frames": len(d["times"]), "text": f"plays your {len(d['times'])} "
                                                                              "keyframes, linear between them"}
        assert call(base, "PUT", "/api/design", {"times": d["times"], "targets": d["targets"]})[1]["plays"] == \
            d["plays"], "the edit undone: the file plays again"
    cli_json = _score_json(path, tmp_path)
    cli_damage = {f["label"]: f["damage"] for f in cli_json["falls"]}
    assert_same_damage(r["damage"], cli_damage["sequence"])
    assert_same_damage(r["baseline"], cli_damage["no reaction"])
    comparison = cli_json["comparison"]  # no reaction over the sequence
    assert r["damage"]["ratio_unit_free"] == comparison["objective_unit_free"]["ratio_a_over_b"]
    assert r["damage"]["ratio"] == comparison["objective"]["ratio_a_over_b"]
    assert r["baseline"]["ratio_unit_free"] == r["baseline"]["ratio"] == 1.0
    assert r["verdict"] == cli_json["verdict"]
    assert [c["holds"] for c in r["damage"]["constraints"]] == \
        list(cli_damage["sequence"]["feasibility"]["holds"].values())
    # what the designer played before: the keyframes alone, linear between them, another fall
    keyframes_only = designer.evaluate_named(s.robot, s.scen, keyframe_sequence(seq, seq.keyframes), "keys")
    assert keyframes_only.damage.objective != r["damage"]["objective"]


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


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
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
    # the search every design runs: the strategy starts and the page's design, the best refined by CMA-ES
    search = json.loads((tmp_path / "design" / "optimize" / "search.json").read_text())
    assert designer.DESIGNER_START in search["start_costs"] and "hold" in search["start_costs"]
    assert list((tmp_path / "design" / "optimize").glob("start_*/history.jsonl"))


def test_cli_says_when_the_port_is_taken(tmp_path):
    import socket

    from retarget.sequence import save_sequence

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
    import urllib.error
    import urllib.request

    from retarget.sequence import save_sequence

    path = save_sequence(cmu_nao_sequence(), tmp_path / "fall.json")
    proc = subprocess.Popen([sys.executable, "-m", "retarget.cli", "design", str(path), "--port", "0", "-o",
                             str(tmp_path / "d")], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"http://127\.0\.0\.1:\d+/", line).group(0)
        token = re.search(r"http://127\.0\.0\.1:\d+/\?token=([A-Za-z0-9_-]{32,})[ \n]", line).group(1)
        for sent, status in ((token, 200), (None, 403), (token[::-1], 403)):
            req = urllib.request.Request(url + "api/design", headers={"X-Retarget-Token": sent} if sent else {})
            try:
                with urllib.request.urlopen(req, timeout=30) as res:
                    got = res.status
            except urllib.error.HTTPError as exc:
                got = exc.code
            assert got == status, (sent, got)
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


# ---------- the server is open to every web page the user visits: it must answer only its own page ----------

def _files(folder) -> dict:
    """Every file under `folder` with its size and modification time (empty when the folder is absent)."""
    return {str(f): (f.stat().st_size, f.stat().st_mtime_ns) for f in sorted(folder.rglob("*"))} \
        if folder.exists() else {}


def _port(base: str) -> int:
    return int(base.rsplit(":", 1)[1])


def test_requests_from_other_sites_are_refused_and_change_nothing(tmp_path):
    """A page on another site (a form or fetch posting text/plain, or DNS rebinding: its own name resolving to
    127.0.0.1) can neither write files, replace the design, nor start the optimizer."""
    out = tmp_path / "design"
    s = nao_session(out)
    with running(s) as base:
        port = _port(base)
        st, d = call(base, "POST", "/api/save", {"name": "before.json"})
        assert st == 200
        files, design = _files(out), call(base, "GET", "/api/design")[1]
        other = sequence_to_dict(designer.FallSequence("nao", s.robot.joint_names, np.array([0.0, 0.4]),
                                                       np.tile(s.robot.standing, (2, 1)), (0, 1)))
        requests = [("POST", "/api/save", {"name": "evil.json"}), ("POST", "/api/export", {"name": "evil.csv"}),
                    ("POST", "/api/load", {"name": "evil.json", "text": json.dumps(other)}),
                    ("POST", "/api/optimize", {"budget": 10}),
                    ("PUT", "/api/design", {"times": other["times"], "targets": other["targets"]}),
                    ("PUT", "/api/scenario", {"name": "push-front"}), ("POST", "/api/run", {})]
        refusals = [  # (headers, status, what the message says)
            ({"Origin": "https://evil.example"}, 403, "origin"),
            ({"Origin": "null"}, 403, "origin"),
            ({"Origin": f"http://127.0.0.1:{port + 1}"}, 403, "origin"),
            ({"Origin": f"http://evil.example:{port}"}, 403, "origin"),
            ({"Host": f"evil.example:{port}"}, 403, "host"),
            ({"Host": f"127.0.0.1.evil.example:{port}"}, 403, "host"),
            ({"Host": f"127.0.0.1:{port + 1}"}, 403, "host"),
            ({"Host": None}, 403, "host"),
            ({"X-Retarget-Token": None}, 403, "token"),
            ({"X-Retarget-Token": ""}, 403, "token"),
            ({"X-Retarget-Token": TOKENS[base][:-1]}, 403, "token"),
            ({"Content-Type": "text/plain"}, 415, "application/json"),
            ({"Content-Type": "application/x-www-form-urlencoded"}, 415, "application/json"),
            ({"Content-Type": None}, 415, "application/json"),
            # what a page on another site can actually send: a simple cross-origin request, no token
            ({"Origin": "https://evil.example", "Content-Type": "text/plain", "X-Retarget-Token": None}, 403, ""),
        ]
        for method, path, body in requests:
            for headers, status, says in refusals:
                st, e = raw(base, method, path, json.dumps(body).encode(), headers)
                assert st == status, (method, path, headers, st, e)
                assert isinstance(e, dict) and says in e["error"].lower(), (method, path, headers, e)
        assert _files(out) == files, "nothing written"
        assert call(base, "GET", "/api/design")[1] == design, "the design is unchanged"
        assert call(base, "GET", "/api/optimize")[1]["state"] == "idle", "no optimizer started"
        # the page's own requests still work: without Origin (a script), with the page's Origin, as localhost
        for headers in ({}, {"Origin": f"http://127.0.0.1:{port}"}, {"Origin": f"http://localhost:{port}"},
                        {"Host": f"localhost:{port}"}, {"Host": f"LOCALHOST:{port}"}, {"Host": f"[::1]:{port}"},
                        {"Content-Type": "application/json; charset=utf-8"}):
            st, r = raw(base, "POST", "/api/save", b'{"name": "after.json"}', headers)
            assert st == 200, (headers, r)


def test_reading_the_design_needs_the_right_host_and_the_token(tmp_path):
    s = nao_session(tmp_path / "design")
    with running(s) as base:
        port = _port(base)
        for path in ("/api/design", "/api/robot", "/api/optimize"):
            for headers in ({"Host": f"evil.example:{port}"}, {"X-Retarget-Token": None},
                            {"X-Retarget-Token": "x" * len(TOKENS[base])}, {"Origin": "https://evil.example"}):
                st, e = raw(base, "GET", path, headers=headers)
                assert st == 403 and set(e) == {"error"}, (path, headers, e)
            assert raw(base, "GET", path)[0] == 200
        # the page itself (no secret in it) is served without the token, but only under the server's own name
        st, page = raw(base, "GET", "/", headers={"X-Retarget-Token": None})
        assert st == 200 and b"Fall designer" in page
        assert raw(base, "GET", f"/?token={TOKENS[base]}", headers={"X-Retarget-Token": None})[0] == 200
        st, e = raw(base, "GET", "/app.js", headers={"Host": f"evil.example:{port}", "X-Retarget-Token": None})
        assert st == 403 and "host" in e["error"].lower()


def test_the_token_is_new_for_each_server_and_long(tmp_path):
    from retarget.designer.webapp import make_server

    s = nao_session(tmp_path)
    servers = [make_server(s, 0) for _ in range(2)]
    try:
        a, b = (x.token for x in servers)
        assert a != b and len(a) >= 32
        port = servers[0].server_address[1]
        assert servers[0].url == f"http://127.0.0.1:{port}/?token={a}"
    finally:
        for x in servers:
            x.server_close()


BAD_VALUES = [  # (method, path, JSON body as text, the field the message names)
    ("PUT", "/api/scenario", '{"name": "push-back", "push_speed": "fast"}', "push_speed"),
    ("PUT", "/api/scenario", '{"name": "push-back", "push_speed": 1e999}', "push_speed"),
    ("PUT", "/api/scenario", '{"name": "push-back", "push_speed": true}', "push_speed"),
    ("PUT", "/api/scenario", '{"name": "push-back", "friction": [1]}', "friction"),
    ("PUT", "/api/scenario", '{"name": null}', "name"),
    ("PUT", "/api/scenario", '{"name": "push-back\\u0000"}', "name"),
    ("POST", "/api/optimize", '{"budget": null}', "budget"),
    ("POST", "/api/optimize", '{"budget": "300"}', "budget"),
    ("POST", "/api/optimize", '{"budget": 12.7}', "budget"),
    ("POST", "/api/optimize", '{"budget": true}', "budget"),
    ("POST", "/api/optimize", '{"budget": 0}', "budget"),
    ("POST", "/api/optimize", '{"budget": -5}', "budget"),
    ("POST", "/api/optimize", '{"budget": 1000000000000}', "budget"),
    ("POST", "/api/save", '{"name": "a\\u0000b.json"}', "name"),
    ("POST", "/api/save", '{"name": "a\\ud800b.json"}', "name"),
    ("POST", "/api/save", '{"name": 5}', "name"),
    ("POST", "/api/save", '{"name": "' + "x" * 300 + '.json"}', "name"),
    ("POST", "/api/export", '{"name": "a\\u0000.csv"}', "name"),
    ("POST", "/api/load", '{"name": "a\\u0000.json", "text": "{}"}', "name"),
    ("POST", "/api/load", '{"name": "a.json", "text": "x\\udc80"}', "text"),
    ("POST", "/api/load", '{"name": "a.json", "text": 5}', "text"),
    ("POST", "/api/load", '{"name": "a.json", "text": "' + "[" * 100_000 + '"}', "a.json"),
    ("POST", "/api/posture", '{"q": [' + ", ".join(["true"] * 24) + ']}', "q"),
    ("POST", "/api/posture", '{"q": [1e999' + ", 0" * 23 + ']}', "q"),
    ("PUT", "/api/design", '{"times": "ab", "targets": [[0]]}', "times"),
    ("PUT", "/api/design", '{"times": [0, 0.5], "targets": null}', "targets"),
    ("PUT", "/api/design", '{"times": [0, "0.5"], "targets": [[0], [0]]}', "times"),
    ("PUT", "/api/design", '{"times": [0, 0.5], "targets": [[0], "x"]}', "targets"),
    ("PUT", "/api/design", '{"times": [0, 0.5], "targets": [[[[[[[[[[0]]]]]]]]]]}', "nested 11 levels"),
]

BAD_BODIES = [  # (body, headers, what the message names)
    (b'{"name": "x.json"}', {"Content-Length": "abc"}, "content-length"),
    (b'{"name": "x.json"}', {"Content-Length": "-5"}, "content-length"),
    (b'{"name": "x.json"}', {"Content-Length": "1e3"}, "content-length"),
    (b'{"name": "x.json"}', {"Content-Length": "+18"}, "content-length"),
    (b'{"name": "x.json"}', {"Content-Length": "1_8"}, "content-length"),
    (b"[1, 2]", {}, "json object"),
    (b"null", {}, "json object"),
    (b'"x.json"', {}, "json object"),
    (b"[" * 100_000 + b"]" * 100_000, {}, "nested"),
    (b'{"name": ' + b"[" * 100_000 + b"]" * 100_000 + b"}", {}, "nested"),
    (b'{"name": [[[[[[[[[[[[[[[[[[[["x.json"]]]]]]]]]]]]]]]]]]]]}', {}, "nested 21 levels"),
    (b'{"name": "x.json", "budget": NaN}', {}, "nan"),
    (b'{"name": "x.json", "budget": 1' + b"0" * 5000 + b"}", {}, "json"),
    (b'{"name": "\xff.json"}', {}, "utf-8"),
    (b'{"name": "x.json"', {}, "json"),
]


def test_bad_values_get_400_naming_the_field_and_change_nothing(tmp_path):
    out = tmp_path / "design"
    s = nao_session(out)
    with running(s) as base:
        files, design = _files(out), call(base, "GET", "/api/design")[1]
        for method, path, text, field in BAD_VALUES:
            st, e = raw(base, method, path, text.encode())
            assert st == 400 and isinstance(e, dict), (path, text[:80], st, e)
            assert field in e["error"] and "internal error" not in e["error"], (path, text[:80], e)
        for body, headers, says in BAD_BODIES:
            st, e = raw(base, "POST", "/api/save", body, headers)
            assert st == 400 and isinstance(e, dict), (body[:60], headers, st, e)
            assert says in e["error"].lower() and "internal error" not in e["error"], (body[:60], headers, e)
        assert _files(out) == files and call(base, "GET", "/api/design")[1] == design
        assert call(base, "GET", "/api/optimize")[1]["state"] == "idle"
        # a missing budget is the default one, missing push speed and friction the scenario's own
        st, d = call(base, "PUT", "/api/scenario", {"name": "push-front", "push_speed": None, "friction": None})
        assert st == 200 and d["scenario"]["name"] == "push-front"


def test_error_messages_do_not_show_the_servers_temporary_paths(tmp_path, monkeypatch):
    s = nao_session(tmp_path / "design")
    tmp = tempfile.gettempdir()
    ok = sequence_to_dict(designer.FallSequence("h1", load_robot("nao").joint_names, np.array([0.0, 0.4]),
                                                np.zeros((2, 24)), (0, 1)))
    with running(s) as base:
        for name, text, says in [("bad.json", "{not json", "invalid JSON"), ("empty.json", "{}", "format"),
                                 ("sub/dir/h1.json", json.dumps(ok), "robot 'h1'"),
                                 ("broken.bvh", "HIERARCHY\nROOT Hips\n{", "MOTION"),
                                 ("deep.json", "[" * 100_000, "deep.json")]:
            st, e = call(base, "POST", "/api/load", {"name": name, "text": text})
            assert st == 400 and says in e["error"], (name, e)
            assert tmp not in e["error"] and "tmp" not in e["error"], (name, e)
            assert e["error"].startswith(name.rsplit("/", 1)[-1] + ":"), (name, e)

        def broken(_):
            raise OSError(2, "No such file or directory", f"{tmp}/tmpabcdefgh/secret.json")

        monkeypatch.setattr(designer, "run", broken)
        st, e = call(base, "POST", "/api/run", {})
        assert st == 500 and "internal error" in e["error"] and tmp not in e["error"] and "secret" not in e["error"]
        assert call(base, "GET", "/api/design")[0] == 200


def _stall(port: int, token: str, partial: bytes) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", port), timeout=30)
    sock.sendall(partial.replace(b"PORT", str(port).encode()).replace(b"TOKEN", token.encode()))
    return sock


def test_stalled_requests_are_closed_within_the_timeout(tmp_path):
    from retarget.designer.webapp import make_server

    default = make_server(nao_session(tmp_path), 0)
    try:
        assert 0 < default.RequestHandlerClass.timeout <= 10, "a stalled socket is closed after a few seconds"
    finally:
        default.server_close()
    out = tmp_path / "design"
    s = nao_session(out)
    timeout = 1.0
    head = (b"POST /api/save HTTP/1.1\r\nHost: 127.0.0.1:PORT\r\nContent-Type: application/json\r\n"
            b"X-Retarget-Token: TOKEN\r\nContent-Length: 100\r\n\r\n")
    partials = [head + b'{"name": "stalled', head + b'{"na', head, b"POST /api/save HTTP/1.1\r\nHost: 127.",
                b"GET /api/design HTTP/1.1\r\n", b""]  # the last: a connection that sends nothing at all
    with running(s, timeout=timeout) as base:
        port = _port(base)
        assert call(base, "GET", "/api/design")[0] == 200
        time.sleep(0.2)
        before = threading.active_count()
        t0 = time.monotonic()
        socks = [_stall(port, TOKENS[base], p) for p in partials]
        try:
            deadline = time.monotonic() + 5
            while threading.active_count() < before + len(socks):  # the server holds a thread for each ...
                assert time.monotonic() < deadline, threading.active_count()
                time.sleep(0.01)
            answers = []
            for sock in socks:  # ... until it closes the socket (EOF here), well within the timeout
                data = b""
                while chunk := sock.recv(65536):
                    data += chunk
                answers.append(data)
            elapsed = time.monotonic() - t0
        finally:
            for sock in socks:
                sock.close()
        assert timeout * 0.9 <= elapsed < timeout + 3, elapsed
        for data in answers[:3]:  # a body that stopped coming: 408 and a short JSON message
            assert data.startswith(b"HTTP/1.0 408") and b'"error"' in data, data
        deadline = time.monotonic() + 5
        while threading.active_count() > before:  # and the threads end
            assert time.monotonic() < deadline, (threading.active_count(), before)
            time.sleep(0.01)
        assert not out.exists() or not list(out.iterdir()), "nothing written"
        assert call(base, "GET", "/api/design")[0] == 200, "the server still answers"


def _answer(base: str, method: str, path: str, headers: dict | None = None, body: bytes = b"") -> tuple[int, dict]:
    """(status, headers) of one request with the page's headers and token (`headers` added; None leaves one out)."""
    import http.client

    sent = {"Content-Type": "application/json", "Content-Length": str(len(body)), "X-Retarget-Token": TOKENS[base],
            **(headers or {})}
    conn = http.client.HTTPConnection("127.0.0.1", _port(base), timeout=30)
    try:
        conn.putrequest(method, path, skip_accept_encoding=True)
        for k, v in sent.items():
            if v is not None:
                conn.putheader(k, v)
        conn.endheaders(body or None)
        res = conn.getresponse()
        res.read()
        return res.status, {k.lower(): v for k, v in res.getheaders()}
    finally:
        conn.close()


def test_every_answer_carries_a_strict_content_security_policy(tmp_path):
    """The page, its files and every API answer (200, 400, 403, 404, and http.server's own refusals) forbid
    inline script and style, plugins, framing and other origins; a script that markup from a robot's files
    might slip into the page could not run."""
    from retarget.designer.webapp import CSP

    policy = {d.split()[0]: d.split()[1:] for d in CSP.split("; ")}
    assert policy["script-src"] == ["'self'"] and policy["style-src"] == ["'self'"]
    assert policy["object-src"] == ["'none'"] and policy["frame-ancestors"] == ["'none'"]
    assert policy["default-src"] == ["'self'"] and policy["base-uri"] == ["'none'"]
    assert "unsafe" not in CSP
    with running(nao_session(tmp_path / "design")) as base:
        answers = {
            "page": _answer(base, "GET", "/"), "script": _answer(base, "GET", "/app.js"),
            "style": _answer(base, "GET", "/app.css"), "api": _answer(base, "GET", "/api/design"),
            "bad value": _answer(base, "PUT", "/api/scenario", body=b'{"name": 5}'),
            "no token": _answer(base, "GET", "/api/design", {"X-Retarget-Token": None}),
            "no such page": _answer(base, "GET", "/nothing"),
            "unknown method": _answer(base, "DELETE", "/api/design"),
            "no length": _answer(base, "POST", "/api/save", {"Content-Length": None}),
        }
    assert [a[0] for a in answers.values()] == [200, 200, 200, 200, 400, 403, 404, 501, 411], answers
    for what, (_, headers) in answers.items():
        assert headers.get("content-security-policy") == CSP, (what, headers)
        assert headers.get("x-content-type-options") == "nosniff", (what, headers)
    assert answers["unknown method"][1]["content-type"] == "application/json", "JSON, not http.server's HTML"


def test_the_page_holds_no_inline_script_or_style_and_builds_no_html_from_data():
    """What the CSP forbids is not in the page (it would stop working), and the script never turns text into
    HTML: no innerHTML, outerHTML, insertAdjacentHTML or document.write."""
    import re
    from html.parser import HTMLParser
    from importlib import resources

    web = resources.files("retarget.designer") / "web"
    found = []

    class Inline(HTMLParser):
        def handle_starttag(self, tag, attrs):
            names = dict(attrs)
            if tag == "style" or (tag == "script" and "src" not in names):
                found.append(f"an inline <{tag}>")
            found.extend(f"<{tag} {k}=...>" for k in names if k == "style" or k.startswith("on"))
            if tag == "a" and (names.get("href") or "").lower().startswith("javascript:"):
                found.append("a javascript: link")

    Inline().feed((web / "index.html").read_text())
    assert not found, found
    for name in ("app.js", "view3d.js"):
        text = (web / name).read_text()
        assert not re.findall(r"innerHTML|outerHTML|insertAdjacentHTML|document\.write|\beval\(|new Function",
                              text), name


def test_an_oversized_body_is_refused_with_413_before_it_is_read(tmp_path):
    """A 61 MB PUT /api/design is refused from its Content-Length alone, at once: the answer comes while
    almost all of the body is still unsent, and the design is unchanged."""
    from retarget.designer.webapp import MAX_BODY

    s = nao_session(tmp_path / "design")
    size = 61_000_000
    with running(s) as base:
        design = call(base, "GET", "/api/design")[1]
        head = (f"PUT /api/design HTTP/1.1\r\nHost: 127.0.0.1:{_port(base)}\r\nContent-Type: application/json\r\n"
                f"X-Retarget-Token: {TOKENS[base]}\r\nContent-Length: {size}\r\n\r\n").encode()
        t0 = time.monotonic()
        with socket.create_connection(("127.0.0.1", _port(base)), timeout=10) as sock:
            sock.sendall(head + b'{"times": [' + b"0.5, " * 10_000)
            data = b""
            while b"}" not in data and (chunk := sock.recv(65536)):
                data += chunk
        elapsed = time.monotonic() - t0
        assert elapsed < 2, elapsed
        assert data.startswith(b"HTTP/1.0 413"), data[:200]
        error = json.loads(data.split(b"\r\n\r\n", 1)[1])["error"]
        assert "too large" in error and str(size) in error and str(MAX_BODY) in error, error
        assert call(base, "GET", "/api/design")[1] == design, "the design is unchanged and the server answers"


def test_bodies_without_a_usable_length_are_refused(tmp_path):
    """411 for no Content-Length or a chunked body, 413 for one over the limit (only a file started from may
    be larger than MAX_BODY, up to MAX_UPLOAD), 400 for deeply nested JSON (never a RecursionError)."""
    from retarget.designer.webapp import MAX_BODY, MAX_UPLOAD

    out = tmp_path / "design"
    with running(nao_session(out)) as base:
        for headers, status, says in [({"Content-Length": None}, 411, "content-length"),
                                      ({"Transfer-Encoding": "chunked"}, 411, "transfer-encoding"),
                                      ({"Content-Length": str(10 ** 30)}, 413, "too large"),
                                      ({"Content-Length": str(1 << 40)}, 413, "too large"),
                                      ({"Content-Length": str(MAX_BODY + 1)}, 413, "too large")]:
            st, e = raw(base, "POST", "/api/save", b'{"name": "x.json"}', headers)
            assert st == status and says in e["error"].lower(), (headers, st, e)
        st, e = raw(base, "POST", "/api/load", b"{}", {"Content-Length": str(MAX_UPLOAD + 1)})
        assert st == 413 and str(MAX_UPLOAD) in e["error"], e
        # a file started from may be larger than any other request: read, then refused for what it holds
        text = json.dumps({"name": "big.json", "text": " " * (MAX_BODY + 1) + "{"}).encode()
        st, e = raw(base, "POST", "/api/load", text)
        assert st == 400 and e["error"].startswith("big.json:") and "invalid JSON" in e["error"], e
        for deep in (b"[" * 100_000 + b"]" * 100_000, b'{"a": ' + b"{" * 100_000 + b"}" * 100_001):
            st, e = raw(base, "PUT", "/api/design", deep)
            assert st == 400 and "nested 100" in e["error"] and "internal error" not in e["error"], e
        assert not out.exists() or not list(out.iterdir()), "nothing written"
        assert call(base, "GET", "/api/design")[0] == 200


def _nao_file(times, keyframes=None, change=None) -> dict:
    """A NAO sequence file standing at `times` (s), its keyframes every frame unless given; `change(q)` edits its
    targets (T, n) rad."""
    nao = load_robot("nao")
    q = np.tile(nao.standing, (len(times), 1))
    if change:
        change(q)
    keys = tuple(range(len(times))) if keyframes is None else keyframes
    return sequence_to_dict(designer.FallSequence("nao", nao.joint_names, np.asarray(times, dtype=float), q, keys))


def _beyond_the_knee(q):
    """The third frame's left knee 0.5 rad beyond its upper limit."""
    nao = load_robot("nao")
    j = nao.index("LKneePitch")
    q[2, j] = nao.upper[j] + 0.5


UNSHOWABLE_FILES = [  # (a sequence file the page could neither show nor keep, what the refusal says)
    (lambda: _nao_file([0.0, 0.3, 0.8], change=_beyond_the_knee), ["keyframe 3:", "LKneePitch", "outside its range"]),
    (lambda: _nao_file([0.0, 0.3, 20.0]), ["keyframe 3:", "after the last time a run simulates"]),
    (lambda: _nao_file(np.arange(designer.MAX_FRAMES + 1) / 120, keyframes=()), ["no keyframes", "10000 frames"]),
    (lambda: _nao_file(np.arange(designer.MAX_KEYFRAMES + 1) / 120), ["1001 keyframes", "at most 1000"]),
]


@pytest.mark.parametrize("make, says", UNSHOWABLE_FILES)
def test_a_file_the_page_could_not_show_is_refused_naming_what(tmp_path, make, says):
    """A sequence file started from that holds a joint value the robot cannot reach (it would show clamped on its
    slider, and no edit could be sent back), a keyframe after the span a run simulates (shown, never played),
    or more keyframes than a design holds or frames to find them in: refused (400 naming the file and what),
    the design unchanged; the designer started on such a file says the same."""
    bad = make()
    with running(nao_session(tmp_path / "design")) as base:
        design = call(base, "GET", "/api/design")[1]
        st, e = call(base, "POST", "/api/load", {"name": "bad.json", "text": json.dumps(bad)})
        assert st == 400 and e["error"].startswith("bad.json:"), e
        assert all(x in e["error"] for x in says), e
        assert call(base, "GET", "/api/design")[1] == design
    with pytest.raises(RetargetError, match=says[-1]):
        designer.new_session(load_robot("nao"), sequence_from_dict(bad), scenario("push-back"), tmp_path)


def test_what_reading_a_file_warned_about_is_shown_with_the_design(tmp_path):
    """A file whose times start late (shifted to 0) and that holds a stiffness timeline (left out: the designer
    runs and saves joint targets only): loaded, and the answer's warnings say both, naming the file as
    uploaded and never the server's temporary copy."""
    d = _nao_file([0.2, 0.5, 1.0])
    d["stiffness"] = {"groups": {"legs": ["LKneePitch", "RKneePitch"]}, "values": [[1.0], [0.5], [0.2]]}
    with running(nao_session(tmp_path / "design")) as base:
        st, r = call(base, "POST", "/api/load", {"name": "late.json", "text": json.dumps(d)})
    assert st == 200 and r["times"] == [0.0, 0.3, 0.8], r
    notes = r["warnings"]
    assert len(notes) == 2 and all(n.startswith("late.json: ") for n in notes), notes
    assert "times start at 0.2 s" in notes[0] and "stiffness timeline is left out" in notes[1], notes
    assert not any(tempfile.gettempdir() in n for n in notes), notes


def test_an_edit_the_page_could_not_show_is_refused(tmp_path):
    """Through the API as from a file: more keyframes than a design holds, or one after a run's span."""
    with running(nao_session(tmp_path / "design")) as base:
        d = call(base, "GET", "/api/design")[1]
        many = designer.MAX_KEYFRAMES + 1
        for times, targets, says in [(list(np.arange(many) / 100), [d["targets"][0]] * many, "at most 1000"),
                                     ([0.0, 0.5, 15.0], d["targets"][:3], "after the last time a run simulates")]:
            st, e = call(base, "PUT", "/api/design", {"times": times, "targets": targets})
            assert st == 400 and says in e["error"], e
        assert call(base, "GET", "/api/design")[1] == d


@pytest.mark.parametrize("budget", [10, 300])
def test_a_whole_budget_is_accepted(tmp_path, budget, monkeypatch):
    started = []
    monkeypatch.setattr(designer, "start_optimizer", lambda s, b: started.append(b))
    with running(nao_session(tmp_path / "design")) as base:
        st, _ = call(base, "POST", "/api/optimize", {"budget": budget})
        assert st == 200 and started == [budget]
        st, _ = call(base, "POST", "/api/optimize", {})
        assert st == 200 and started == [budget, 300], "no budget: 300 evaluations"


def test_the_panel_scores_the_design_over_the_uncertainty_set(tmp_path):
    s = nao_session(tmp_path)
    with running(s) as base:
        st, r = call(base, "POST", "/api/spread", {})
    assert st == 200
    assert len(r["variants"]) == 15 and r["variants"][0]["label"] == "nominal"
    q = r["ratio_unit_free"]
    assert q["min"] <= q["median"] <= q["max"]
    nominal = r["variants"][0]
    assert nominal["ratio_unit_free"] == pytest.approx(nominal["no_reaction_objective_unit_free"]
                                                       / nominal["objective_unit_free"])


def test_a_scenario_change_keeps_the_session_s_floor_step_span_and_loop(tmp_path):
    s = designer.new_session(load_robot("nao"), cmu_nao_sequence(),
                             scenario("push-back", floor="carpet", timestep=0.001, after=1.5, control_period=0.01),
                             tmp_path)
    designer.set_scenario(s, "push-left", push_speed=1.2)
    assert (s.scen.name, s.scen.floor, s.scen.timestep, s.scen.after, s.scen.control_period, s.scen.push.speed) == \
        ("push-left", "carpet", 0.001, 1.5, 0.01, 1.2)
