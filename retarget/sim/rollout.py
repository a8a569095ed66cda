"""Simulate a fall in MuJoCo: the single path (one fall, Python stepping with the detector and the servo
rate limiter live) and the batch path (simulate to the trigger once, then roll out many candidate sequences
from that state with `mujoco.rollout`). Both give the same numbers for the same sequence; the batch path by default
stops a candidate once the robot is at rest under its final controls and holds that state to the end of its span
(`simulate_jobs`: the same damage report for a fraction of the physics).

Every damage signal is a sensor, so the recorded `sensordata` of either path feeds the same scoring.
Servo playback: targets are rate-limited to each joint's speed limit (ctrl moves at most v_max · dt per
step) and clipped to the joint range; torques are limited by the actuators' force range.
"""

from __future__ import annotations

import math
import os
import queue
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from retarget.detector import tilt_deg
from retarget.errors import RetargetError
from retarget.io import versions
from retarget.robots import sensors
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import (
    MjIndex,
    motor_limits,
    mujoco_model,
    servo_controls,
    servo_gains,
    standing_state,
)
from retarget.sequence import FallSequence
from retarget.sim.result import SimResult
from retarget.sim.scenarios import MAX_STEPS, Scenario

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
RUNAWAY_SPEED = 100.0  # m/s or rad/s: any generalized speed above this is a diverged simulation


class SimulationError(RetargetError):
    """A simulation that cannot be run (bad input) or that diverged."""


_MODELS: dict[tuple, mujoco.MjModel] = {}


def scenario_model(robot: Robot, scen: Scenario) -> mujoco.MjModel:
    """The MuJoCo model for a robot under a scenario's timestep, floor, damping and armature scales (cached per robot
    folder and parameters; treat it as read-only)."""
    key = (str(robot.folder), robot.urdf_path.stat().st_mtime_ns, scen.timestep, scen.floor_params,
           scen.damping_scale, scen.armature_scale, scen.self_collisions)
    if key not in _MODELS:
        model = mujoco_model(robot, timestep=scen.timestep, floor=scen.floor_params,
                             self_collisions=scen.self_collisions)
        model.dof_damping[:] *= scen.damping_scale
        model.dof_armature[:] *= scen.armature_scale  # the free joint's dofs have none
        _MODELS[key] = model
    return _MODELS[key]


def rate_limit_step(ctrl: np.ndarray, target: np.ndarray, max_step: np.ndarray, lo: np.ndarray,
                    hi: np.ndarray) -> np.ndarray:
    """Next servo command: move towards `target` by at most `max_step` (rad), inside [lo, hi]."""
    return np.clip(ctrl + np.clip(target - ctrl, -max_step, max_step), lo, hi)


def _tilt_and_rate(sensordata: np.ndarray, quat: slice, gyro: slice) -> tuple[float, float]:
    """Torso tilt from vertical (deg) and angular rate (rad/s) from the IMU sensors."""
    gx, gy, gz = sensordata[gyro].tolist()
    return tilt_deg(sensordata[quat].tolist()), math.sqrt(gx * gx + gy * gy + gz * gz)


@dataclass
class _Recorder:
    """Rows recorded after each mj_step, as `mujoco.rollout` records them: time, full qpos and qvel after
    the step, and the sensors (computed at the step's start)."""

    times: list
    qpos: list
    qvel: list
    sens: list

    @staticmethod
    def new() -> _Recorder:
        return _Recorder([], [], [], [])

    def add(self, data: mujoco.MjData) -> None:
        self.times.append(data.time)
        self.qpos.append(data.qpos.copy())
        self.qvel.append(data.qvel.copy())
        self.sens.append(data.sensordata.copy())


@dataclass
class TriggerState:
    """The shared part of a fall: the record up to the start of the reaction, and the full state there."""

    model: mujoco.MjModel
    idx: MjIndex
    times: np.ndarray  # (T0,) the record up to the start of the reaction
    qpos: np.ndarray  # (T0, nq)
    qvel: np.ndarray  # (T0, nv)
    sens: np.ndarray  # (T0, nsensordata)
    state: np.ndarray  # (nstate,) FULLPHYSICS
    warmstart: np.ndarray  # (nv,)
    ctrl: np.ndarray  # (nu,) actuator controls at the start (stance gains)
    target0: np.ndarray  # (m,) the motors' servo targets at the start, rad
    trigger_time: float | None
    start_time: float | None
    problems: list[str]


Detect = Callable[[mujoco.MjData], "float | None"]
"""Called after every step before the detector fired, with the data after it: the time (s) the fall was detected at,
or None (the default detector is `Scenario.detector` on the IMU sensors at every step)."""


def run_to_trigger(robot: Robot, scen: Scenario, detect: Detect | None = None) -> TriggerState:
    """Stand (`Scenario.start_height` above the floor), push (if any), wait for the detector (or `detect`), wait its
    latency: the state where the reaction starts."""
    model = scenario_model(robot, scen)
    data = standing_state(model, robot)
    idx = MjIndex.of(model, robot)
    if scen.perturbation > 0:  # a slightly different standing posture, the servos still aiming at the nominal one
        rng = np.random.default_rng(scen.seed)
        q = robot.standing + rng.normal(0.0, scen.perturbation, robot.n)
        data.qpos[idx.qpos] = np.clip(q, robot.lower, robot.upper)
    data.qpos[2] += scen.start_height  # a drop: the standing robot lifted, at rest
    if scen.perturbation > 0 or scen.start_height > 0:
        mujoco.mj_forward(model, data)
    rec = _Recorder.new()
    torso = model.body(robot.frames["torso"]).id
    force = scen.push.force(robot) if scen.push else np.zeros(3)
    problems: list[str] = []
    trigger = 0.0 if scen.intentional else None
    limit = (scen.push.start + scen.push.duration if scen.push else 0.0) + scen.max_wait
    # MuJoCo resets the state (and its time) after an instability, so the time limit alone may never be reached:
    # the steps are counted too
    max_steps = math.ceil((limit + scen.detector.latency) / model.opt.timestep) + 2
    for _ in range(max_steps):
        if trigger is not None and data.time >= trigger + (0.0 if scen.intentional else scen.detector.latency) - 1e-12:
            break
        if data.time > limit:
            break
        if scen.push and scen.push.start <= data.time < scen.push.start + scen.push.duration:
            point = data.xpos[torso] + np.array([0.0, 0.0, scen.push.height])
            data.xfrc_applied[torso, :3] = force
            data.xfrc_applied[torso, 3:] = np.cross(point - data.xipos[torso], force)
        else:
            data.xfrc_applied[torso] = 0.0
        mujoco.mj_step(model, data)
        rec.add(data)
        if trigger is None and data.time > (scen.push.start if scen.push else 0.0):
            if detect is not None:
                trigger = detect(data)
            elif control_tick(data.time, model.opt.timestep, scen.control_period):
                tilt, rate = _tilt_and_rate(data.sensordata, idx.sensors[sensors.IMU_QUAT],
                                            idx.sensors[sensors.IMU_GYRO])
                trigger = data.time if scen.detector.fires(tilt, rate) else None
    else:
        problems.append(f"the simulation did not reach {limit:.3f} s in {max_steps} steps: MuJoCo reset the state "
                        "after an instability")
    problems += _warnings(data)
    state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, data, state, STATE_SPEC)
    start = None if trigger is None else (trigger if scen.intentional else trigger + scen.detector.latency)
    return TriggerState(model, idx, np.asarray(rec.times), np.asarray(rec.qpos).reshape(-1, model.nq),
                        np.asarray(rec.qvel).reshape(-1, model.nv),
                        np.asarray(rec.sens).reshape(-1, model.nsensordata), state, data.qacc_warmstart.copy(),
                        data.ctrl.copy(), robot.standing[idx.motor_joint].copy(),
                        trigger, start, problems)


def control_tick(time: float, timestep: float, period: float | None) -> bool:
    """Whether simulation time `time` (s, a multiple of `timestep`) is a control step of a loop of `period` s
    (every step for None)."""
    return period is None or round(time / timestep) % max(1, round(period / timestep)) == 0


def held_times(start: float, n_steps: int, timestep: float, period: float | None) -> np.ndarray:
    """(n_steps,) the time since the reaction's start (s) of the command the servos hold at each reaction step: the
    step's own, or with a control loop of `period` s the last control step's at or before it (negative before the
    first control step after the start: no command yet)."""
    if period is None:
        return np.arange(n_steps) * timestep
    t = start + np.arange(n_steps) * timestep
    every = max(1, round(period / timestep))
    return np.floor(np.round(t / timestep) / every) * every * timestep - start


def _warnings(data: mujoco.MjData) -> list[str]:
    return [f"MuJoCo warning {mujoco.mjtWarning(i).name}: {w.number} time(s)"
            for i, w in enumerate(data.warning) if w.number > 0]


def reaction_gains(robot: Robot, idx: MjIndex, scen: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """(m,) kp, kv of the motors from the reaction's start: the robot's fall gains; "limp" keeps only kv."""
    kp, kv = servo_gains(robot, idx, "fall")
    return (np.zeros_like(kp) if scen.reaction == "limp" else kp), kv


SETTLE_AFTER_SEQUENCE = 0.5  # s simulated, at least, after a sequence's last target
"""A sequence can move the robot on the floor until its end: the span scored must cover it and the robot settling
after it, or damage done after the span goes unscored (a search rewarded such falls: the H1's front design made its
last impact 2.5-4 s after the reaction started; docs/reachability/summary.md)."""


def reaction_steps(scen: Scenario, seqs: Sequence[FallSequence | None], timestep: float) -> int:
    """The steps simulated after the reaction starts: the scenario's `after`, and for the reaction "sequence" at
    least until `SETTLE_AFTER_SEQUENCE` s after the longest sequence's last target (at most `MAX_STEPS`)."""
    span = scen.after
    if scen.reaction == "sequence":
        span = max([span, *(seq.duration + SETTLE_AFTER_SEQUENCE for seq in seqs if seq is not None)])
    return min(int(round(span / timestep)), MAX_STEPS)


def reaction_controls(robot: Robot, model: mujoco.MjModel, scen: Scenario, seqs: list[FallSequence | None],
                      target0: np.ndarray, start: float = 0.0) -> np.ndarray:
    """(B, N, nu) actuator controls after the reaction starts (at `start` s), one row per sequence: the servo targets
    of the sequence (held between control steps, `held_times`) rate-limited to the joint speeds (reaction
    "sequence"), or the targets `target0` (m,) held ("hold", "limp"), with the reaction's gains
    (`reaction_gains`), for `reaction_steps`. The rate limiter runs over all sequences at once."""
    n_steps = reaction_steps(scen, seqs, model.opt.timestep)
    B = len(seqs)
    idx = MjIndex.of(model, robot)
    kp, kv = reaction_gains(robot, idx, scen)
    m = len(idx.motor_joint)
    if scen.reaction != "sequence":
        return servo_controls(idx, model.nu, np.broadcast_to(target0, (B, n_steps, m)), kp, kv)
    t = held_times(start, n_steps, model.opt.timestep, scen.control_period)
    waiting = t < -1e-12  # before the first control step: the standing targets and full stiffness still hold
    targets = np.empty((B, n_steps, m))
    scale = np.ones((B, n_steps, m))
    for b, seq in enumerate(seqs):
        if seq is None:
            raise SimulationError("reaction 'sequence' needs a fall sequence")
        if seq.robot != robot.name:
            raise SimulationError(f"the sequence is for robot {seq.robot!r}, not {robot.name!r}",
                                  fix=f"retarget the fall onto {robot.name}")
        targets[b] = _reorder(seq, robot, seq.sample(t))[:, idx.motor_joint]
        targets[b, waiting] = target0
        if seq.stiffness is not None:
            scale[b] = seq.stiffness.per_joint(robot.joint_names, seq.times, t)[:, idx.motor_joint]
            scale[b, waiting] = 1.0
    if any(seq.stiffness is not None for seq in seqs):
        scale = rate_limited(scale, np.ones((B, m)), STIFFNESS_RATE * model.opt.timestep)
    max_step = robot.speed_limit[idx.motor_joint] * model.opt.timestep
    lo, hi = motor_limits(robot, idx)
    # rate_limit_step over all sequences at once; with targets and start inside [lo, hi] every command stays
    # inside, so the range clip is done once on the targets
    np.clip(targets, lo, hi, out=targets)
    out = rate_limited(targets, np.clip(np.broadcast_to(target0, (B, m)), lo, hi), max_step)
    return servo_controls(idx, model.nu, out, kp * scale, kv * scale)


STIFFNESS_RATE = 10.0  # 1/s: a stiffness scale changes by at most this per second (from 1 to 0 in 0.1 s)


def rate_limited(targets: np.ndarray, start: np.ndarray, max_step: np.ndarray | float) -> np.ndarray:
    """(B, N, m) commands that follow `targets` (B, N, m) from `start` (B, m), moving by at most `max_step`
    ((m,) or scalar) per step: `rate_limit_step` over all rows at once. Where the targets hold still (a sequence's
    held postures, its end) and every command has reached them, the commands are copied to the next change of the
    targets instead of stepped: the same numbers, bit for bit (a step that moves nothing leaves them as they are)."""
    out = np.empty_like(targets)
    c = np.array(start, dtype=float)
    d = np.empty_like(c)
    step = np.broadcast_to(np.asarray(max_step, dtype=float), c.shape[-1:])
    neg = -step
    n = targets.shape[1]
    changes = np.flatnonzero(np.any(targets[:, 1:] != targets[:, :-1], axis=(0, 2))) + 1  # rows whose targets move
    ends = np.append(changes, n)  # per row, where its run of equal targets ends
    k = 0
    for end in ends:
        while k < end:
            np.subtract(targets[:, k], c, out=d)
            np.minimum(d, step, out=d)
            np.maximum(d, neg, out=d)
            c += d
            out[:, k] = c
            k += 1
            if k < end and not d.any():  # reached and held: the rest of the run is this row
                out[:, k:end] = c[:, None]
                k = end
    return out


def _reorder(seq: FallSequence, robot: Robot, sampled: np.ndarray) -> np.ndarray:
    missing = [n for n in robot.joint_names if n not in seq.joint_names]
    if missing:
        raise SimulationError(f"the sequence has no targets for joints {missing}", fix="retarget onto this robot")
    return sampled[:, [seq.joint_names.index(n) for n in robot.joint_names]]


def _check(times: np.ndarray, qvel_max: float, base: np.ndarray, sens: np.ndarray) -> list[str]:
    problems = []
    if not (np.isfinite(sens).all() and np.isfinite(base).all()):
        problems.append("non-finite values (NaN or inf) in the simulation")
    if np.any(np.diff(times) <= 0):
        problems.append("simulation time went backwards: MuJoCo reset the state after an instability")
    if qvel_max > RUNAWAY_SPEED:
        problems.append(f"runaway speed: {qvel_max:.1f} (> {RUNAWAY_SPEED}) m/s or rad/s")
    if np.isfinite(base).all() and np.abs(base[:, :3]).max() > 100.0:
        problems.append("the robot left the scene (> 100 m)")
    return problems


def _finish(robot: Robot, scen: Scenario, pre: TriggerState, times: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
            sens: np.ndarray, problems: list[str]) -> SimResult:
    """Join the shared pre-trigger record and one reaction's record (full qpos (T, nq), qvel (T, nv))."""
    model, idx = pre.model, pre.idx
    T = np.concatenate([pre.times, times])
    Q = np.concatenate([pre.qpos, qpos])
    V = np.concatenate([pre.qvel, qvel])
    S = np.concatenate([pre.sens, sens])
    qvel_max = float(np.abs(V).max()) if np.isfinite(V).all() and len(V) else (np.inf if len(V) else 0.0)
    problems = list(pre.problems) + problems + _check(T, qvel_max, Q[:, :7], S)
    status = "diverged" if problems else ("no_fall" if pre.start_time is None else "ok")
    if pre.start_time is None and not problems:
        problems.append(f"the detector never fired within {scen.max_wait} s after the push: the robot did not fall")
    meta = {"timestep_s": model.opt.timestep, "integrator": "implicitfast",
            "jacobian": "sparse" if model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE else "dense",
            "cone": "elliptic" if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal",
            "impratio": float(model.opt.impratio), "floor": scen.floor, "floor_friction": scen.floor_params.friction,
            "floor_solref": [float(x) for x in model.geom_solref[model.geom("floor").id]],
            "floor_solimp": [float(x) for x in model.geom_solimp[model.geom("floor").id]], "versions": versions()}
    return SimResult(robot.name, scen.as_dict(), scen.reaction, T, Q[:, idx.qpos], Q[:, :7], Q, V, S, idx.sensors,
                     model, pre.trigger_time, pre.start_time, status, problems, meta)


def _empty(model: mujoco.MjModel) -> tuple[np.ndarray, ...]:
    return np.zeros((0,)), np.zeros((0, model.nq)), np.zeros((0, model.nv)), np.zeros((0, model.nsensordata))


def simulate(robot: Robot, scen: Scenario, seq: FallSequence | None = None, *, engine: str = "rollout") -> SimResult:
    """One fall, every step simulated. engine "rollout": simulate to the trigger, then `mujoco.rollout` on one thread
    (fast); engine "python": step in Python with the rate limiter live (the reference the batch path is tested
    against). Both give the same numbers (the batch path's, without its stop at rest)."""
    if engine == "rollout":
        return simulate_batch(robot, scen, [seq], nthread=1, stop_at_rest=False)[0]
    if engine not in ("rollout", "python"):
        raise SimulationError(f"unknown engine {engine!r}", fix="use rollout or python")
    pre = run_to_trigger(robot, scen)
    model = pre.model
    idx = MjIndex.of(model, robot)
    n_steps = reaction_steps(scen, [seq], model.opt.timestep)
    if scen.reaction != "sequence":
        return play(robot, scen, pre, lambda k, data: (None, None))
    if seq is None:
        raise SimulationError("reaction 'sequence' needs a fall sequence")
    t = held_times(pre.start_time or 0.0, n_steps, model.opt.timestep, scen.control_period)
    targets = _reorder(seq, robot, seq.sample(t))[:, idx.motor_joint]
    stiff = (seq.stiffness.per_joint(robot.joint_names, seq.times, t)[:, idx.motor_joint]
             if seq.stiffness is not None else None)

    def command(k: int, data: mujoco.MjData) -> tuple[np.ndarray | None, np.ndarray | None]:
        if t[k] < -1e-12:  # no control step since the start yet
            return None, None
        return targets[k], None if stiff is None else stiff[k]

    return play(robot, scen, pre, command, n_steps)


Command = Callable[[int, mujoco.MjData], "tuple[np.ndarray | None, np.ndarray | None]"]
"""Called before step k of the reaction with the data there: the motors' servo targets (m,) rad and stiffness
scales (m,) to aim at (None: keep the last), which the servo model then follows at its speed limits."""


def play(robot: Robot, scen: Scenario, pre: TriggerState, command: Command, n_steps: int | None = None) -> SimResult:
    """The reaction stepped in Python from the trigger state for `n_steps` steps (default: `scen.after` s; a caller
    that plays sequences passes `reaction_steps` of them): before each step `command` gives
    the servo targets and stiffness, rate-limited to the joint speeds and to `STIFFNESS_RATE`, with the reaction's
    gains (`reaction_gains`). Where the detector never fired, the record ends there (status "no_fall")."""
    model = pre.model
    if pre.start_time is None:
        return _finish(robot, scen, pre, *_empty(model), [])
    data = mujoco.MjData(model)
    mujoco.mj_setState(model, data, pre.state, STATE_SPEC)
    data.qacc_warmstart[:] = pre.warmstart
    data.xfrc_applied[:] = 0.0
    idx = MjIndex.of(model, robot)
    n_steps = n_steps if n_steps is not None else reaction_steps(scen, [], model.opt.timestep)
    max_step = robot.speed_limit[idx.motor_joint] * model.opt.timestep
    lo, hi = motor_limits(robot, idx)
    kp, kv = reaction_gains(robot, idx, scen)
    rec = _Recorder.new()
    c = pre.target0.copy()
    s = np.ones(len(c))
    for k in range(n_steps):
        target, stiff = command(k, data)
        if target is not None:
            c = rate_limit_step(c, target, max_step, lo, hi)
        if stiff is not None:
            s = rate_limit_step(s, stiff, STIFFNESS_RATE * model.opt.timestep, 0.0, 1.0)
        data.ctrl[:] = servo_controls(idx, model.nu, c, kp * s, kv * s)
        mujoco.mj_step(model, data)
        rec.add(data)
    return _finish(robot, scen, pre, np.asarray(rec.times), np.asarray(rec.qpos), np.asarray(rec.qvel),
                   np.asarray(rec.sens), _warnings(data))


BATCH_BYTES = 64e6  # rollout output per call: on this machine, calls with output arrays of ~100 MB or more ran
_BUFFERS = threading.local()


def _output_buffers(n: int, n_steps: int, nstate: int, nsens: int) -> tuple[np.ndarray, np.ndarray]:
    """Rollout output arrays (n, n_steps, nstate) and (n, n_steps, nsens), C-contiguous views of flat buffers kept
    per thread and reused (grown when too small): fresh arrays of this size cost about a third of the rollout itself
    here (the memory is faulted in page by page). The results copy out of them (`_finish`), so reuse is safe."""
    size = n * n_steps
    have = getattr(_BUFFERS, "arrays", None)
    if have is None or have[0].size < size * nstate or have[1].size < size * nsens:
        _BUFFERS.arrays = (np.empty(size * nstate), np.empty(size * nsens))
    flat_state, flat_sens = _BUFFERS.arrays
    return (flat_state[:size * nstate].reshape(n, n_steps, nstate), flat_sens[:size * nsens].reshape(n, n_steps, nsens))


def simulate_batch(robot: Robot, scen: Scenario, seqs: list[FallSequence | None], *, nthread: int | None = None,
                   pre: TriggerState | None = None, stop_at_rest: bool = True) -> list[SimResult]:
    """The batch path: simulate to the trigger once (or reuse `pre`), then roll out every sequence from
    that state with `mujoco.rollout` (multithreaded, no Python in the loop), each stopped once the robot is at rest
    (`stop_at_rest`, see `simulate_jobs`). With reactions "hold" and "limp" the sequences are ignored (pass [None])."""
    pre = pre or run_to_trigger(robot, scen)
    return simulate_jobs(robot, [(scen, pre, seqs)], nthread=nthread, stop_at_rest=stop_at_rest)[0]


def _padded(controls: np.ndarray, n_steps: int) -> np.ndarray:
    """(n_steps, nu) the first `n_steps` rows of `controls` (N, nu), the last row repeated where N < n_steps (steps
    past a candidate's own span, whose record is cut off)."""
    if len(controls) >= n_steps:
        return controls[:n_steps]
    return np.concatenate([controls, np.repeat(controls[-1:], n_steps - len(controls), axis=0)])


REST_SPEED = 0.02  # m/s or rad/s: a robot whose every generalized speed stays below this is at rest
"""Lying on the floor under constant servo commands, the NAO's and the H1's largest speed falls to about 0.001-0.005
within 0.1-0.5 s of the last contact settling; what still moves is above it: a limp limb swinging down (0.1-0.9
rad/s for over a second), a joint that is not held creeping (the H1's naoqi fall backwards: 0.03 rad/s, speeding
up), the NAO's bhuman fall forwards settling (0.05 to 0.025 rad/s over a second)."""
REST_HOLD_S = 0.2  # s the speeds stay below REST_SPEED, under the final controls, before a rollout stops
"""Twice QUASI_STATIC_S (retarget.damage.signals: what is held this long is weight bearing, not impact): a contact
that is still settling shows up in the speeds within it."""
REST_RATING_BAND = 0.05  # a joint whose axis torque is within this fraction of its rating keeps a rollout going
"""The time a load is held over its rating (the overload constraint, the time over rating) counts the rest too, and
at rest a load still drifts: the NAO's braced arms press at 1.018 to 1.006 and 1.005 to 0.999 times their rating over
the last 2 s of the fall, so held from where the speeds settle they would count 1.5 s more overload. A load within
5 % of its rating is not held; one farther (drifts of up to 2 % seen) keeps its side of the rating."""
REST_CHECK_S = 0.1  # s rolled out between checks for rest: each check is one more `mujoco.rollout` call (~0.1 ms)
"""The record past a stop is at most this late; the calls' overhead stays under 2 % of the physics at 0.5 ms steps."""


def constant_from(controls: np.ndarray) -> int:
    """The first row of `controls` (N, nu) from which every row equals the last one (0: all equal)."""
    changed = np.nonzero(np.any(controls[1:] != controls[:-1], axis=1))[0]
    return int(changed[-1]) + 1 if len(changed) else 0


@dataclass(frozen=True)
class RestWatch:
    """What `rest_row` reads of a record: the generalized speeds' columns of the state (FULLPHYSICS), each joint's
    torque about its axis in the sensordata, and the joints' rated torques."""

    speeds: slice  # (nv,) state columns, m/s and rad/s
    torques: np.ndarray  # (n,) sensordata columns (the joint torque sensors' z), N m, robot joint order
    rated: np.ndarray  # (n,) N m, the servos' torque limits (what the damage model rates loads against)

    @staticmethod
    def of(model: mujoco.MjModel, robot: Robot) -> RestWatch:
        idx = MjIndex.of(model, robot)
        return RestWatch(slice(1 + model.nq, 1 + model.nq + model.nv),
                         np.array([idx.sensors[sensors.joint_torque(j)].start + 2 for j in robot.joint_names]),
                         np.array([sv.torque_limit for sv in robot.servos]))


def rest_hold_rows(timestep: float) -> int:
    """The rows of REST_HOLD_S at `timestep` (s): at least 1."""
    return max(1, int(round(REST_HOLD_S / timestep)))


def rest_row(state: np.ndarray, sens: np.ndarray, watch: RestWatch, quiet_from: int, upto: int,
             timestep: float) -> bool:
    """Whether a rollout recorded up to row `upto` (state (N, nstate), sens (N, nsensordata)) may stop there: in the
    rows of the last REST_HOLD_S every generalized speed below REST_SPEED and every joint's axis torque farther than
    REST_RATING_BAND from its rating, and the controls constant from the first of them to the end (`quiet_from`,
    `constant_from` of the controls: the sequence's last target reached, its stiffness settled, nothing will move the
    robot again)."""
    first = upto - rest_hold_rows(timestep)
    if first < quiet_from or np.abs(state[first:upto, watch.speeds]).max() >= REST_SPEED:
        return False
    return bool((np.abs(np.abs(sens[first:upto, watch.torques]) / watch.rated - 1.0) > REST_RATING_BAND).all())


def hold_rest(state: np.ndarray, sens: np.ndarray, upto: int, timestep: float) -> None:
    """Fill rows `upto`.. of one rollout's record (state (N, nstate) FULLPHYSICS, sens (N, nsensordata)), in place,
    with its row `upto - 1` held: the robot at rest there to the end of its span, the time going on by `timestep` s a
    row (time-based measures, a held overload or the time over a rating, keep counting)."""
    n = len(state) - upto
    if n <= 0:
        return
    state[upto:] = state[upto - 1]
    state[upto:, 0] = state[upto - 1, 0] + timestep * np.arange(1, n + 1)
    sens[upto:] = sens[upto - 1]


def roll_until_rest(model: mujoco.MjModel, data: mujoco.MjData, pre: TriggerState, controls: np.ndarray,
                    state: np.ndarray, sens: np.ndarray, watch: RestWatch) -> int:
    """One candidate rolled out from `pre` under `controls` (N, nu) into its record `state` (N, nstate) and `sens`
    (N, nsensordata) (C-contiguous, written in place), in `mujoco.rollout` calls on `data`, each going on from the
    last with its final state and solver warmstart (the record bit for bit that of one call): the first to where the
    robot could first be at rest (REST_HOLD_S under the final controls: a sequence that moves to its end is one call),
    then calls of REST_CHECK_S, stopped where the robot is at rest (`rest_row`) and the rest held (`hold_rest`).
    Returns the rows simulated."""
    n_steps, dt = len(controls), model.opt.timestep
    piece = max(1, int(round(REST_CHECK_S / dt)))
    quiet_from = constant_from(controls)
    earliest = quiet_from + rest_hold_rows(dt)  # the first row `rest_row` can stop at
    start, warm = pre.state[None], pre.warmstart[None]
    k = 0
    while k < n_steps:
        b = min(n_steps, max(k + piece, earliest))
        mujoco.rollout.rollout(model, data, start, controls[None, k:b], nstep=b - k, initial_warmstart=warm,
                               state=state[None, k:b], sensordata=sens[None, k:b])
        start, warm, k = state[None, b - 1], data.qacc_warmstart[None].copy(), b
        if k < n_steps and rest_row(state, sens, watch, quiet_from, k, dt):
            hold_rest(state, sens, k, dt)
            break
    return k


def _record_buffers(n: int, n_rows: int, nstate: int, nsens: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """`n` pairs of one rollout's record arrays (n_rows, nstate) and (n_rows, nsens), views of flat buffers kept per
    calling thread and reused from call to call (grown when too small: fresh arrays are faulted in page by page, see
    `_output_buffers`)."""
    records = getattr(_BUFFERS, "records", None)
    if records is None:
        records = _BUFFERS.records = []
    while len(records) < n:
        records.append((np.empty(0), np.empty(0)))
    for i in range(n):
        if records[i][0].size < n_rows * nstate or records[i][1].size < n_rows * nsens:
            records[i] = (np.empty(n_rows * nstate), np.empty(n_rows * nsens))
    return [(a[:n_rows * nstate].reshape(n_rows, nstate), b[:n_rows * nsens].reshape(n_rows, nsens))
            for a, b in records[:n]]


def _jobs_until_rest(robot: Robot, jobs: Sequence[tuple[Scenario, TriggerState, list[FallSequence | None]]],
                     ks: list[int], controls: dict[int, np.ndarray], nthread: int | None,
                     out: list[list[SimResult | None]]) -> None:
    """The candidates of jobs `ks` (one model) rolled out each on its own (`roll_until_rest`, each for its own span)
    on `nthread` worker threads (`mujoco.rollout` runs without the interpreter lock) into one record buffer per worker
    and one spare, each record joined to its trigger state's (`_finish`) here as it comes, while the workers go on,
    into `out`."""
    model = jobs[ks[0]][1].model
    dt, nq, nv, nstate = model.opt.timestep, model.nq, model.nv, jobs[ks[0]][1].state.shape[0]
    spans = {(k, b): reaction_steps(jobs[k][0], [seq], dt) for k in ks for b, seq in enumerate(jobs[k][2])}
    if not spans:
        return
    n_workers = max(1, min(nthread or os.cpu_count() or 1, len(spans)))
    free: queue.SimpleQueue = queue.SimpleQueue()
    for bufs in _record_buffers(n_workers + 1, max(spans.values()), nstate, model.nsensordata):
        free.put(bufs)
    watch = RestWatch.of(model, robot)
    datas: queue.SimpleQueue = queue.SimpleQueue()
    for _ in range(n_workers):
        datas.put(mujoco.MjData(model))

    def roll(k: int, b: int) -> tuple[int, int, tuple[np.ndarray, np.ndarray]]:
        bufs, data = free.get(), datas.get()
        n = spans[k, b]
        try:
            roll_until_rest(model, data, jobs[k][1], controls[k][b][:n], bufs[0][:n], bufs[1][:n], watch)
        except BaseException:
            free.put(bufs)
            raise
        finally:
            datas.put(data)
        return k, b, bufs

    with ThreadPoolExecutor(max_workers=n_workers, thread_name_prefix="rollout") as pool:
        futures = [pool.submit(roll, k, b) for k, b in spans]
        taken = set()
        try:
            for done in as_completed(futures):
                taken.add(done)
                k, b, (state, sens) = done.result()
                try:
                    n = spans[k, b]
                    out[k][b] = _finish(robot, jobs[k][0], jobs[k][1], state[:n, 0], state[:n, 1:1 + nq],
                                        state[:n, 1 + nq:1 + nq + nv], sens[:n], [])
                finally:
                    free.put((state, sens))
        except BaseException:
            _drain(futures, taken, free)
            raise


def _drain(futures: list[Future], taken: set[Future], free: queue.SimpleQueue) -> None:
    """After a failure: cancel the rollouts not started and give the record buffers of the running ones back as they
    end (a rollout waiting for a buffer would otherwise wait for ever)."""
    for f in futures:
        f.cancel()
    for f in as_completed(set(futures) - taken):
        if not f.cancelled() and f.exception() is None:
            free.put(f.result()[2])


def simulate_jobs(robot: Robot, jobs: Sequence[tuple[Scenario, TriggerState, list[FallSequence | None]]], *,
                  nthread: int | None = None, stop_at_rest: bool = True) -> list[list[SimResult]]:
    """Several batches at once: per job (scenario, its trigger state, sequences), the results of every sequence.
    The candidates of all jobs whose trigger states share a model are rolled out together, each from its own trigger
    state and for its own span (`reaction_steps`).

    `stop_at_rest` (the default): each candidate is rolled out on its own for its own span (`roll_until_rest`) and
    stops once the robot is at rest under its final controls (`rest_row`), the rest of its record the last state
    held (`hold_rest`): the same record length and, within the convergence tolerance, the same damage report (the
    strategy seeds' and a search's first candidates' reports are identical, tests/test_simulation.py). The strategy
    seeds come to rest a second or two before their span ends (18-38 % of their steps saved); a candidate whose
    targets move to its end (a search's, between its last two keyframes) runs to its end. Without it every step is
    simulated: sorted by span and cut into `mujoco.rollout` calls whose output fits BATCH_BYTES, each call as long as
    its longest candidate (a candidate's record is its own span of it), bit for bit the single path's record. A push,
    a random start or another reaction needs no model of its own, so an uncertainty set costs about what its
    candidates cost."""
    out: list[list[SimResult | None]] = [[None] * len(seqs) for _, _, seqs in jobs]
    by_model: dict[int, list[int]] = {}
    for k, (scen, pre, seqs) in enumerate(jobs):
        if pre.start_time is None:
            out[k] = [_finish(robot, scen, pre, *_empty(pre.model), []) for _ in seqs]
        else:
            by_model.setdefault(id(pre.model), []).append(k)
    for ks in by_model.values():
        model = jobs[ks[0]][1].model
        controls = {k: reaction_controls(robot, model, jobs[k][0], jobs[k][2], jobs[k][1].target0,
                                         jobs[k][1].start_time) for k in ks}
        if stop_at_rest:
            _jobs_until_rest(robot, jobs, ks, controls, nthread, out)
            continue
        rows = sorted(((reaction_steps(jobs[k][0], [seq], model.opt.timestep), k, b)
                       for k in ks for b, seq in enumerate(jobs[k][2])), key=lambda r: r[0])
        if not rows:
            continue
        B = len(rows)
        nthread_k = max(1, min(nthread or os.cpu_count() or 1, B))
        datas = [mujoco.MjData(model) for _ in range(nthread_k)]
        nq, nv = model.nq, model.nv
        nstate = jobs[ks[0]][1].state.shape[0]
        group = min(B, max(nthread_k, int(BATCH_BYTES // (rows[-1][0] * (nstate + model.nsensordata) * 8))))
        for g0 in range(0, B, group):
            chunk = rows[g0:g0 + group]
            n, n_steps = len(chunk), chunk[-1][0]
            buf_state, buf_sens = _output_buffers(n, n_steps, nstate, model.nsensordata)
            state, sens = mujoco.rollout.rollout(
                model, datas[:min(nthread_k, n)], np.stack([jobs[k][1].state for _, k, _ in chunk]),
                np.stack([_padded(controls[k][b], n_steps) for _, k, b in chunk]), nstep=n_steps,
                initial_warmstart=np.stack([jobs[k][1].warmstart for _, k, _ in chunk]),
                state=buf_state, sensordata=buf_sens)
            for i, (own, k, b) in enumerate(chunk):
                scen, pre, _ = jobs[k]
                out[k][b] = _finish(robot, scen, pre, state[i, :own, 0], state[i, :own, 1:1 + nq],
                                    state[i, :own, 1 + nq:1 + nq + nv], sens[i, :own], [])
    return out  # type: ignore[return-value]
