"""Nothing a user feeds the CLI crashes, hangs, lies or loses a file: a corpus of bad inputs (written here, from the
shipped clip and robots, not shipped as files) run through every command that reads them.

Each run must end without a traceback, with exit status 2 (bad input) or 3 (a fall simulated but not scored, its
report written), a message that names the file and the place in it, and the output folder exactly as it was
before a refused run. Most runs go in-process through the `retarget` group (so errors are rendered as the CLI
renders them); `test_subprocess_sample` runs one case of each kind as `python -m retarget.cli`. Doubtful but usable
inputs run to the end with a warning on stderr that is also kept in the report's provenance.
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable
from pathlib import Path

import mujoco
import pytest
from conftest import LEG, TINY_URDF, tiny_meta, write_robot
from designer_fixtures import cmu_nao_sequence
from refusals import Case, check_refused, check_refused_in_a_process, filled, invoke, precious, snapshot

from retarget.mocap.shipped import shipped_clip
from retarget.sequence import load_sequence, save_sequence, sequence_to_dict

CMU = shipped_clip().read_text()
FIRST_ROW = 188  # line of the CMU clip's first motion row (MOTION 185, Frames 186, Frame Time 187)
GOOD_URDF = TINY_URDF.format(legs=LEG.format(s="l", y=0.05) + LEG.format(s="r", y=-0.05))
FAST = ("--timestep", "0.002", "--after", "1")  # simulations of the corpus: 2 ms steps, 1 s after the reaction


def _line(text: str, fragment: str) -> str:
    """'line N' of the first line of `text` holding `fragment`."""
    return f"line {next(k for k, ln in enumerate(text.splitlines(), 1) if fragment in ln)}"


def _rows(text: str) -> tuple[list[str], list[str]]:
    lines = text.splitlines()
    return lines[:FIRST_ROW - 1], lines[FIRST_ROW - 1:]


def _with_rows(rows: list[str]) -> str:
    head, _ = _rows(CMU)
    return "\n".join([*head[:-2], f"Frames: {len(rows)}", head[-1], *rows]) + "\n"


def _set(frame: int, column: int, value: str) -> str:
    """The CMU clip with one motion value replaced."""
    _, rows = _rows(CMU)
    vals = rows[frame].split()
    vals[column] = value
    rows[frame] = " ".join(vals)
    return _with_rows(rows)


def _replace(old: str, new: str, text: str = CMU) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# BVH files: (content, the place the message names). Frame k of the clip is on line FIRST_ROW + k.
BVH: dict[str, tuple[str | bytes, str]] = {
    "one_frame": (_with_rows(_rows(CMU)[1][:1]), f"line {FIRST_ROW} (frame 0)"),
    "frame_time_1e-12": (_replace("Frame Time: .0083333", "Frame Time: 1e-12"), "line 187"),
    "frame_time_1e6": (_replace("Frame Time: .0083333", "Frame Time: 1e6"), "line 187"),
    "frame_time_0": (_replace("Frame Time: .0083333", "Frame Time: 0"), "line 187"),
    "frame_time_text": (_replace("Frame Time: .0083333", "Frame Time: fast"), "line 187"),
    "frames_text": (_replace("Frames: 125", "Frames: many"), "line 186"),
    "frames_500": (_replace("Frames: 125", "Frames: 500"), "line 312"),
    "frames_10": (_replace("Frames: 125", "Frames: 10"), "line 186"),
    "root_position_1e30": (_set(50, 0, "1e30"), f"line {FIRST_ROW + 50}"),
    "rotation_1e30": (_set(50, 10, "1e30"), f"line {FIRST_ROW + 50}"),
    "one_frame_spike": (_set(50, 1, "8000"), f"line {FIRST_ROW + 50} (frame 50)"),
    "nan_value": (_set(60, 5, "nan"), f"line {FIRST_ROW + 60}"),
    "inf_value": (_set(60, 5, "inf"), f"line {FIRST_ROW + 60}"),
    "text_value": (_set(60, 5, "x"), f"line {FIRST_ROW + 60}"),
    "row_too_short": (_with_rows([r if k != 10 else r.rsplit(" ", 1)[0] for k, r in enumerate(_rows(CMU)[1])]),
                      f"line {FIRST_ROW + 10}"),
    "truncated_last_row": (CMU.rstrip("\n")[:-40] + "\n", "line 312"),
    "offset_1e30": (_replace("OFFSET 2.47846 -6.80952 0.00000", "OFFSET 2.47846 -6.8e30 0"),
                    _line(CMU, "OFFSET 2.47846 -6.80952 0.00000")),
    "offset_text": (_replace("OFFSET 2.47846 -6.80952 0.00000", "OFFSET 2.47846 long 0"),
                    _line(CMU, "OFFSET 2.47846 -6.80952 0.00000")),
    "duplicate_joint": (_replace("JOINT LeftLeg", "JOINT LeftUpLeg"), _line(CMU, "JOINT LeftLeg")),
    "channel_count": (_replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 4 Zrotation Yrotation Xrotation"),
                      _line(CMU, "CHANNELS 3 Zrotation Yrotation Xrotation")),
    "zero_offsets": (re.sub(r"OFFSET [^\n]*", "OFFSET 0 0 0", CMU), "HIERARCHY"),
    "no_motion": (CMU.split("MOTION")[0], "line 184"),
    "not_bvh": ("hello\n", "line 1"),
    "empty": ("", "line 1"),
    "binary": (b"\x89PNG\x00\xff\xfe", "cannot read file"),
}
BVH_COMMANDS = {  # command line over a BVH file {in}; {out}: a folder whose files must survive a refused run
    "seed": ("seed", "{in}", "-o", "{out}/fall.json"),
    "seed_list": ("seed", "{in}", "--list"),
    "demo": ("demo", "--clip", "{in}", "-o", "{out}"),
    "design": ("design", "{in}", "-o", "{out}"),
}


def _urdf(old: str, new: str, count: int = 1) -> str:
    assert old in GOOD_URDF, old
    return GOOD_URDF.replace(old, new, count)


def _meta(edit: Callable[[dict], object]) -> dict:
    meta = tiny_meta()
    edit(meta)
    return meta


THIGH_INERTIA = 'ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0002"'
# robot folders: (URDF text, robot.json object, the place the message names)
ROBOTS: dict[str, tuple[str, dict | str, str]] = {
    "two_parents": (_urdf("</robot>", '<joint name="extra" type="fixed"><parent link="foot_l"/>'
                          '<child link="thigh_r"/></joint></robot>'), tiny_meta(), "joint 'extra'"),
    "joint_loop": (_urdf("</robot>", '<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/>'
                         '<child link="b"/></joint><joint name="ba" type="fixed"><parent link="b"/><child link="a"/>'
                         "</joint></robot>"), tiny_meta(), "loop"),
    "mass_0": (_urdf('<mass value="0.5"/>', '<mass value="0"/>'), tiny_meta(), "link 'thigh_l'"),
    "mass_negative": (_urdf('<mass value="2.0"/>', '<mass value="-6.0"/>'), tiny_meta(), "link 'body' mass"),
    "no_mass": (re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', GOOD_URDF), tiny_meta(), "has no mass"),
    "inertia_0": (_urdf(THIGH_INERTIA, 'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"'), tiny_meta(),
                  "link 'thigh_l' inertia"),
    "inertia_not_solid": (_urdf(THIGH_INERTIA, 'ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.005"'),
                          tiny_meta(), "link 'thigh_l' inertia"),
    "inertia_text": (_urdf(THIGH_INERTIA, 'ixx="big" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0002"'), tiny_meta(),
                     "link 'thigh_l' inertia ixx"),
    "mass_text": (_urdf('<mass value="2.0"/>', '<mass value="heavy"/>'), tiny_meta(), "link 'body' mass"),
    "limit_text": (_urdf('lower="-1.5"', 'lower="minus"'), tiny_meta(), "joint 'hip_l' limit lower"),
    "velocity_inf": (_urdf('velocity="6"', 'velocity="inf"'), tiny_meta(), "joint 'hip_l' limit velocity"),
    "effort_nan": (_urdf('effort="20"', 'effort="nan"'), tiny_meta(), "joint 'hip_l' limit effort"),
    "duplicate_link": (_urdf('<link name="hand_l"/>', '<link name="hand_l"/><link name="hand_l"/>'), tiny_meta(),
                       "link 'hand_l'"),
    "duplicate_joint": (_urdf('name="knee_r"', 'name="knee_l"'), tiny_meta(), "joint 'knee_l'"),
    "mimic_text": (_urdf('<limit lower="0" upper="2.0" effort="20" velocity="6"/></joint>',
                         '<limit lower="0" upper="2.0" effort="20" velocity="6"/><mimic joint="hip_l" '
                         'multiplier="one"/></joint>'), tiny_meta(), "joint 'knee_l' mimic multiplier"),
    "urdf_not_xml": ("<robot", tiny_meta(), "cannot read URDF"),
    "valuable_speed_text": (GOOD_URDF, _meta(lambda m: m["valuable_parts"][0].update(max_vertical_speed="fast")),
                            "valuable_parts[0].max_vertical_speed"),
    "weight_text": (GOOD_URDF, _meta(lambda m: m["damage"].update(weights={"hip_l": "x"})), "damage.weights.hip_l"),
    "threshold_text": (GOOD_URDF, _meta(lambda m: m["damage"].update(thresholds={"hip_l": {"axial": "x"}})),
                       "damage.thresholds.hip_l.axial"),
    "standing_text": (GOOD_URDF, _meta(lambda m: m["standing"].update(hip_l="0.1")), "standing.hip_l"),
    "servo_kp_inf": (GOOD_URDF, _meta(lambda m: m["servo"]["default"].update(kp=1e400)), "servo"),
    "servo_joints_list": (GOOD_URDF, _meta(lambda m: m["servo"].update(joints=[1])), "servo.joints"),
    "torque_limit_text": (GOOD_URDF, _meta(lambda m: m["servo"]["default"].update(torque_limit="x")),
                          "servo.hip_l.torque_limit"),
    "robot_json_invalid": (GOOD_URDF, '{"format": "retarget-robot/1",\n "name": }', "line 2"),
}
ROBOT_COMMANDS = {  # {in}: the robot folder; {seq}: a good NAO sequence; {bvh}: the shipped clip
    "robots": ("robots", "{in}"),
    "seed": ("seed", "{bvh}", "--robot", "{in}", "-o", "{out}/fall.json"),
    "score": ("score", "{seq}", "--robot", "{in}", "-o", "{out}"),
    "compare": ("compare", "hold", "limp", "--robot", "{in}", "-o", "{out}"),
    "optimize": ("optimize", "{seq}", "--robot", "{in}", "-o", "{out}"),
    "design": ("design", "{seq}", "--robot", "{in}", "-o", "{out}"),
}


def _seq_edit(edit: Callable[[dict], object]) -> Callable[[dict], dict]:
    def apply(d: dict) -> dict:
        edit(d)
        return d
    return apply


def _set_target(value) -> Callable[[dict], dict]:
    return _seq_edit(lambda d: d["targets"][3].__setitem__(2, value))


# sequence files: (an edit of the good NAO sequence's JSON object, or the file's text; the place named)
SEQUENCES: dict[str, tuple[Callable[[dict], dict] | str, str]] = {
    "target_text": (_set_target("0.5"), "targets[3][2]"),
    "target_bool": (_set_target(True), "targets[3][2]"),
    "target_null": (_set_target(None), "targets[3][2]"),
    "target_nan": (_set_target(float("nan")), "targets[3][2]"),
    "target_row_short": (_seq_edit(lambda d: d["targets"][3].pop()), "targets[3]"),
    "targets_missing": (_seq_edit(lambda d: d.pop("targets")), "targets"),
    "times_not_increasing": (_seq_edit(lambda d: d["times"].__setitem__(5, d["times"][4])), "times[5]"),
    "times_text": (_seq_edit(lambda d: d["times"].__setitem__(5, "0.1")), "times[5]"),
    "times_object": (_seq_edit(lambda d: d.update(times={"a": 1})), "times"),
    "one_time": (_seq_edit(lambda d: d.update(times=d["times"][:1], targets=d["targets"][:1], keyframes=[0],
                                              base_trajectory=None)), "times"),
    "keyframes_out_of_range": (_seq_edit(lambda d: d.update(keyframes=[0, 5, 9999])), "keyframes"),
    "keyframes_text": (_seq_edit(lambda d: d.update(keyframes=["a", 2])), "keyframes"),
    "keyframes_unsorted": (_seq_edit(lambda d: d.update(keyframes=[5, 0, 2])), "keyframes"),
    "keyframes_number": (_seq_edit(lambda d: d.update(keyframes=5)), "keyframes"),
    "provenance_list": (_seq_edit(lambda d: d.update(provenance=[1, 2])), "provenance"),
    "provenance_text": (_seq_edit(lambda d: d.update(provenance="x")), "provenance"),
    "diagnostics_list": (_seq_edit(lambda d: d.update(diagnostics=[1])), "diagnostics"),
    "robot_number": (_seq_edit(lambda d: d.update(robot=5)), "robot"),
    "robot_unknown": (_seq_edit(lambda d: d.update(robot="nao9")), "robot"),
    "joint_names_text": (_seq_edit(lambda d: d.update(joint_names="abc")), "joint_names"),
    "joint_twice": (_seq_edit(lambda d: d["joint_names"].__setitem__(1, d["joint_names"][0])), "joint_names[1]"),
    "base_list": (_seq_edit(lambda d: d.update(base_trajectory=[1])), "base_trajectory"),
    "base_shape": (_seq_edit(lambda d: d.update(base_trajectory={"position": [[1, 2]], "quaternion_wxyz": []})),
                   "base_trajectory"),
    "format": (_seq_edit(lambda d: d.update(format="retarget-fall/9")), "format"),
    "not_json": ('{"format": "retarget-fall/1",\n "robot": nao}', "line 2"),
    "not_utf8": ("\udcff", "not text"),
}
SEQUENCE_COMMANDS = {
    "score": ("score", "{in}", "-o", "{out}"),
    "compare": ("compare", "{in}", "hold", "-o", "{out}"),
    "optimize": ("optimize", "{in}", "--budget", "30", "-o", "{out}"),
    "design": ("design", "{in}", "-o", "{out}"),
    "library_build": ("library", "build", "--design", "front={in}", "-o", "{out}/library.json"),
}
# options: (command line, the place named); a number CLI type refuses NaN and infinities up front
OPTIONS: dict[str, tuple[tuple[str, ...], str]] = {
    "score_control_period": (("score", "{seq}", "--control-period", "0.5", "-o", "{out}"), "control period"),
    "optimize_control_period": (("optimize", "{seq}", "--control-period", "1e-6", "-o", "{out}"), "control period"),
    "library_design_syntax": (("library", "build", "--design", "front", "-o", "{out}/l.json"), "--design"),
    "library_design_direction": (("library", "build", "--design", "up={seq}", "-o", "{out}/l.json"), "--design"),
    "library_design_folder": (("library", "build", "--design", "front={out}", "-o", "{out}/l.json"),
                              "no designed fall"),
    "library_show_sequence": (("library", "show", "{seq}"), "not a fall library"),
    "library_evaluate_strengths": (("library", "evaluate", "{seq}", "--strengths", "x", "-o", "{out}"),
                                   "--strengths"),
    "library_evaluate_strength_zero": (("library", "evaluate", "{seq}", "--strengths", "0", "-o", "{out}"),
                                       "--strengths"),
    "library_evaluate_floors": (("library", "evaluate", "{seq}", "--floors", "ice", "-o", "{out}"), "--floors"),
    "library_export_nothing": (("library", "export", "{seq}"), "nothing to export"),
    "library_export_dt": (("library", "export", "{seq}", "--table", "{out}/t", "--dt", "0"), "--dt"),
    **{f"score_push_speed_{v}": (("score", "{seq}", "--push-speed", v, "-o", "{out}"), "--push-speed")
       for v in ("nan", "inf", "-inf")},
    "score_push_speed_negative": (("score", "{seq}", "--push-speed", "-1", "-o", "{out}"), "push speed"),
    "score_push_speed_1000": (("score", "{seq}", "--push-speed", "1000", "-o", "{out}"), "more than 20 m/s"),
    **{f"score_friction_{v}": (("score", "{seq}", "--friction", v, "-o", "{out}"), "friction")
       for v in ("0", "-1", "nan")},
    **{f"score_timestep_{v}": (("score", "{seq}", "--timestep", v, "-o", "{out}"), "timestep")
       for v in ("nan", "0", "1e-9", "0.5")},
    **{f"score_after_{v}": (("score", "{seq}", "--after", v, "-o", "{out}"), "after")
       for v in ("0", "-1", "inf", "1e9")},
    "score_scenario": (("score", "{seq}", "--scenario", "sideways", "-o", "{out}"), "sideways"),
    "score_intentional_push": (("score", "{seq}", "--scenario", "intentional", "--push-speed", "1", "-o", "{out}"),
                               "intentional"),
    "score_missing_file": (("score", "{out}/none.json", "-o", "{out}"), "none.json"),
    "compare_push_speed_inf": (("compare", "hold", "limp", "--push-speed", "inf", "-o", "{out}"), "--push-speed"),
    "compare_other_robot": (("compare", "{seq}", "hold", "--robot", "h1", "-o", "{out}"), "robot"),
    **{f"seed_time_scale_{v}": (("seed", "{bvh}", "--time-scale", v, "-o", "{out}/fall.json"), "time scale")
       for v in ("0", "-1", "1e-9", "1e9")},
    "seed_time_scale_inf": (("seed", "{bvh}", "--time-scale", "inf", "-o", "{out}/fall.json"), "--time-scale"),
    "seed_start_nan": (("seed", "{bvh}", "--start", "nan", "-o", "{out}/fall.json"), "--start"),
    "seed_end_inf": (("seed", "{bvh}", "--end", "inf", "-o", "{out}/fall.json"), "--end"),
    "seed_range_outside": (("seed", "{bvh}", "--start", "5", "--end", "9", "-o", "{out}/fall.json"), "--start/--end"),
    "seed_fall_index": (("seed", "{bvh}", "--fall", "-1", "-o", "{out}/fall.json"), "--fall"),
    **{f"seed_keyframes_{v}": (("seed", "{bvh}", "--keyframes", v, "-o", "{out}/fall.json"), "--keyframes")
       for v in ("0", "1")},
    "seed_units": (("seed", "{bvh}", "--units", "furlong", "-o", "{out}/fall.json"), "units"),
    "seed_up": (("seed", "{bvh}", "--up", "w", "-o", "{out}/fall.json"), "up"),
    "seed_export": (("seed", "{bvh}", "--csv", "{out}/fall.txt", "-o", "{out}/fall.json"), "fall.txt"),
    **{f"optimize_budget_{v}": (("optimize", "{seq}", "--budget", v, "-o", "{out}"), "--budget") for v in ("0", "-5")},
    "optimize_starts_0": (("optimize", "{seq}", "--starts", "0", "-o", "{out}"), "--starts"),
    "optimize_push_speed_nan": (("optimize", "{seq}", "--push-speed", "nan", "-o", "{out}"), "--push-speed"),
    "optimize_push_speed_negative": (("optimize", "{seq}", "--push-speed", "-2", "-o", "{out}"), "push speed"),
    "optimize_floor": (("optimize", "{seq}", "--floor", "ice", "-o", "{out}"), "--floor"),
    "optimize_parameterization": (("optimize", "{seq}", "--parameterization", "pca", "-o", "{out}"),
                                  "--parameterization"),
    "optimize_sample": (("optimize", "{seq}", "--sample", "everything", "-o", "{out}"), "--sample"),
    "optimize_aggregate": (("optimize", "{seq}", "--aggregate", "median", "-o", "{out}"), "--aggregate"),
    **{f"design_port_{v}": (("design", "{seq}", "--port", v, "-o", "{out}"), "--port") for v in ("99999", "-1")},
    "design_push_speed_nan": (("design", "{seq}", "--push-speed", "nan", "-o", "{out}"), "--push-speed"),
    "design_friction_0": (("design", "{seq}", "--friction", "0", "-o", "{out}"), "friction"),
    "demo_scenario": (("demo", "--scenario", "sideways", "-o", "{out}"), "sideways"),
    "demo_clip": (("demo", "--clip", "no_such_clip", "-o", "{out}"), "no_such_clip"),
    "robots_unknown": (("robots", "no_such_robot"), "no_such_robot"),
}


CASES = [
    *(Case(f"bvh-{name}-{cmd}", args, f"{name}.bvh", (place,)) for name, (_, place) in BVH.items()
      for cmd, args in BVH_COMMANDS.items()),
    *(Case(f"robot-{name}-{cmd}", args, f"robot_{name}", (place,)) for name, (_, _, place) in ROBOTS.items()
      for cmd, args in ROBOT_COMMANDS.items()),
    *(Case(f"sequence-{name}-{cmd}", args, f"{name}.json", (place,)) for name, (_, place) in SEQUENCES.items()
      for cmd, args in SEQUENCE_COMMANDS.items()),
    *(Case(f"option-{name}", args, None, (place,)) for name, (args, place) in OPTIONS.items()),
]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    """The corpus folder: every bad input, a good NAO sequence (seq.json) and the shipped clip (clip.bvh)."""
    root = tmp_path_factory.mktemp("corpus")
    good = sequence_to_dict(cmu_nao_sequence())
    save_sequence(cmu_nao_sequence(), root / "seq.json")
    shutil.copy(shipped_clip(), root / "clip.bvh")
    for name, (content, _) in BVH.items():
        path = root / f"{name}.bvh"
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    for name, (urdf, meta, _) in ROBOTS.items():
        folder = write_robot(root / f"robot_{name}", meta if isinstance(meta, dict) else None, urdf)
        if isinstance(meta, str):
            (folder / "robot.json").write_text(meta)
    stiff = tiny_meta()
    stiff["servo"]["default"].update(kp=1e12, kv=0.0, armature=0.0, damping=0.0)
    write_robot(root / "diverging_robot", stiff)
    for name, (edit, _) in SEQUENCES.items():
        path = root / f"{name}.json"
        if isinstance(edit, str):
            path.write_bytes(edit.encode("utf-8", "surrogateescape"))
        else:
            path.write_text(json.dumps(edit(json.loads(json.dumps(good)))))
    return root


def _filled(args: tuple[str, ...], corpus: Path, case_input: str | None, out: Path) -> list[str]:
    return filled(args, {"in": str(corpus / case_input) if case_input else "", "out": str(out), "root": str(corpus),
                         "seq": str(corpus / "seq.json"), "bvh": str(corpus / "clip.bvh")})


def _precious(out: Path) -> dict[str, bytes]:
    """Fill `out` with files a refused run must leave as they are; return their contents."""
    return precious(out, ("fall.json", "damage.json", "report.html", "history.jsonl", "checkpoint.json"))


@pytest.fixture
def no_server(monkeypatch):
    """`retarget design` must refuse a bad input before it serves: a server start fails the test instead of
    blocking it."""
    def refuse(*args, **kwargs):
        raise AssertionError("retarget design accepted the input and started its server")

    monkeypatch.setattr("retarget.designer.webapp.make_server", refuse)


_invoke, _snapshot = invoke, snapshot


def test_the_corpus_is_large():
    print(f"bad-input corpus: {len(CASES)} cases ({len(BVH)} BVH files, {len(ROBOTS)} robot folders, "
          f"{len(SEQUENCES)} sequence files, {len(OPTIONS)} options)")
    assert len(CASES) >= 100
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_refused_with_file_and_place_and_nothing_lost(case, corpus, tmp_path, no_server):
    out = tmp_path / "out"
    check_refused(case, _filled(case.args, corpus, case.input, out), corpus, out, _precious(out))


SUBPROCESS_SAMPLE = ["bvh-one_frame-seed", "bvh-frame_time_1e-12-seed_list", "robot-two_parents-robots",
                     "robot-mass_negative-score", "sequence-target_text-score", "option-score_push_speed_nan"]


@pytest.mark.parametrize("case_id", SUBPROCESS_SAMPLE)
def test_subprocess_sample(case_id, corpus, tmp_path):
    case = next(c for c in CASES if c.id == case_id)
    out = tmp_path / "out"
    check_refused_in_a_process(case, _filled(case.args, corpus, case.input, out), corpus, out, _precious(out))


# falls that are simulated but not scored: the report is written and says why, the exit status is 3
NOT_SCORED = {
    "no_push": (("score", "{seq}", "--push-speed", "0", *FAST, "-o", "{out}"), {"no_fall"}),
    # a robot whose servos are stiffer than the step can integrate (kp 1e12 N m/rad, no damping)
    "diverging": (("compare", "hold", "limp", "--robot", "{root}/diverging_robot", "--scenario", "intentional",
                   *FAST, "-o", "{out}"), {"diverged", "ok"}),  # limp: no servo to diverge
    "baselines_no_push": (("compare", "hold", "limp", "--push-speed", "0", *FAST, "-o", "{out}"), {"no_fall"}),
}


@pytest.mark.parametrize("name", sorted(NOT_SCORED))
def test_a_fall_not_scored_is_reported_and_exits_3(name, corpus, tmp_path):
    args, statuses = NOT_SCORED[name]
    out = tmp_path / "out"
    res = _invoke(_filled(args, corpus, None, out))
    assert res.exit_code == 3, res.output
    assert "not scored" in res.stderr and str(out / "damage.json") in res.stderr
    damage = json.loads((out / "damage.json").read_text())
    assert {f["damage"]["status"] for f in damage["falls"]} == statuses
    assert all(status in (out / "report.html").read_text() for status in statuses)


def _sequence_file(folder: Path, name: str, edit: Callable[[dict], object]) -> Path:
    d = sequence_to_dict(cmu_nao_sequence())
    d["keyframes"] = list(range(len(d["times"])))  # the designer edits every frame: it plays the file as score does
    edit(d)
    path = folder / name
    path.write_text(json.dumps(d))
    return path


def _doubtful(d: dict) -> None:
    """Times from 5 s, one target of 100 rad, and 10 minutes long: a sequence that plays, with three warnings."""
    d["times"] = [5 + t * 600 / d["times"][-1] for t in d["times"]]
    d["targets"][3][2] = 100.0


@pytest.mark.slow  # in CI's slow set: the default run stays under 5 minutes
def test_doubtful_sequence_warns_and_keeps_the_warnings(tmp_path):
    path = _sequence_file(tmp_path, "doubtful.json", _doubtful)
    res = _invoke(["score", str(path), "--baseline", "none", *FAST, "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    prov = json.loads((tmp_path / "out" / "damage.json").read_text())["provenance"]
    for place, says in (("times[0]", "the times start at 5 s"),
                        ("frame 3 (t = ", "LHipYawPitch target 100 rad is outside its range"),
                        ("times", "the sequence lasts 600.000 s; only its first 60 s")):
        assert f"warning: {path}: {place}" in res.stderr and says in res.stderr, res.stderr
        assert any(says in w and str(path) in w for w in prov["warnings"]), prov["warnings"]
    assert res.stderr.count("fix:") == 3 and "Traceback" not in res.output


def test_header_frame_count_off_by_one_warns_in_seed_and_in_the_sequence(tmp_path):
    clip = tmp_path / "off.bvh"
    clip.write_text(_replace("Frames: 125", "Frames: 126"))
    res = _invoke(["seed", str(clip), "-o", str(tmp_path / "fall.json")])
    assert res.exit_code == 0, res.output
    says = f"{clip}: line 186: header says 126 frames, 125 rows follow"
    assert f"warning: {says}" in res.stderr
    assert any(says in w for w in load_sequence(tmp_path / "fall.json").provenance["warnings"])


def test_score_and_the_designer_agree_on_a_sequence_that_does_not_start_at_0(nao, tmp_path):
    from retarget.damage.evaluate import evaluate_named
    from retarget.designer import session as designer
    from retarget.sim.scenarios import scenario

    scen = scenario("push-front", timestep=0.002, after=1.0)
    start = evaluate_named(nao, scen, load_sequence(_sequence_file(tmp_path, "from0.json", lambda d: None))).damage
    late = _sequence_file(tmp_path, "from5.json", lambda d: d.update(times=[t + 5 for t in d["times"]]))
    res = _invoke(["score", str(late), "--scenario", "push-front", "--baseline", "none", *FAST, "-o",
                   str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    scored = json.loads((tmp_path / "out" / "damage.json").read_text())["falls"][0]["damage"]
    assert scored["objective"] == pytest.approx(start.objective, rel=1e-6)  # the same fall, to the times' round-off
    early = _sequence_file(tmp_path, "from-1.json", lambda d: d.update(times=[t - 1 for t in d["times"]]))
    with pytest.warns(UserWarning, match="the times start at -1 s"):
        seq = load_sequence(early)
    # the designer plays its keyframes through the file format (times and targets kept to 1e-9): equal to 1e-6
    ran = designer.run(designer.new_session(nao, seq, scen, tmp_path / "design"))["damage"]
    assert ran["objective"] == pytest.approx(start.objective, rel=1e-6)


def test_the_trigger_loop_stops_when_mujoco_keeps_resetting(nao, monkeypatch):
    """A push that makes MuJoCo reset the state sets its time back: the step count still ends the wait."""
    from retarget.sim import rollout
    from retarget.sim.scenarios import scenario

    step = mujoco.mj_step
    calls = {"n": 0}

    def resetting(model, data):
        step(model, data)
        calls["n"] += 1
        if data.time > 0.1:
            data.time = 0.0  # what mj_resetData does after an instability

    monkeypatch.setattr(rollout.mujoco, "mj_step", resetting)
    scen = scenario("push-back", timestep=0.002, speed=0.0)
    pre = rollout.run_to_trigger(nao, scen)
    assert pre.start_time is None and calls["n"] <= (0.3 + scen.max_wait + 0.02) / 0.002 + 3
    assert any("MuJoCo reset the state" in p for p in pre.problems)


def test_non_finite_pushes_and_frictions_are_refused_by_the_library():
    from retarget.errors import RetargetError
    from retarget.sim.scenarios import scenario

    for bad in ({"speed": float("nan")}, {"speed": float("inf")}, {"speed": -1.0}, {"friction": 0.0},
                {"friction": float("nan")}, {"timestep": 1e-9}, {"after": 1e9}):
        with pytest.raises(RetargetError):
            scenario("push-back", **bad)


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> Path:
    from video_fixtures import render, write_png_folder

    frames, _ = render(5)
    return write_png_folder(frames, tmp_path_factory.mktemp("video") / "frames")


TRACKING = {"fps_inf": ("--fps", "inf"), "fps_1e-9": ("--fps", "1e-9"), "template_-3": ("--fps", "500", "--template",
                                                                                        "-3")}


@pytest.mark.parametrize("name", sorted(TRACKING))
def test_tracking_options_are_refused(name, video, tmp_path):
    out = tmp_path / "out"
    before = _precious(out)
    option = TRACKING[name][-2]
    res = _invoke(["track", str(video), "--point", "m=640.3,300.7", *TRACKING[name], "-o", str(out)])
    assert res.exit_code == 2 and option in res.stderr and "Traceback" not in res.output, res.output
    assert _snapshot(out) == before

