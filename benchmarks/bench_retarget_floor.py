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
no shape pairs kept) and with neither (no floor rows either), and how far the targets themselves lie below the
floor (the lowest target of each task frame; the frames with a target more than 5 mm below it), which no posture
that stays above the floor can reach.

Frames/s are the best of `--repeats` runs (the machine's speed drifts between runs). Writes docs/retarget_floor.md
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

import retarget.retargeting.constraints as constraints
from retarget.io import write_text_atomic
from retarget.mocap.motion import load_motion
from retarget.retargeting.pipeline import retarget
from retarget.retargeting.quality import TASK_FRAMES, QualityReport, keypoint_errors
from retarget.retargeting.targets import human_targets
from retarget.robots.geometry import self_collisions
from retarget.robots.model import load_robot
from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q

ROOT = Path(__file__).resolve().parents[1]
BVH = ROOT.parent / "shared" / "data" / "bvh"
CLIPS = (("lafan1_pushAndFall1_subject1.bvh", 1500, 2500), ("lafan1_fallAndGetUp1_subject4.bvh", 0, 2000))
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
path, first, last, robot_name, out = sys.argv[1:6]  # then the number of runs
motion, robot = load_motion(path), load_robot(robot_name)
seconds = []
for _ in range(int(sys.argv[6])):
    t = time.perf_counter()
    seq = pl.retarget(motion, robot, int(first), int(last), check_self_collisions=False)
    seconds.append(time.perf_counter() - t)
low = lowest[-1]
np.savez(out, position=seq.base.position, quaternion=seq.base.quaternion_wxyz, q=seq.targets, low=low)
print(json.dumps({"deepest_m": float(max(0.0, -low.min())), "frames_5mm": int((low < -0.005).sum()),
                  "keypoint_error_m": seq.diagnostics["keypoint_error_m"]["mean"], "seconds": min(seconds)}))
"""


def _export(rev: str, folder: Path) -> Path:
    """The package, robots and shipped clips of revision `rev`, exported into `folder`."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "retarget", "robots", "mocap_data"],
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def _keypoint_error(robot, motion, first: int, last: int, position, quaternion, q) -> float:
    """Mean keypoint error (m) of a trajectory against this checkout's targets."""
    targets, _ = human_targets(motion, robot, first, last)
    model = pinocchio_model(robot)
    return keypoint_errors(robot, targets, to_pin_q(robot, model, position, quaternion, q)).mean


def before(tree: Path, path: Path, first: int, last: int, robot_name: str, motion, repeats: int) -> dict:
    """The figures of the exported revision in `tree` (see module doc)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "before.npz"
        env = {**os.environ, "PYTHONPATH": str(tree)}
        res = subprocess.run([sys.executable, "-c", BEFORE_SCRIPT, str(path), str(first), str(last), robot_name,
                              str(out), str(repeats)], check=True, capture_output=True, text=True, env=env, cwd=tmp)
        fig = json.loads(res.stdout.strip().splitlines()[-1])
        z = np.load(out)
        robot = load_robot(robot_name)
        fig["shipped_keypoint_error_m"] = _keypoint_error(robot, motion, first, last, z["position"],
                                                          z["quaternion"], z["q"])
        fig["self_collision_frames"] = self_collisions(robot, z["position"], z["quaternion"], z["q"]).frames
    return fig


def after(path: Path, first: int, last: int, robot_name: str, motion, repeats: int) -> dict:
    """This checkout's figures."""
    robot = load_robot(robot_name)
    seconds = []
    for _ in range(repeats):
        t = time.perf_counter()
        seq = retarget(motion, robot, first, last, check_self_collisions=False)
        seconds.append(time.perf_counter() - t)
    report = QualityReport.from_dict(seq.diagnostics)
    targets, _ = human_targets(motion, robot, first, last)
    below = np.stack([targets.position(k)[:, 2] for k in TASK_FRAMES], axis=1)  # (T, frames) m
    return {"deepest_m": report.floor_penetration_max_m, "frames_5mm": report.floor_penetration_frames,
            "keypoint_error_m": report.keypoint_error.mean, "seconds": min(seconds),
            "self_collision_frames": self_collisions(robot, seq.base.position, seq.base.quaternion_wxyz,
                                                     seq.targets).frames,
            "floor_only_keypoint_error_m": _ablation_keypoint_error(motion, robot, first, last, floor=True),
            "unconstrained_keypoint_error_m": _ablation_keypoint_error(motion, robot, first, last, floor=False),
            "targets_lowest": {k: float(below[:, i].min()) for i, k in enumerate(TASK_FRAMES)},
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
        frame.pairs = frame.pairs[:0]
        if not floor:
            frame.floor[:], frame.pull = -np.inf, frame.pull[:0]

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=BEFORE, help="git revision to compare with (default %(default)s)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per figure of frames/s (default %(default)s)")
    args = parser.parse_args()
    rows = ["| clip, frames | robot | deepest below the floor (mm) | frames > 5 mm | self-collision frames | "
            "keypoint error (mm) | whole retarget frames/s |", "|---|---|---|---|---|---|---|"]
    notes = []
    with tempfile.TemporaryDirectory() as tmp:
        tree = _export(args.before, Path(tmp))
        for name, first, last in CLIPS:
            path = BVH / name
            if not path.is_file():
                print(f"{name}: not found in {BVH}, skipped")
                continue
            motion = load_motion(path)
            n = last - first
            for robot_name in ("nao", "h1"):
                b = before(tree, path, first, last, robot_name, motion, args.repeats)
                a = after(path, first, last, robot_name, motion, args.repeats)
                shipped = b["shipped_keypoint_error_m"] * 1000
                clip = f"{name[:-4]} {first}-{last}"
                rows.append(f"| {clip} | {robot_name} | before {b['deepest_m'] * 1000:.1f}, after "
                            f"{a['deepest_m'] * 1000:.1f} | before {b['frames_5mm']}, after {a['frames_5mm']} / {n} | "
                            f"before {b['self_collision_frames']}, after {a['self_collision_frames']} | before "
                            f"{b['keypoint_error_m'] * 1000:.1f} (IK before its lift; {shipped:.1f} as shipped, "
                            f"lifted), after {a['keypoint_error_m'] * 1000:.1f} (floor only "
                            f"{a['floor_only_keypoint_error_m'] * 1000:.1f}, neither "
                            f"{a['unconstrained_keypoint_error_m'] * 1000:.1f}) | before {n / b['seconds']:,.0f}, "
                            f"after {n / a['seconds']:,.0f} |")
                notes.append(f"- {clip}, {robot_name}: on the floor, robot/human (both) frames and fastest speed "
                             "into it (m/s): " + ", ".join(f"{k} {r}/{h} ({both}) {v:.2f}" for k, (r, h, both, v)
                                                          in a["contact"].items())
                             + f"; limit {a['approach_limit']:.2f} m/s. Lowest target (mm): " + ", ".join(
                                 f"{k} {z * 1000:.0f}" for k, z in a["targets_lowest"].items())
                             + f"; frames with a target more than 5 mm below the floor: {a['targets_below_frames']}")
            g = GMR[name]
            rows.append(f"| {name[:-4]} {first}-{last} | GMR on the G1 | {g['deepest_mm']} | {g['frames_5mm']} | — | "
                        f"— | {g['fps']} |")
    text = "\n".join([
        "# Retargeting with the floor and the robot's own body in the IK, measured", "",
        f"Written by `benchmarks/bench_retarget_floor.py` (before: revision {args.before}, which lifted the robot "
        "after the IK; GMR's figures from shared/anchors.md). Keypoint error: mean distance of the pelvis, head, "
        "hand and foot frames to their targets; \"floor only\": this checkout's IK without self-collision "
        "avoidance; \"neither\": without the floor either. Frames/s: the whole retarget on one core, best of "
        f"{args.repeats} runs.", "", *rows, "", *notes, ""])
    print(text)
    write_text_atomic(DOC, text)
    print(f"wrote {DOC}")


if __name__ == "__main__":
    sys.exit(main())
