"""Benchmark: the floor and the robot's own body in retargeting, before and after they became constraints of the
IK, on the issue's LAFAN1 frames, beside GMR's published-here figures.

For NAO and H1 on lafan1_pushAndFall1_subject1 frames 1500-2500 and lafan1_fallAndGetUp1_subject4 frames 0-2000:
the deepest shape point below the floor before any correction and the frames more than 5 mm below, the frames with
a self-collision (the simulator's collision model, its exclusions), the mean keypoint error, and whole-retarget
frames/s (targets, IK, quality report; without the optional self-collision check) on one core.

"Before" is a git revision of the checkout (default: the one before the floor entered the IK), run from an export
of it in a subprocess: its IK posture before its lift (the penetration it then lifted away, and the keypoint error
it reported) and as it shipped, lifted (keypoint error against the same targets). Self-collisions of both are
counted by this checkout's checker.

Where the keypoint error goes: this checkout's IK with the floor but without self-collision avoidance (an ablation:
no shape pairs kept), with neither (no floor rows either), and with the task weights it had before
(`EARLIER_WEIGHTS`); how far the targets themselves lie below the floor (the lowest target of each task frame; the
frames with a target more than 5 mm below it), which no posture that stays above the floor can reach; and the mean
orientation error of the frames with an orientation target (pelvis, torso, feet), before and after.

The QP rows' screening (`retarget.retargeting.constraints`): the rows within reach per frame and those screened
into its QP, the frames solved again for a row the screening left out, and frames/s with every row within reach in
every QP beside the default, taking turns with the other runs.

Beyond the issue's frames, the other LAFAN1 clips of shared/data/bvh (`MORE_CLIPS`) get the same figures from one
run each and without the ablations: a check that what holds on the issue's frames holds on clips nothing was tuned
on.

Frames/s are the best of `--repeats` runs, the two revisions taking turns (the machine's speed drifts between
runs and within them, by up to a factor of 1.6 measured), every run pinned to one core (`--cpu`, default the last:
the cores of this machine run the same retarget at different speeds, measured, and before and after should share
one). Writes docs/retarget_floor.md
(the README quotes it through benchmarks/readme_figures.py). Run `python benchmarks/bench_retarget_floor.py
[--before REV]` from the checkout; the BVH files come from shared/data/bvh.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import retarget.retargeting.constraints as constraints
from retarget.design.strategies import STRATEGY_WEIGHTS
from retarget.io import write_text_atomic
from retarget.mocap.motion import load_motion
from retarget.retargeting.pipeline import retarget
from retarget.retargeting.quality import TASK_FRAMES, QualityReport, keypoint_errors, task_frame_errors
from retarget.retargeting.targets import human_targets
from retarget.robots.geometry import self_collisions
from retarget.robots.model import load_robot
from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q

ROOT = Path(__file__).resolve().parents[1]
BVH = ROOT.parent / "shared" / "data" / "bvh"
CLIPS = (("lafan1_pushAndFall1_subject1.bvh", 1500, 2500), ("lafan1_fallAndGetUp1_subject4.bvh", 0, 2000))
MORE_CLIPS = (("lafan1_fallAndGetUp2_subject2.bvh", 0, 2000), ("lafan1_fallAndGetUp3_subject1.bvh", 0, 2000),
              ("lafan1_pushAndFall1_subject4.bvh", 1000, 2000))
EARLIER_WEIGHTS = STRATEGY_WEIGHTS
"""The task weights up to this revision's change of them (see `IKWeights`; the strategy postures keep them)."""
ORIENTED = ("pelvis", "torso", "left_foot", "right_foot")  # the frames with an orientation target
BEFORE = "6e6f82e"  # the last revision that lifted the robot after the IK
GMR = {  # shared/anchors.md: GMR at 4f9e8b7 (mink IK), Unitree G1, BVH input, one core; it constrains the feet only
    "lafan1_pushAndFall1_subject1.bvh": {"deepest_mm": 133.5, "frames_5mm": "265 / 1000", "fps": "204-234"},
    "lafan1_fallAndGetUp1_subject4.bvh": {"deepest_mm": 225.7, "frames_5mm": "940 / 2000", "fps": "—"},
}

DOC = ROOT / "docs" / "retarget_floor.md"

BEFORE_SCRIPT = """
import json, sys, time
import numpy as np
import retarget.retargeting.pipeline as pl
from retarget.mocap.motion import load_motion
from retarget.robots.model import load_robot
lowest = []
spied = pl.lowest_points
pl.lowest_points = lambda robot, qpins: lowest.append(spied(robot, qpins)) or lowest[-1]
path, first, last, robot_name, out = sys.argv[1:6]
motion, robot = load_motion(path), load_robot(robot_name)
t = time.perf_counter()
seq = pl.retarget(motion, robot, int(first), int(last), check_self_collisions=False)
seconds = time.perf_counter() - t
low = lowest[-1]
np.savez(out, position=seq.base.position, quaternion=seq.base.quaternion_wxyz, q=seq.targets, low=low)
print(json.dumps({"deepest_m": float(max(0.0, -low.min())), "frames_5mm": int((low < -0.005).sum()),
                  "keypoint_error_m": seq.diagnostics["keypoint_error_m"]["mean"], "seconds": seconds}))
"""


def _export(rev: str, folder: Path) -> Path:
    """The package, robots and shipped clips of revision `rev`, exported into `folder`."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "retarget", "robots", "mocap_data"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def _errors(robot, targets, position, quaternion, q) -> tuple[float, float]:
    """A trajectory's mean keypoint error (m) and the mean angle (deg) between the `ORIENTED` frames and their
    target rotations, against this checkout's targets (T frames)."""
    model = pinocchio_model(robot)
    data = model.createData()
    qpins = to_pin_q(robot, model, position, quaternion, q)
    ids = [model.getFrameId(robot.frames[k], pin.FrameType.BODY) for k in ORIENTED]
    goal = np.stack([getattr(targets, f"{k}_rot") for k in ORIENTED], axis=1)  # (T, frames, 3, 3)
    angles = []
    for t, qp in enumerate(qpins):
        pin.framesForwardKinematics(model, data, qp)
        angles += [np.linalg.norm(pin.log3(goal[t, k].T @ data.oMf[fid].rotation)) for k, fid in enumerate(ids)]
    return keypoint_errors(task_frame_errors(robot, targets, qpins)).mean, float(np.degrees(np.mean(angles)))


def _before_run(tree: Path, path: Path, first: int, last: int, robot_name: str) -> tuple[dict, dict]:
    """One timed run of the exported revision in `tree`: its own figures and its trajectory (position, quaternion,
    q) and lowest points."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "before.npz"
        env = {**os.environ, "PYTHONPATH": str(tree)}
        res = subprocess.run([sys.executable, "-c", BEFORE_SCRIPT, str(path), str(first), str(last), robot_name,
                              str(out)], check=True, capture_output=True, text=True, env=env, cwd=tmp)
        with np.load(out) as z:
            return json.loads(res.stdout.strip().splitlines()[-1]), {k: z[k] for k in z.files}


def before(tree: Path, path: Path, first: int, last: int, robot, targets) -> dict:
    """The figures of the exported revision in `tree` (see module doc), against this checkout's `targets`."""
    fig, z = _before_run(tree, path, first, last, robot.name)
    fig["shipped_keypoint_error_m"], fig["orientation_error_deg"] = _errors(robot, targets, z["position"],
                                                                           z["quaternion"], z["q"])
    fig["self_collision_frames"] = self_collisions(robot, z["position"], z["quaternion"], z["q"]).frames
    return fig


def _timed_retarget(motion, robot, first: int, last: int, screened: bool = True):
    """This checkout's retarget of frames first..last-1 (unless `screened`, with every row within reach in every
    QP): its wall time (s) and the sequence."""
    factor = constraints.SCREEN_FACTOR
    constraints.SCREEN_FACTOR = factor if screened else constraints.REACH_FACTOR
    try:
        t = time.perf_counter()
        seq = retarget(motion, robot, first, last, check_self_collisions=False)
        return time.perf_counter() - t, seq
    finally:
        constraints.SCREEN_FACTOR = factor


def _rows(motion, robot, first: int, last: int) -> dict:
    """QP rows per frame start (floor pieces and shape pairs) within reach and screened in, and the frames solved
    again for a row the screening left out, in this checkout's retarget of frames first..last-1."""
    start_frame, missed = constraints.FrameConstraints.start_frame, constraints.FrameConstraints.missed
    count = {"frames": 0, "near": 0, "screened": 0}
    solved_again = set()  # the frames (counted from the first start) solved again for a missed row

    def counted_start(frame, *args, **kwargs):
        start_frame(frame, *args, **kwargs)
        count["frames"] += 1
        count["near"] += int(np.isfinite(frame.bound).sum()) + len(frame.near_pairs)
        count["screened"] += int(np.isfinite(frame.floor).sum()) + len(frame.pairs)

    def counted_missed(frame, *args, **kwargs):
        out = missed(frame, *args, **kwargs)
        if out:
            solved_again.add(count["frames"])
        return out

    constraints.FrameConstraints.start_frame, constraints.FrameConstraints.missed = counted_start, counted_missed
    try:
        retarget(motion, robot, first, last, check_self_collisions=False)
    finally:
        constraints.FrameConstraints.start_frame, constraints.FrameConstraints.missed = start_frame, missed
    return {"near": count["near"] / count["frames"], "screened": count["screened"] / count["frames"],
            "missed": len(solved_again)}


def after(motion, robot, first: int, last: int, targets, ablations: bool = True) -> dict:
    """This checkout's figures (without the ablations' keypoint errors unless `ablations`)."""
    seconds, seq = _timed_retarget(motion, robot, first, last)
    report = QualityReport.from_dict(seq.diagnostics)
    below = np.stack([targets.position(k)[:, 2] for k in TASK_FRAMES], axis=1)  # (T, frames) m
    fig = {"deepest_m": report.floor_penetration_max_m, "frames_5mm": report.floor_penetration_frames,
           "keypoint_error_m": report.keypoint_error.mean, "seconds": seconds,
           "self_collision_frames": self_collisions(robot, seq.base.position, seq.base.quaternion_wxyz,
                                                    seq.targets).frames,
           "orientation_error_deg": _errors(robot, targets, seq.base.position, seq.base.quaternion_wxyz,
                                            seq.targets)[1]}
    if ablations:
        earlier = retarget(motion, robot, first, last, check_self_collisions=False, weights=EARLIER_WEIGHTS)
        fig |= {"floor_only_keypoint_error_m": _ablation_keypoint_error(motion, robot, first, last, floor=True),
                "unconstrained_keypoint_error_m": _ablation_keypoint_error(motion, robot, first, last, floor=False),
                "earlier_weights_keypoint_error_m": QualityReport.from_dict(earlier.diagnostics).keypoint_error.mean}
    return fig | {"targets_lowest": {k: float(below[:, i].min()) for i, k in enumerate(TASK_FRAMES)},
                  "targets_below_frames": int((below < -0.005).any(axis=1).sum()),
                  "contact": {k: (c.robot_frames, c.human_frames, c.both_frames, c.approach_speed_max)
                              for k, c in report.floor_contact.items()},
                  "approach_limit": report.max_floor_approach_speed}


def _ablation_keypoint_error(motion, robot, first: int, last: int, floor: bool) -> float:
    """Mean keypoint error (m) of this checkout's IK without self-collision avoidance (every frame keeps no shape
    pairs, and none is solved again for shapes in each other) and, unless `floor`, without the floor either (no
    floor rows, no contact pull, no re-solving)."""
    start_frame, in_floor = constraints.FrameConstraints.start_frame, constraints.FrameConstraints.in_floor
    in_each_other = constraints.FrameConstraints.in_each_other

    def without(frame, *args, **kwargs):
        start_frame(frame, *args, **kwargs)
        frame.pairs, frame.near_pairs, frame._left = frame.pairs[:0], frame.near_pairs[:0], frame._left[:0]  # (none
        # for `missed` to put in)
        if not floor:
            frame.floor[:], frame.bound[:], frame.pull = -np.inf, -np.inf, frame.pull[:0]

    constraints.FrameConstraints.start_frame = without
    constraints.FrameConstraints.in_each_other = lambda frame, data, posture=None: False  # no pairs: nothing to redo
    if not floor:
        constraints.FrameConstraints.in_floor = lambda frame, data, posture=None: False
    try:
        seq = retarget(motion, robot, first, last, check_self_collisions=False)
    finally:
        constraints.FrameConstraints.start_frame, constraints.FrameConstraints.in_floor = start_frame, in_floor
        constraints.FrameConstraints.in_each_other = in_each_other
    return QualityReport.from_dict(seq.diagnostics).keypoint_error.mean


def _row(clip: str, n: int, robot_name: str, b: dict, a: dict) -> str:
    """The table row of one run: before `b`, after `a` (with its ablations where measured)."""
    m = 1000.0
    ablations = (f" (floor only {a['floor_only_keypoint_error_m'] * m:.1f}, neither "
                 f"{a['unconstrained_keypoint_error_m'] * m:.1f}, earlier weights "
                 f"{a['earlier_weights_keypoint_error_m'] * m:.1f})" if "floor_only_keypoint_error_m" in a else "")
    return (f"| {clip} | {robot_name} | before {b['deepest_m'] * m:.1f}, after {a['deepest_m'] * m:.1f} | before "
            f"{b['frames_5mm']}, after {a['frames_5mm']} / {n} | before {b['self_collision_frames']}, after "
            f"{a['self_collision_frames']} | before {b['keypoint_error_m'] * m:.1f} (IK before its lift; "
            f"{b['shipped_keypoint_error_m'] * m:.1f} as shipped, lifted), after {a['keypoint_error_m'] * m:.1f}"
            f"{ablations} | before {b['orientation_error_deg']:.1f}, after {a['orientation_error_deg']:.1f} | "
            f"before {n / b['seconds']:,.0f}, after {n / a['seconds']:,.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=BEFORE, help="git revision to compare with (default %(default)s)")
    parser.add_argument("--repeats", type=int, default=11, help="runs per figure of frames/s (default %(default)s)")
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)),
                        help="the core every run is pinned to (default: the last, %(default)s)")
    args = parser.parse_args()
    os.sched_setaffinity(0, {args.cpu})  # (the revision before runs in a subprocess, which inherits it)
    header = ["| clip, frames | robot | deepest below the floor (mm) | frames > 5 mm | self-collision frames | "
              "keypoint error (mm) | orientation error (deg) | whole retarget frames/s |", "|---" * 8 + "|"]
    rows, more, notes = list(header), list(header), []
    screening = ["| clip, frames | robot | QP rows a frame: within reach / screened in | frames solved again for a "
                 "row left out | whole retarget frames/s: every row / screened |", "|---" * 5 + "|"]
    with tempfile.TemporaryDirectory() as tmp:
        tree = _export(args.before, Path(tmp))
        for clips, table, repeats in ((CLIPS, rows, args.repeats), (MORE_CLIPS, more, 1)):
            for name, first, last in clips:
                path = BVH / name
                if not path.is_file():
                    print(f"{name}: not found in {BVH}, skipped")
                    continue
                motion = load_motion(path)
                n = last - first
                clip = f"{name[:-4]} {first}-{last}"
                for robot_name in ("nao", "h1"):
                    robot = load_robot(robot_name)
                    targets, _ = human_targets(motion, robot, first, last)
                    # the revisions (and this one without screening) take turns, so that all meet the machine's
                    # faster and slower spells
                    issue = clips is CLIPS
                    rounds = [(_before_run(tree, path, first, last, robot_name)[0]["seconds"],
                               _timed_retarget(motion, robot, first, last)[0],
                               _timed_retarget(motion, robot, first, last, screened=False)[0] if issue else np.inf)
                              for _ in range(repeats - 1)]
                    b = before(tree, path, first, last, robot, targets)
                    a = after(motion, robot, first, last, targets, ablations=issue)
                    b["seconds"] = min([b["seconds"]] + [r[0] for r in rounds])
                    a["seconds"] = min([a["seconds"]] + [r[1] for r in rounds])
                    table.append(_row(clip, n, robot_name, b, a))
                    print(table[-1], flush=True)
                    if not issue:
                        continue
                    r = _rows(motion, robot, first, last)
                    every = min([_timed_retarget(motion, robot, first, last, screened=False)[0]]
                                + [x[2] for x in rounds])
                    screening.append(f"| {clip} | {robot_name} | {r['near']:.1f} / {r['screened']:.1f} | "
                                     f"{r['missed']} / {n} | {n / every:,.0f} / {n / a['seconds']:,.0f} |")
                    print(screening[-1], flush=True)
                    notes.append(f"- {clip}, {robot_name}: on the floor, robot/human (both) frames and fastest speed "
                                 "into it (m/s): " + ", ".join(f"{k} {r}/{h} ({both}) {v:.2f}" for k, (r, h, both, v)
                                                              in a["contact"].items())
                                 + f"; limit {a['approach_limit']:.2f} m/s. Lowest target (mm): " + ", ".join(
                                     f"{k} {z * 1000:.0f}" for k, z in a["targets_lowest"].items())
                                 + f"; frames with a target more than 5 mm below the floor: "
                                   f"{a['targets_below_frames']}")
                if clips is CLIPS:
                    g = GMR[name]
                    rows.append(f"| {clip} | GMR on the G1 | {g['deepest_mm']} | {g['frames_5mm']} | — | — | — | "
                                f"{g['fps']} |")
    text = "\n".join([
        "# Retargeting with the floor and the robot's own body in the IK, measured", "",
        f"Written by `benchmarks/bench_retarget_floor.py` (before: revision {args.before}, which lifted the robot "
        "after the IK; GMR's figures from shared/anchors.md). Keypoint error: mean distance of the pelvis, head, "
        "hand and foot frames to their targets; \"floor only\": this checkout's IK without self-collision "
        "avoidance; \"neither\": without the floor either; \"earlier weights\": this checkout's IK with the task "
        "weights it had before (hands 3, head 1, foot orientation 1, posture 0.05). Orientation error: mean angle of "
        "the pelvis, torso and feet to their target rotations. Frames/s: the whole retarget on one core (every run "
        f"pinned to CPU {args.cpu}: this machine's cores run it at different speeds), best of {args.repeats} runs, "
        "before and after taking turns.", "", *rows, "", *notes, "",
        "## Screening the QP's rows", "",
        "Rows (floor pieces and shape pairs) within reach of their bound at a frame's start, and those that start in "
        "its QP (within half the approach speed times the frame time, or twice the last frame's closing); a row left "
        "out whose bound the frame's end misses (a floor piece by more than 1 % of a frame's approach, a pair by more "
        "than 1 mm) is put in and the frame solved again. Frames/s: the "
        "same checkout with every row within reach in every QP, and screened (the default), best of "
        f"{args.repeats} runs taking turns with the others.", "", *screening, "",
        "## Beyond the issue's frames", "",
        "The other LAFAN1 clips, one run each (frames/s of a single run; no ablations):", "", *more, ""])
    print(text)
    write_text_atomic(DOC, text)
    print(f"wrote {DOC}")


if __name__ == "__main__":
    sys.exit(main())
