"""The interactive fall designer's state and actions (the web app in `retarget.designer.webapp` serves them).

A design is a list of keyframes: times (K,) s from the reaction's start, strictly increasing from 0, and joint
targets (K, n) rad in the robot's joint order; the robot moves linearly between keyframes, rate-limited by its
servos as in every simulation. Until its keyframes are edited, a design started from a file is that file: a run
plays the file's own frames (and its stiffness timeline), not the keyframes found in it, exactly as `retarget
score` plays the file. Once edited, a run plays the keyframes. Either way the sequence goes through the file
format first (`current_sequence`), so the page's numbers are those of `retarget score` on the saved file.

The damage panel (`run`) leads as `retarget score` does: the unit-free f* and its ratio f*(no reaction) / f*
(> 1: less damage than no reaction), which constraints hold (`retarget.damage.feasibility`), the verdict in
words (`retarget.reports.verdict_text.verdict_lines`, the lines `retarget score` prints); then the paper's f and
f(no reaction) / f, the measures and the joint impulses.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from retarget.damage.evaluate import ScoredFall, evaluate_named
from retarget.damage.feasibility import CONSTRAINTS, compare_falls
from retarget.damage.measures import MEASURES
from retarget.damage.report import DamageReport
from retarget.errors import RetargetError, warn
from retarget.library.export import export_sequence
from retarget.library.library import load_library, replace_fall, save_library
from retarget.reports.terms import CONSTRAINT_NAMES, HEADLINE, ratio
from retarget.reports.verdict_text import verdict_lines
from retarget.robots.meshes import convex_hull
from retarget.robots.model import LOADS, Robot
from retarget.robots.mujoco_model import KIND_OF_GEOM, MjIndex, standing_state
from retarget.sequence import (
    FallSequence,
    extract_keyframes,
    keyframe_sequence,
    save_sequence,
    sequence_from_dict,
    sequence_to_dict,
)
from retarget.sim.result import SimResult
from retarget.sim.rollout import SETTLE_AFTER_SEQUENCE, scenario_model
from retarget.sim.scenarios import MAX_STEPS, SCENARIOS, Scenario, scenario

PLAYBACK_FPS = 60.0  # frames/s of the poses sent for playback
BUDGET_RANGE = (10, 100_000)  # evaluations the page may ask of the optimizer
DESIGNER_START = "yours"  # the name of the design handed to the search among its starts
RANGE_TOL = 1e-9  # rad: a value this far outside a joint's range still counts as inside (float round-off)
MAX_KEYFRAMES = 1000  # keyframes of a design: far more than a fall needs, and within the server's MAX_BODY
MAX_FRAMES = 10_000  # frames of a sequence without keyframes that the designer finds keyframes in (about 2 s)
RUN_LABEL = "sequence"  # a run's label in its verdict: the one `retarget score` gives the file it scores
# per constraint (`retarget.damage.feasibility.CONSTRAINTS`): the panel's row name, and the field of
# `Feasibility.as_dict` holding its excess over the limit with that excess's unit
CONSTRAINT_ROWS = {"valuable_speed": ("valuable parts' speed on the ground", "valuable_speed_excess_m_s", "m/s"),
                   "impact_speed": ("impact speeds", "impact_speed_excess_m_s", "m/s"),
                   "joint_range": ("joint ranges", "joint_range_excess_rad", "rad"),
                   "limit_torque": ("torque on a range limit", "limit_torque_excess_N_m", "N m"),
                   "overload": ("time held over the rating", "overload_s", "s")}


@dataclass(frozen=True)
class Start:
    """The sequence a design started from (its times from 0 s, its keyframes those the design shows) and the
    design's keyframes as first read from it: times (K,) s, targets (K, n) rad. While the design's keyframes are
    these, a run plays `sequence` itself, as `retarget score` plays its file."""

    sequence: FallSequence
    times: np.ndarray
    targets: np.ndarray


@dataclass
class Session:
    """One designer session: the robot, the current keyframes, the scenario, the output folder, the sequence
    started from (`start`; None: the keyframes are the design), the last two runs' damage summaries, and a lock
    (the web server is threaded)."""

    robot: Robot
    times: np.ndarray  # (K,) s
    targets: np.ndarray  # (K, n) rad
    scen: Scenario
    out: Path
    provenance: dict = field(default_factory=dict)
    start: Start | None = None
    runs: list[dict] = field(default_factory=list)  # damage summaries, newest last (at most 2 kept)
    last_damage: DamageReport | None = None  # the newest run's report (to rank the next run against)
    baselines: dict = field(default_factory=dict)  # scenario key -> the no-reaction fall (ScoredFall)
    optimizer: dict = field(default_factory=lambda: {"state": "idle"})
    lock: threading.RLock = field(default_factory=threading.RLock)
    library: Path | None = None  # a fall library file being edited (`open_library`)
    library_fall: str | None = None  # the library's fall being designed


def new_session(robot: Robot, seq: FallSequence, scen: Scenario, out: str | Path) -> Session:
    """A session editing the keyframes of `seq` (its own keyframes, or ones found within 0.05 rad in at most
    MAX_FRAMES frames), playing `seq` itself until they are edited (`Start`); keyframes the page could neither
    show nor keep are refused (`checked_keyframes`, `check_span`)."""
    if seq.robot != robot.name:
        raise RetargetError(f"the sequence is for robot {seq.robot!r}, not {robot.name!r}",
                            fix=f"start the designer with --robot {seq.robot}, or retarget the fall onto {robot.name}")
    if len(seq.keyframes) < 2 and len(seq.times) > MAX_FRAMES:
        raise RetargetError(f"the sequence has {len(seq.times)} frames and no keyframes: the designer finds "
                            f"keyframes in at most {MAX_FRAMES} frames", where="keyframes",
                            fix='list its keyframes in the file ("keyframes": frame indices from 0 to the last), '
                                "or give a shorter sequence")
    if seq.stiffness is not None:
        warn("the sequence's stiffness timeline is left out once a keyframe is edited: the designer edits joint "
             "targets at the robot's fall gains (unedited, the file plays as it is, timeline included)",
             where="stiffness", fix="score the file itself (retarget score) to include it in an edited fall")
    keys = seq.keyframes if len(seq.keyframes) >= 2 else extract_keyframes(seq)
    seq = replace(seq, times=seq.times - seq.times[0], keyframes=tuple(keys))
    ks = keyframe_sequence(seq, keys)
    t, q = checked_keyframes(robot, ks.times, ks.for_robot(robot.joint_names),
                             fix="bring the joint inside its range in the file (the robot cannot reach the value)")
    check_span(scen, t)
    return Session(robot, t, q, scen, Path(out), dict(seq.provenance), Start(seq, t, q))


def edited(s: Session) -> bool:
    """Whether the design's keyframes differ from those read from the sequence it started from (True where it
    started from none)."""
    st = s.start
    return st is None or not (np.array_equal(s.times, st.times) and np.array_equal(s.targets, st.targets))


def current_sequence(s: Session) -> FallSequence:
    """The sequence a run plays, exactly as its saved file will read back: the sequence started from, unchanged
    (all its frames, its stiffness timeline), while the keyframes are unedited; else the keyframes."""
    prov = {**s.provenance, "edited_with": "retarget design"}
    if edited(s):
        seq = FallSequence(s.robot.name, s.robot.joint_names, s.times, s.targets, tuple(range(len(s.times))), prov,
                           {})
    else:
        seq = replace(s.start.sequence, provenance=prov)
    return sequence_from_dict(sequence_to_dict(seq))


def plays(s: Session) -> dict[str, Any]:
    """What a run of the design plays: "edited" (bool), "frames" (of the sequence played), "keyframes" (shown),
    and "text", one line for the page."""
    with s.lock:
        is_edited, k = edited(s), len(s.times)
        frames = k if is_edited else len(s.start.sequence.times)
    if is_edited:
        text = f"plays your {k} keyframes, linear between them"
    elif frames == k:
        text = f"plays the file as retarget score does (its {frames} frames are the keyframes)"
    else:
        text = f"plays the file's {frames} frames as retarget score does; an edit plays the {k} keyframes instead"
    return {"edited": is_edited, "frames": frames, "keyframes": k, "text": text}


def robot_description(s: Session) -> dict[str, Any]:
    """What the page needs to draw and edit the robot: joints (ranges, speed limits, couplings), shapes (type,
    MuJoCo size m, body; a mesh also its convex hull, vertices m in the geom's frame and counter-clockwise triangles),
    valuable-part shapes, scenarios."""
    r = s.robot
    model = scenario_model(r, s.scen)
    followers = dict(r.couplings)
    joints = [{"name": j.name, "lower": j.lower, "upper": j.upper, "velocity": sv.speed_limit,
               "follows": followers.get(j.name)} for j, sv in zip(r.joints, r.servos)]
    valuable = {p.link for p in r.valuable_parts}
    geoms = []
    for g in _robot_geoms(model):
        body = model.body(model.geom_bodyid[g]).name
        geoms.append({"type": KIND_OF_GEOM[int(model.geom_type[g])], "size": model.geom_size[g].tolist(),
                      "body": body, "valuable": body in valuable, **_hull(model, g)})
    return {"robot": r.name, "description": r.description, "joints": joints, "geoms": geoms,
            "valuable_parts": [{"name": p.name, "link": p.link, "what": p.what} for p in r.valuable_parts],
            "scenarios": list(SCENARIOS), "loads": list(LOADS)}


def _hull(model: mujoco.MjModel, g: int) -> dict[str, list]:
    """A mesh geom's convex hull for drawing, {"vertices": (K, 3) m in the geom's frame, "faces": (F, 3) indices};
    nothing for other geoms."""
    mesh = int(model.geom_dataid[g])
    if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or mesh < 0:
        return {}
    start = int(model.mesh_vertadr[mesh])
    verts, faces = convex_hull(model.mesh_vert[start:start + int(model.mesh_vertnum[mesh])].astype(float))
    return {"vertices": verts.round(5).tolist(), "faces": faces.tolist()}


def _robot_geoms(model: mujoco.MjModel) -> list[int]:
    """Ids of the robot's shapes (every geom but the floor)."""
    floor = model.geom("floor").id
    return [g for g in range(model.ngeom) if g != floor]


def _poses(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int]) -> list[list[float]]:
    """Per robot geom its world position (3) and rotation matrix (9, row-major): 12 numbers, rounded to 0.1 mm."""
    return np.concatenate([data.geom_xpos[geoms], data.geom_xmat[geoms]], axis=1).round(5).tolist()


def posture(s: Session, q: np.ndarray) -> list[list[float]]:
    """Shape poses of the robot in posture q (n,) rad, its base upright as when standing and lowered or raised
    so that its lowest shape touches the floor."""
    from retarget.robots.geometry import lowest_points
    from retarget.robots.pinocchio_model import pinocchio_model, to_pin_q

    r = s.robot
    model = scenario_model(r, s.scen)
    data = standing_state(model, r)
    data.qpos[MjIndex.of(model, r).qpos] = q
    base = data.qpos[:3].copy()
    base[2] -= lowest_points(r, to_pin_q(r, pinocchio_model(r), base, data.qpos[3:7], np.asarray(q))[None])[0]
    data.qpos[:3] = base
    mujoco.mj_kinematics(model, data)
    return _poses(model, data, _robot_geoms(model))


def playback(result: SimResult, fps: float = PLAYBACK_FPS) -> dict[str, Any]:
    """Times (F,) s and shape poses (F, ngeom, 12) of a simulated fall, sampled at `fps`."""
    model = result.model
    data = mujoco.MjData(model)
    geoms = _robot_geoms(model)
    if not len(result.times):
        return {"times": [], "poses": []}
    step = max(1, int(round(1.0 / (fps * result.meta["timestep_s"]))))
    rows = np.arange(0, len(result.times), step)
    frames = []
    for k in rows:
        data.qpos[:] = result.state_qpos[k]
        mujoco.mj_kinematics(model, data)
        frames.append(_poses(model, data, geoms))
    return {"times": result.times[rows].round(6).tolist(), "poses": frames}


def checked_keyframes(r: Robot, times: Any, targets: Any,
                      fix: str = "move the slider back inside the joint's range") -> tuple[np.ndarray, np.ndarray]:
    """Keyframe times (K,) s and joint targets (K, n) rad as arrays, after checking them: times strictly
    increasing from 0, 2 <= K <= MAX_KEYFRAMES; targets finite and inside each joint's range (within RANGE_TOL;
    `fix` says how to mend one that is not), clipped onto it, coupled joints following their leader."""
    try:
        t = np.asarray(times, dtype=float)
        q = np.array(targets, dtype=float)
    except (TypeError, ValueError):
        raise RetargetError("keyframe times and joint values must be numbers") from None
    if t.ndim != 1 or len(t) < 2:
        raise RetargetError("a fall needs at least 2 keyframes", fix="add a keyframe before removing this one")
    if len(t) > MAX_KEYFRAMES:
        raise RetargetError(f"the design has {len(t)} keyframes (the designer edits at most {MAX_KEYFRAMES})",
                            fix="use fewer keyframes: a fall needs a few dozen at most")
    if q.shape != (len(t), r.n):
        raise RetargetError(f"expected {len(t)} keyframes of {r.n} joint values, got shape {list(q.shape)}")
    if not (np.isfinite(t).all() and np.isfinite(q).all()):
        raise RetargetError("keyframe times and joint values must be finite numbers")
    if abs(t[0]) > 1e-9:
        raise RetargetError(f"the first keyframe must be at 0 s (the reaction's start), not {t[0]:.3f} s",
                            where="keyframe 1")
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if len(bad):
        k = int(bad[0]) + 1
        raise RetargetError(f"keyframe {k + 1} at {t[k]:.3f} s is not after keyframe {k} at {t[k - 1]:.3f} s",
                            where=f"keyframe {k + 1}", fix="keyframe times must increase")
    outside = np.argwhere((q < r.lower - RANGE_TOL) | (q > r.upper + RANGE_TOL))
    if len(outside):
        k, j = map(int, outside[0])
        raise RetargetError(
            f"{r.joint_names[j]} = {np.degrees(q[k, j]):.2f}° is outside its range "
            f"[{np.degrees(r.lower[j]):.2f}°, {np.degrees(r.upper[j]):.2f}°]", where=f"keyframe {k + 1}", fix=fix)
    q = np.clip(q, r.lower, r.upper)
    for follower, leader in r.couplings:
        q[:, r.index(follower)] = q[:, r.index(leader)]
    return t, q


def check_span(scen: Scenario, times: np.ndarray) -> None:
    """Refuse keyframe times (K,) s whose last lies beyond what a run of `scen` simulates (MAX_STEPS steps of its
    time step, SETTLE_AFTER_SEQUENCE s of them after the last keyframe): the page would show keyframes that no
    run plays."""
    last = MAX_STEPS * scen.timestep - SETTLE_AFTER_SEQUENCE
    if times[-1] > last + 1e-9:
        raise RetargetError(f"keyframe {len(times)} at {times[-1]:.6g} s is after the last time a run simulates "
                            f"({last:g} s at the time step {scen.timestep:g} s)", where=f"keyframe {len(times)}",
                            fix=f"end the fall by {last:g} s")


def set_keyframes(s: Session, times: list[float], targets: list[list[float]]) -> None:
    """Replace the keyframes after checking them (`checked_keyframes`, `check_span`): times (K,) s strictly
    increasing from 0, 2 <= K <= MAX_KEYFRAMES, the last within a run's span; targets (K, n) rad finite and
    inside each joint's range; coupled joints follow their leader."""
    t, q = checked_keyframes(s.robot, times, targets)
    check_span(s.scen, t)
    with s.lock:
        s.times, s.targets = t, q


def set_scenario(s: Session, name: str, push_speed: float | None = None, friction: float | None = None) -> None:
    """Switch to a named scenario (push strength m/s, floor friction optional), keeping the session's floor type,
    time step, simulated span and control period."""
    if push_speed is not None and not 0 < push_speed <= 5:
        raise RetargetError(f"push speed {push_speed} m/s is out of range", fix="use a speed in (0, 5] m/s")
    if friction is not None and not 0 < friction <= 3:
        raise RetargetError(f"floor friction {friction} is out of range", fix="use a friction in (0, 3]")
    new = scenario(name, speed=push_speed, friction=friction, floor=s.scen.floor, timestep=s.scen.timestep,
                   after=s.scen.after, control_period=s.scen.control_period)
    with s.lock:
        s.scen = new


def summary(d: DamageReport, robot: Robot) -> dict[str, Any]:
    """The damage panel's numbers: the report's own dictionary (`DamageReport.as_dict`: status, the objectives
    f* and f, feasibility, first contact and its speed, impacts, valuable-part contacts, flags, measures), with
    per constraint its row (`constraint_rows`), per joint the four impulses, the loads over threshold and the
    α-weighted maximum, and the three worst joints."""
    out = d.as_dict()
    out["measures"] = [{"name": k, "value": v["value"], "unit": v["unit"],
                        "description": MEASURES[k].description if k in MEASURES else ""}
                       for k, v in out["measures"].items()]
    out["constraints"] = constraint_rows(out["feasibility"])
    if d.status != "ok":
        out["joints"] = []
        return out
    thr = robot.thresholds()
    alpha = np.asarray(d.params["alpha"])
    weighted = d.impulses * alpha  # the objective's per-load weighting
    out["joints"] = [{"name": j, "impulses": dict(zip(LOADS, map(float, row))),
                      "over": [k for k, load in enumerate(LOADS) if row[k] > thr[i, k]],
                      "weighted_max": float(weighted[i].max())}
                     for i, (j, row) in enumerate(zip(d.joints, d.impulses))]
    out["worst_joints"] = [d.joints[i] for i in np.argsort(-weighted.max(axis=1))[:3]]
    return out


def constraint_rows(feasibility: dict | None) -> list[dict[str, Any]]:
    """Per constraint (`retarget.damage.feasibility.CONSTRAINTS` order) of a fall's `Feasibility.as_dict` (None:
    not scored, no rows): "key", "name" (the panel's row), "holds" (bool), "excess" over its limit in "unit"
    (m/s, rad or N m; 0 where it holds), "broken" (the report's name for it broken)."""
    if feasibility is None:
        return []
    return [{"key": k, "name": CONSTRAINT_ROWS[k][0], "holds": feasibility["holds"][k],
             "excess": feasibility[CONSTRAINT_ROWS[k][1]], "unit": CONSTRAINT_ROWS[k][2], "broken": CONSTRAINT_NAMES[k]}
            for k in CONSTRAINTS]


def _scenario_key(scen: Scenario) -> str:
    return json.dumps(scen.as_dict(), sort_keys=True)


def baseline_fall(s: Session) -> ScoredFall:
    """The no-reaction fall ("hold", `retarget score`'s default baseline) in the session's scenario (simulated
    once per scenario)."""
    key = _scenario_key(s.scen)
    if key not in s.baselines:
        s.baselines[key] = evaluate_named(s.robot, s.scen, "hold")
    return s.baselines[key]


def baseline(s: Session) -> dict[str, Any]:
    """The no-reaction fall's summary in the session's scenario (`baseline_fall`), its ratios to itself 1."""
    fall = baseline_fall(s)
    return _against(fall.damage, fall.damage, s.robot)


def _against(d: DamageReport, base: DamageReport, robot: Robot) -> dict[str, Any]:
    """The `summary` of fall `d` with the ratios of the no-reaction fall `base`'s objectives over its own, as the
    report's card has them (> 1: less damage than no reaction): "ratio_unit_free" f*(no reaction) / f*, "ratio"
    f(no reaction) / f; None where either is missing."""
    return {**summary(d, robot), "ratio_unit_free": ratio(base, d, HEADLINE), "ratio": ratio(base, d, "objective")}


def _ranked(order: int | None) -> str | None:
    """A `compare_falls` answer in words: "better", "worse", "same"; None without a fall to compare with."""
    return None if order is None else {-1: "better", 0: "same", 1: "worse"}[order]


def run(s: Session) -> dict[str, Any]:
    """Simulate and score the current design in the session's scenario (`current_sequence`) and its no-reaction
    fall, as `retarget score` does the saved file: the damage summary (with its ratios to no reaction and
    "vs_previous", how it ranks against the previous run, constraints first), the previous run's summary, the
    no-reaction baseline's, the verdict in words (the lines `retarget score` prints), what was played (`plays`),
    the seconds the server took ("elapsed_s"), and the playback (times, poses)."""
    t0 = time.perf_counter()
    with s.lock:
        seq = current_sequence(s)
        played = plays(s)
        fall = evaluate_named(s.robot, s.scen, seq, RUN_LABEL)
        base = baseline_fall(s)
        now = _against(fall.damage, base.damage, s.robot)
        base_now = _against(base.damage, base.damage, s.robot)
        now["scenario"] = s.scen.as_dict()
        now["start_time"] = fall.result.start_time
        now["vs_previous"] = _ranked(None if s.last_damage is None else compare_falls(fall.damage, s.last_damage))
        previous = s.runs[-1] if s.runs else None
        s.runs = [*s.runs[-1:], now]
        s.last_damage = fall.damage
    if now["status"] == "diverged":
        msg = "the simulation diverged and was not scored: " + "; ".join(now["violations"])
    elif now["status"] == "no_fall":
        msg = "the robot did not fall in this scenario: " + "; ".join(now["violations"])
    else:
        msg = None
    out = {"damage": now, "previous": previous, "baseline": base_now, "verdict": verdict_lines([base, fall]),
           "plays": played, "message": msg, "playback": playback(fall.result)}
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def spread_summary(s: Session) -> dict[str, Any]:
    """The current keyframes and no reaction over the uncertainty set of the session's scenario: per variant its
    label, f*, the no-reaction f* and their ratio, and min / median / max of f* and of the ratio."""
    from retarget.damage.spread import spread

    with s.lock:
        seq, scen = current_sequence(s), s.scen
    sp = spread(s.robot, scen, seq).as_dict()
    return {k: sp[k] for k in ("variants", "objective_unit_free", "ratio_unit_free", "objective", "ratio")}


def _out_file(s: Session, name: str, suffixes: tuple[str, ...]) -> Path:
    """A file name from the page, inside the session's output folder (no folders, one of `suffixes`)."""
    name = (name or "").strip()
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise RetargetError(f"file name {name!r} is not a plain file name",
                            fix="give a name like fall_designed.json; files go to the designer's output folder")
    if not name.endswith(suffixes):
        raise RetargetError(f"file name {name!r} must end with {' or '.join(suffixes)}")
    return s.out / name


def save(s: Session, name: str) -> Path:
    """Save the keyframes in the project's sequence format (retarget-fall/1) in the output folder."""
    with s.lock:
        return save_sequence(current_sequence(s), _out_file(s, name, (".json",)))


def export(s: Session, name: str) -> Path:
    """Export as CSV (.csv) or a NAOqi timeline (.naoqi.json) in the output folder."""
    with s.lock:
        return export_sequence(current_sequence(s), _out_file(s, name, (".csv", ".naoqi.json")))


def open_library(s: Session, path: str | Path, fall: str | None = None) -> None:
    """Design the falls of a library file: load its fall `fall` (default its first) into the session."""
    lib = load_library(path)
    if lib.robot != s.robot.name:
        raise RetargetError(f"the library is for robot {lib.robot!r}, not {s.robot.name!r}", file=path,
                            fix=f"start the designer with --robot {lib.robot}")
    with s.lock:
        s.library = Path(path)
    open_library_fall(s, fall or lib.falls[0].name)


def library_status(s: Session) -> dict[str, Any]:
    """The library being designed: its file, its falls (name, direction range) and the one open; {} if none."""
    if s.library is None:
        return {}
    lib = load_library(s.library)
    return {"file": str(s.library.resolve()), "current": s.library_fall,
            "falls": [{"name": f.name, "from_deg": f.from_deg, "to_deg": f.to_deg} for f in lib.falls]}


def open_library_fall(s: Session, name: str) -> None:
    """Load one of the library's falls; for a fall named after a direction, switch to that push's scenario."""
    if s.library is None:
        raise RetargetError("no library is open", fix="start the designer on a library file")
    lib = load_library(s.library)
    fall = next((f for f in lib.falls if f.name == name), None)
    if fall is None:
        raise RetargetError(f"the library has no fall {name!r}", file=s.library, where="name",
                            fix=f"use one of {', '.join(f.name for f in lib.falls)}")
    load(s, fall.sequence)
    with s.lock:
        s.library_fall = name
        if f"push-{name}" in SCENARIOS:
            s.scen = scenario(f"push-{name}", speed=s.scen.push.speed if s.scen.push else None,
                              friction=s.scen.friction, floor=s.scen.floor, after=s.scen.after,
                              timestep=s.scen.timestep, control_period=s.scen.control_period)


def replace_in_library(s: Session) -> Path:
    """Write the design into the library file in place of the open fall (atomically); returns the file."""
    if s.library is None or s.library_fall is None:
        raise RetargetError("no library fall is open", fix="start the designer on a library file")
    with s.lock:
        lib = replace_fall(load_library(s.library), s.library_fall, current_sequence(s))
        return save_library(lib, s.library)


def load(s: Session, seq: FallSequence) -> None:
    """Replace the design with another sequence's keyframes."""
    new = new_session(s.robot, seq, s.scen, s.out)
    with s.lock:
        s.times, s.targets, s.provenance, s.start = new.times, new.targets, new.provenance, new.start


def start_optimizer(s: Session, budget: int) -> None:
    """Hand the current design to the design search every design runs (`retarget optimize`'s: the strategy starts
    and this design, scored over the uncertainty set's sample, the best refined by CMA-ES; `DesignConfig`'s
    defaults but `budget`) in a background thread, in the session's scenario; progress in `s.optimizer`; results
    in out/optimize/ (best.json, search.json, start_*/)."""
    from retarget.design.search import DesignConfig, design_fall

    lo, hi = BUDGET_RANGE
    if not lo <= budget <= hi:
        raise RetargetError(f"budget {budget} is out of range", fix=f"use {lo} to {hi} evaluations")
    with s.lock:
        if s.optimizer["state"] == "running":
            raise RetargetError("the optimizer is already running", fix="wait for it to finish")
        seq, scen = current_sequence(s), s.scen
        s.optimizer = {"state": "running", "evaluations": 0, "budget": budget, "best_cost": None}
    out = s.out / "optimize"

    def progress(n: int, best: float) -> None:
        s.optimizer.update(evaluations=s.optimizer["evaluations"] + n, best_cost=best)

    def work() -> None:
        try:
            res = design_fall(s.robot, scen, out, DesignConfig(budget=budget, resume=False),
                              seeds={DESIGNER_START: seq}, progress=progress)
            s.optimizer.update(state="done", best_cost=res.best_cost, seed_cost=res.start_costs[DESIGNER_START],
                               evaluations=budget, winner=res.winner, refined=res.refined,
                               result=str(res.out / "best.json"))
            s.optimizer["sequence"] = res.best
        except RetargetError as exc:
            s.optimizer.update(state="failed", error=exc.render())
        except Exception as exc:  # noqa: BLE001 - reported on the page; the server keeps running
            s.optimizer.update(state="failed", error=f"internal error: {exc!r}")

    threading.Thread(target=work, daemon=True, name="optimizer").start()


def optimizer_status(s: Session) -> dict[str, Any]:
    """The optimizer's state (idle, running, done, failed) with evaluations, best cost and result file."""
    return {k: v for k, v in s.optimizer.items() if k != "sequence"}


def take_optimized(s: Session) -> None:
    """Load the optimizer's best sequence into the editor."""
    seq = s.optimizer.get("sequence")
    if seq is None:
        raise RetargetError("no optimized fall to load yet", fix="run the optimizer and wait until it is done")
    load(s, replace(seq, keyframes=tuple(range(len(seq.times)))))
