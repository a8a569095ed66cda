"""Damage of a simulated fall (method.md): per-joint impulses after impacts, impact velocity, valuable-part
contacts, constraint checks, and the paper's objective f.

Per joint, in the joint-wrench site frame (z along the joint axis): axial force |F_z|, radial force ‖F_xy‖,
rotational torque |T_z|, radial torque ‖T_xy‖ (the paper writes x for the axis; only the labels differ).
The impulses are the integrals of the four magnitudes' impact part over every impact's own period
[t_impact, t_impact + window) (`retarget.damage.impacts`; window from robot.json, default 50 ms), a row where
periods overlap counted once (two links striking in the same millisecond load a joint once, not twice). The impact
part of a load is the load less its quasi-static part (`retarget.damage.signals.quasi_static`: what is
held for QUASI_STATIC_S or longer: the robot's weight on a foot that slowly re-contacts, or lying at rest, and at
most the level held just before or just after the episode of impacts, so a chain of impacts whose loads overlap for
QUASI_STATIC_S is not taken for weight bearing), so weight bearing is not counted as impact; so the same impacts
closer together never give smaller impulses than apart (before, merged windows counted the weight over less time
when impacts clustered, and a search learned to cluster them; tests/test_damage_properties.py).
The constraints (`retarget.damage.feasibility`) are judged before the damage.
Each step of the score is one function here; further measures are registered in `retarget.damage.measures`.
"""

from __future__ import annotations

import numpy as np

from retarget.conventions import shape_lowest_z
from retarget.damage.feasibility import feasibility, floor_limit_scale
from retarget.damage.impacts import (
    DEBOUNCE_S,
    IMPACT_FULL_SPEED,
    IMPACT_MIN_SPEED,
    find_impacts,
    find_self_impacts,
    first_contact,
    impact_spans,
    span_rows,
)
from retarget.damage.measures import (
    CAMERA_FPS,
    FLOOR_FORCE_FILTER_S,
    LOAD_FILTER_S,
    MEASURES,
    SAVGOL_ORDER,
    SAVGOL_WINDOW,
    FallContext,
    compute_all,
)
from retarget.damage.objective import PAPER, UNIT_FREE, ObjectiveParams, objective, unit_free_objective
from retarget.damage.report import DamageReport, Impact, ValuableContact, Violation
from retarget.damage.signals import QUASI_STATIC_S, held_time, impact_part, moving_average, rows_for
from retarget.robots import sensors
from retarget.robots.model import LOADS, Robot, ValuablePart
from retarget.robots.pinocchio_model import damage_scales
from retarget.sim.result import SimResult, contact_point, energies, link_motion_at, sensor_index


def _wrench_columns(result: SimResult, robot: Robot) -> slice | None:
    """The sensordata columns of every joint's force then torque sensor, when they form one block in joint order
    (how `build_spec` adds them): (n · 6) columns. None when they do not."""
    names = [nm for j in robot.joint_names for nm in (sensors.joint_force(j), sensors.joint_torque(j))]
    first = result.sensors[names[0]].start
    ok = all(result.sensors[nm] == slice(first + 3 * k, first + 3 * k + 3) for k, nm in enumerate(names))
    return slice(first, first + 6 * robot.n) if ok else None


def load_magnitudes(result: SimResult, robot: Robot, rows: np.ndarray | None = None) -> np.ndarray:
    """(T, n, 4) axial, radial force (N), rotational, radial torque (N m) per joint over time (or at `rows`
    only: (len(rows), n, 4))."""
    block = _wrench_columns(result, robot)
    if block is not None:
        W = result.sensordata[:, block] if rows is None else result.sensordata[rows, block]
        W = W.reshape(len(W), robot.n, 6)
        F, Tq = W[..., :3], W[..., 3:]
    else:
        S = result.sensordata if rows is None else result.sensordata[rows]
        F = S[:, sensor_index(result, [sensors.joint_force(j) for j in robot.joint_names])]
        Tq = S[:, sensor_index(result, [sensors.joint_torque(j) for j in robot.joint_names])]
    return np.stack([np.abs(F[..., 2]), np.hypot(F[..., 0], F[..., 1]),
                     np.abs(Tq[..., 2]), np.hypot(Tq[..., 0], Tq[..., 1])], axis=-1)


def part_lowest_point(robot: Robot, part: ValuablePart, pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """(T,) lowest world z (m) of a valuable part's shapes, for its link at positions (T, 3) and
    orientations (T, 4) w-x-y-z."""
    low = np.full(len(pos), np.inf)
    for i in part.shape_index:
        low = np.minimum(low, shape_lowest_z(robot.links[part.link][1][i], pos, quat_wxyz))
    return low


def step_lengths(result: SimResult) -> np.ndarray:
    """(T,) s: the time each row stands for (its step)."""
    t = result.times
    return np.diff(np.concatenate([[t[0] - result.meta["timestep_s"]], t]))


def period_weights(n_rows: int, starts: np.ndarray, ends: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """(T,) per row the largest weight (0..1) of the impact periods [starts, ends) that hold it (0 outside them)."""
    w = np.zeros(n_rows)
    for a, b, wt in zip(starts, ends, weights):
        np.maximum(w[a:b], wt, out=w[a:b])
    return w


def impact_integral(loads: np.ndarray, row_weight: np.ndarray, step: np.ndarray, width: int) -> np.ndarray:
    """The impulses of loads (R, ...) (N, N m): the integral over the rows of their impact part
    (`retarget.damage.signals.impact_part` over `width` rows, capped in the rows of nonzero `row_weight`), each row
    weighted by `row_weight` (R,) (`period_weights`) times its time step `step` (R,) s. Shape loads.shape[1:]."""
    dyn = impact_part(loads, width, row_weight > 0)
    return np.tensordot(row_weight * step, dyn, axes=(0, 0))


def joint_impulses(result: SimResult, robot: Robot, starts: np.ndarray, ends: np.ndarray,
                   weights: np.ndarray) -> np.ndarray:
    """(n, 4) impulses (N s, N m s) of the impacts' loads per joint: the integral of the load magnitudes' impact part
    (`impact_integral` with QUASI_STATIC_S: weight bearing removed) over every impact's own period (`impact_spans`:
    rows [starts, ends)), each row once, weighted by the largest weight of the impacts whose period holds it. Only
    the periods and QUASI_STATIC_S around them are read."""
    T = len(result.times)
    w = period_weights(T, starts, ends, weights)
    if not w.any():
        return np.zeros((robot.n, 4))
    width = rows_for(QUASI_STATIC_S, result.meta["timestep_s"])
    near = span_rows(T, np.maximum(starts - width - 1, 0), np.minimum(ends + width + 1, T))  # periods and context
    # runs of `near` are at least width + 1 rows from any period, so the opening and the levels held before and after
    # each run of periods are exact inside the periods
    return impact_integral(load_magnitudes(result, robot, near), w[near], step_lengths(result)[near], width)


def valuable_contacts(result: SimResult, robot: Robot, after: np.ndarray, limit_scale: float = 1.0
                      ) -> tuple[list[ValuableContact], dict[str, float | None]]:
    """Each valuable part's first ground touch after the reaction starts, with its limit on the fall's floor
    (robot.json's times `limit_scale`, `retarget.damage.feasibility.floor_limit_scale`), and its clearance: the lowest
    height (m) its shapes reach (about 0 when it touches)."""
    t = result.times
    contacts, clearance = [], {}
    for part in robot.valuable_parts:
        low = part_lowest_point(robot, part, result.sensor(sensors.part_position(part.name))[after],
                                result.sensor(sensors.part_orientation(part.name))[after])
        clearance[part.name] = float(low.min()) if len(low) else None
        touch = sum(result.sensor(sensors.part_touch(part.name, i))[:, 0] for i in part.shape_index)
        hit = np.nonzero((touch > 0) & after)[0]
        if len(hit):
            k = max(hit[0] - 1, 0)  # approach: the sample before the touch
            vz = -float(link_motion_at(result, [k], part.link)["linvel"][0, 2])
            contacts.append(ValuableContact(part.name, float(t[hit[0]]), vz, part.max_vertical_speed * limit_scale,
                                            float(touch.max())))
    return contacts, clearance


JOINT_RANGE_TOLERANCE = 0.02  # rad a joint may pass its range (servo overshoot) before it is flagged


def range_excess(result: SimResult, robot: Robot, after: np.ndarray) -> np.ndarray:
    """(n,) rad: per joint the most it leaves its range beyond JOINT_RANGE_TOLERANCE after the reaction starts."""
    q = result.qpos[after]
    if not len(q):
        return np.zeros(robot.n)
    over = np.maximum(q - robot.upper, robot.lower - q).max(axis=0)
    return np.maximum(over - JOINT_RANGE_TOLERANCE, 0.0)


def limit_torque_excess(result: SimResult, robot: Robot, after: np.ndarray, axis_torque: np.ndarray) -> np.ndarray:
    """(n,) N m: per joint the most its filtered axis torque (T, n) (N m, signed, `measures.axis_torque`) exceeds its
    rated torque while it presses the joint on a range limit, after the reaction starts: the joint within
    JOINT_RANGE_TOLERANCE of the limit or past it, and the torque the parent exerts on the child holding it back from
    the limit (negative at the upper limit, positive at the lower one: the stop's reaction). A torque that drives a
    joint near its limit away from it (the tucked NAO head thrown back by a landing, 2-6 ms at 6x rated) is not
    carried by the stop."""
    q = result.qpos[after]
    if not len(q):
        return np.zeros(robot.n)
    tau = axis_torque[after]
    pressed = (((q >= robot.upper - JOINT_RANGE_TOLERANCE) & (tau < 0))
               | ((q <= robot.lower + JOINT_RANGE_TOLERANCE) & (tau > 0)))
    rated = np.array([sv.torque_limit for sv in robot.servos])
    excess = np.where(pressed, np.abs(tau) - rated, 0.0)
    return np.maximum(excess.max(axis=0), 0.0)


def held_overload(result: SimResult, robot: Robot, after: np.ndarray, axis_torque: np.ndarray) -> np.ndarray:
    """(n,) s: per joint, how long its filtered axis torque (T, n) (N m, `measures.axis_torque`) is held above its
    rated torque after the reaction starts, beyond QUASI_STATIC_S an episode (`signals.held_time`; dips shorter than
    DEBOUNCE_S do not end one). An impact's load passes within that; a load held above the rating longer is a
    stalled servo: its motor at its torque limit, heating, and its gears holding more than rated (a search pressed
    the NAO's arms into the floor at their limit for the rest of the fall: 3.7 s summed over joints)."""
    rated = np.array([sv.torque_limit for sv in robot.servos])
    dt = result.meta["timestep_s"]
    return held_time(np.abs(axis_torque[after]) > rated, dt, rows_for(DEBOUNCE_S, dt))


def violations(result: SimResult, robot: Robot, impulses: np.ndarray, first: Impact | None,
               contacts: list[ValuableContact], v_max: float) -> list[Violation]:
    """Every threshold and constraint the fall crosses: joint impulses, first-contact speed (its limit on the fall's
    floor `v_max`, m/s), valuable parts' vertical speed, joint ranges."""
    out = []
    thr = robot.thresholds()
    for i, j in enumerate(robot.joint_names):
        for k, load in enumerate(LOADS):
            if impulses[i, k] > thr[i, k]:
                out.append(Violation("impulse", j, float(impulses[i, k]), float(thr[i, k]), load))
    if first is not None and first.speed > v_max:
        out.append(Violation("impact_speed", first.link, first.speed, v_max))
    out += [Violation("valuable_speed", c.part, c.vertical_speed, c.max_vertical_speed)
            for c in contacts if c.vertical_speed > c.max_vertical_speed]
    over = np.maximum(result.qpos - robot.upper, robot.lower - result.qpos).max(axis=0)
    out += [Violation("joint_range", j, float(o), JOINT_RANGE_TOLERANCE)
            for j, o in zip(robot.joint_names, over) if o > JOINT_RANGE_TOLERANCE]
    return out


def score(result: SimResult, robot: Robot, params: ObjectiveParams = PAPER,
          window: float | None = None, series: bool = False) -> DamageReport:
    """Score a simulated fall (module doc). A diverged simulation or one where the robot did not fall is
    reported as such, with no objective. `series=True` adds the time series the report plots (energies, first
    contact point speed)."""
    joints = robot.joint_names
    obj_joints = robot.objective_joints
    window = float(robot.damage.window_s if window is None else window)
    scales = damage_scales(robot)
    limit_scale = floor_limit_scale(result.meta)
    pset = {"alpha": list(params.alpha), "mu": params.mu, "gamma": params.gamma, "window_s": window,
            "unit_free": {"alpha": list(UNIT_FREE.alpha), "mu": UNIT_FREE.mu, "force_scale_N_s": scales[0],
                          "torque_scale_N_m_s": scales[1]},
            "debounce_s": DEBOUNCE_S, "quasi_static_s": QUASI_STATIC_S, "load_filter_s": LOAD_FILTER_S,
            "floor_force_filter_s": FLOOR_FORCE_FILTER_S, "camera_fps": CAMERA_FPS,
            "camera_smoother": {"method": "savgol", "window": SAVGOL_WINDOW, "order": SAVGOL_ORDER},
            "impact_min_speed": IMPACT_MIN_SPEED,
            "impact_full_speed": IMPACT_FULL_SPEED, "timestep_s": result.meta.get("timestep_s"),
            "floor_friction": result.meta.get("floor_friction"), "floor_solref": result.meta.get("floor_solref"),
            "speed_limit_scale": limit_scale}
    if result.status != "ok":
        return DamageReport(robot.name, result.status, joints, np.zeros((len(joints), 4)), [], None, None, [], [],
                            None, obj_joints, pset, problems=list(result.problems))
    after = result.times >= result.start_time - 1e-12
    impacts = find_impacts(result, robot, after)
    self_impacts = find_self_impacts(result, robot, after)
    starts, ends, weights = impact_spans(result.times, impacts + self_impacts, window)
    dt = result.meta["timestep_s"]
    impulses = joint_impulses(result, robot, starts, ends, weights)
    rows = span_rows(len(result.times), starts[weights > 0], ends[weights > 0])
    first = first_contact(robot, impacts)
    contacts, clearance = valuable_contacts(result, robot, after, limit_scale)
    idx = [joints.index(j) for j in obj_joints]
    f = objective(impulses[idx], robot.weights()[idx], params)
    f_star = unit_free_objective(impulses[idx], scales, robot.weights()[idx])
    axis_torque = moving_average(_signed_axis_torque(result, robot), rows_for(LOAD_FILTER_S, dt))
    measures = compute_all(FallContext(result, robot, after, impacts, rows, impulses, f, axis_torque))
    v_max = robot.damage.max_impact_speed * limit_scale
    feas = feasibility(impacts, contacts, v_max, range_excess(result, robot, after),
                       robot.upper - robot.lower, limit_torque_excess(result, robot, after, axis_torque),
                       np.array([sv.torque_limit for sv in robot.servos]),
                       overload=held_overload(result, robot, after, axis_torque))
    return DamageReport(robot.name, "ok", joints, impulses, impacts, first.link if first else None,
                        first.speed if first else None, contacts,
                        violations(result, robot, impulses, first, contacts, v_max), f, obj_joints, pset,
                        _series(result, first) if series else {}, clearance, measures, [], f_star, self_impacts,
                        {k: MEASURES[k].unit for k in measures}, feas)


def _signed_axis_torque(result: SimResult, robot: Robot) -> np.ndarray:
    """(T, n) N m: the torque about each joint's axis (the joint-wrench sensor's z), signed."""
    return result.sensordata[:, [result.sensors[sensors.joint_torque(j)].start + 2 for j in robot.joint_names]]


def _series(result: SimResult, first: Impact | None) -> dict:
    """Time series for the plots: energies, and the first contact point's speed and height (the point fixed
    in its link where it first touched)."""
    ke, pe = energies(result)
    out = {"time": result.times, "kinetic": ke, "potential": pe}
    if first is not None:
        step = int(np.searchsorted(result.times, first.time))
        rows = np.arange(len(result.times))
        kin = link_motion_at(result, rows, first.link)
        pos, rot = kin["pos"], kin["rot"]
        r_body = rot[step].T @ (contact_point(result, [step], [first.link])[0] - pos[step])
        r_world = rot @ r_body
        v = kin["linvel"] + np.cross(kin["angvel"], r_world)
        out.update({"contact_link": first.link, "contact_speed": np.linalg.norm(v, axis=1),
                    "contact_height": (pos + r_world)[:, 2]})
    return out
