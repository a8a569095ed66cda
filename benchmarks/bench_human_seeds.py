"""Human falls as seeds, measured: every fall `find_falls` finds in the BVH files of mocap_data/ and of the test data
(../shared/data/bvh, read there, never copied: LAFAN1 is not shipped), retargeted onto each robot, simulated pushed
in the human fall's direction (`scenario("push-<direction>")`, the retargeted torso's tilt direction on the floor at the
end, `fall_direction`) and scored, against no reaction (hold) and the best strategy start
(`retarget.design.strategies.strategy_seeds`, best by `fall_key`: constraints first, then f*). Prints a row per fall
and writes docs/human_seeds.md and docs/human_seeds.json (with versions and the inputs' SHA-256).

    python benchmarks/bench_human_seeds.py                  # the NAO and the H1
    python benchmarks/bench_human_seeds.py --robot nao      # the NAO only
    python benchmarks/bench_human_seeds.py --output /tmp/x  # /tmp/x.md and /tmp/x.json instead of docs/
    python benchmarks/bench_human_seeds.py --clip cmu_90_16_fall_on_face_crop_120fps.bvh  # one file
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path

import numpy as np
from bench_common import commit
from scipy.spatial.transform import Rotation

from retarget.conventions import quat_wxyz
from retarget.damage.evaluate import ScoredFall, evaluate_named
from retarget.damage.feasibility import fall_key
from retarget.design.strategies import strategy_seeds
from retarget.detector import tilt_direction_deg
from retarget.io import provenance, write_json_atomic, write_text_atomic
from retarget.mocap.falls import find_falls
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import MOCAP_DIR
from retarget.retargeting.pipeline import retarget_fall, sequence_frame_poses
from retarget.robots.model import Robot, load_robot
from retarget.sequence import FallSequence
from retarget.sim.scenarios import DIRECTIONS, scenario

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "bvh"
OUTPUT = ROOT / "docs" / "human_seeds"
ROBOTS = ("nao", "h1")
FORMAT = "retarget-bench-human-seeds/1"


def clips() -> list[Path]:
    """The BVH files of mocap_data/ and of the test data, each content once (the CMU clip is in both)."""
    seen: set[str] = set()
    out = []
    for path in sorted(MOCAP_DIR.glob("*.bvh")) + sorted(SHARED.glob("*.bvh")):
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        if digest not in seen:
            seen.add(digest)
            out.append(path)
    return out


def fall_direction(robot: Robot, seq: FallSequence) -> str:
    """The `DIRECTIONS` name closest to the retargeted torso's tilt direction (`tilt_direction_deg`: 0 front, 90 left,
    180 back, -90 right, in the torso's own heading) at the sequence's last frame, the body on the floor: prone is a
    fall to the front, supine one to the back, whichever way the body turned on the way (the CMU dive twists; the
    breakfall's squat leans forward before it rolls back)."""
    rot = sequence_frame_poses(robot, seq, ("torso",))[1][-1, 0]
    a = np.radians(tilt_direction_deg(quat_wxyz(Rotation.from_matrix(rot))))
    return max(DIRECTIONS, key=lambda d: float(np.dot(DIRECTIONS[d], (np.cos(a), np.sin(a)))))


def f_star(fall: ScoredFall) -> float | None:
    """A scored fall's f* (None where it was not scored: diverged, no fall)."""
    d = fall.damage
    return d.objective_unit_free if d.status == "ok" else None


def ratio(reference: float | None, f: float | None) -> float | None:
    """reference / f (above 1: f is less damage), None where either was not scored."""
    return None if reference is None or not f else reference / f


def references(robot: Robot, direction: str) -> dict:
    """No reaction's and the best strategy start's scored falls pushed towards `direction`."""
    scen = scenario(f"push-{direction}")
    scored = {name: evaluate_named(robot, scen, seq) for name, seq in strategy_seeds(robot, direction).items()}
    best = min(scored, key=lambda name: fall_key(scored[name].damage))
    return {"hold": evaluate_named(robot, scen, "hold"), "best": best, "best_fall": scored[best]}


def measure(robot: Robot, path: Path, refs: dict) -> list[dict]:
    """One row per fall of the clip: the human fall, the part of it retargeted, the scored robot fall and its ratios
    f*(no reaction) / f* and f*(best strategy) / f* (above 1: less damage than that)."""
    motion = load_motion(path)
    rows = []
    for fall in find_falls(motion):
        t0 = time.perf_counter()
        run = retarget_fall(motion, robot, fall_index=fall.index, check_self_collisions=False)
        direction = fall_direction(robot, run.sequence)
        if direction not in refs:
            refs[direction] = references(robot, direction)
        ref = refs[direction]
        scored = evaluate_named(robot, scenario(f"push-{direction}"), run.sequence)
        f = f_star(scored)
        hold, best = f_star(ref["hold"]), f_star(ref["best_fall"])
        feas = scored.damage.feasibility
        rows.append({
            "robot": robot.name, "file": path.name, "fall": fall.index, "onset_s": round(fall.onset_s, 3),
            "impact_s": round(fall.impact_s, 3), "end_s": round(fall.end_s, 3),
            "used_s": [round(run.first * motion.frame_time, 3), round((run.last - 1) * motion.frame_time, 3)],
            "robot_s": round(run.sequence.duration, 3), "direction": direction, "status": scored.damage.status,
            "feasible": None if feas is None else bool(feas.feasible),
            "violation": None if feas is None else round(float(feas.violation), 4), "f_star": f,
            "ratio_to_hold": ratio(hold, f), "best_strategy": ref["best"], "ratio_to_best": ratio(best, f),
            "seconds": round(time.perf_counter() - t0, 1)})
        print(_row(rows[-1]), flush=True)
    return rows


def _figure(x: float | None, digits: int) -> str:
    return "—" if x is None else f"{x:.{digits}f}"


def _row(r: dict) -> str:
    feasible = {None: "—", True: "yes", False: "no"}[r["feasible"]]
    return (f"| {r['robot']} | {r['file']} | {r['fall']} | {r['onset_s']:.2f} | {r['impact_s']:.2f} | "
            f"{r['used_s'][0]:.2f}–{r['used_s'][1]:.2f} | {r['direction']} | {feasible} | "
            f"{_figure(r['violation'], 2)} | {_figure(r['f_star'], 3)} | "
            f"{_figure(r['ratio_to_hold'], 2)} | {_figure(r['ratio_to_best'], 2)} ({r['best_strategy']}) |")


def summary(rows: list[dict], robot: str) -> str:
    """Median ratios and the count of falls that beat no reaction and the best strategy, for one robot."""
    own = [r for r in rows if r["robot"] == robot]
    if not own:
        return f"- {robot}: no fall measured"
    hold = [r["ratio_to_hold"] for r in own if r["ratio_to_hold"] is not None]
    best = [r["ratio_to_best"] for r in own if r["ratio_to_best"] is not None]
    return (f"- {robot}: {len(own)} falls, {sum(bool(r['feasible']) for r in own)} feasible; f*(no reaction) / f* "
            f"median {np.median(hold):.2f} (above 1 in {sum(x > 1 for x in hold)}); f*(best strategy) / f* median "
            f"{np.median(best):.2f} (above 1 in {sum(x > 1 for x in best)})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", action="append", choices=ROBOTS, help="robot (repeat; default: all)")
    parser.add_argument("--clip", action="append", help="only this file name (repeat; default: every file)")
    parser.add_argument("--output", type=Path, default=OUTPUT, help="output path without suffix (.md and .json)")
    args = parser.parse_args()
    start = time.perf_counter()
    files = [p for p in clips() if not args.clip or p.name in args.clip]
    head = ["| robot | file | fall | onset s | impact s | clip span used s | direction | feasible | violation | f* | "
            "f*(no reaction) / f* | f*(best strategy) / f* |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    print("\n".join(head), flush=True)
    rows: list[dict] = []
    for name in args.robot or ROBOTS:
        robot = load_robot(name)
        refs: dict = {}
        for path in files:
            rows += measure(robot, path, refs)
    took = time.perf_counter() - start
    robots = sorted({r["robot"] for r in rows}, key=ROBOTS.index)
    page = [
        "# Human falls as seeds, measured",
        "",
        "Written by `python benchmarks/bench_human_seeds.py`. Every fall `retarget.mocap.falls.find_falls` finds in "
        "the BVH files of mocap_data/ and of the test data (LAFAN1, not shipped), retargeted (`retarget_fall`, the "
        "clip span used as the sequence's provenance `human_fall` gives it), simulated pushed in the human fall's "
        "direction (default push, hard floor) and scored against no reaction and the best strategy start "
        "(`strategy_seeds`, best by constraints first, then f*).",
        f"Commit {commit()}; {took:.0f} s on this machine.",
        "",
        "f* is the unit-free damage (lower is less damage); a ratio above 1 is less damage than that reference. A "
        "fall is feasible when it keeps every constraint; the violation is their unit-free sum (falls rank by it "
        "first). The clip span used runs from the fall's reaction frame (where the human's trunk would fire the "
        "robot's detector, plus its latency) to its end.",
        "",
        *head,
        *(_row(r) for r in rows),
        "",
        *(summary(rows, name) for name in robots),
        "",
    ]
    args.output.parent.mkdir(parents=True, exist_ok=True)
    md, js = args.output.with_suffix(".md"), args.output.with_suffix(".json")
    write_text_atomic(md, "\n".join(page))
    prov = provenance({p.name: p for p in files}, robots=robots, commit=commit(), seconds=round(took, 1))
    write_json_atomic(js, {"format": FORMAT, "provenance": prov, "rows": rows})
    print("\n" + "\n".join(summary(rows, name) for name in robots))
    print(f"\n{took:.0f} s; written {md} and {js.name}", file=sys.stderr)


if __name__ == "__main__":
    main()
