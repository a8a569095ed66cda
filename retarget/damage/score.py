"""Damage of a simulated fall (method.md): per-joint impulses after impacts, impact velocity, valuable-part
contacts, constraint checks, and the paper's objective f.

Per joint, in the joint-wrench site frame (z along the joint axis): axial force |F_z|, radial force ‖F_xy‖,
rotational torque |T_z|, radial torque ‖T_xy‖ (the paper writes x for the axis; only the labels differ).
An impact is the start of a new floor contact by a robot link after the reaction starts, approaching at
`IMPACT_MIN_SPEED` or faster (contact gaps shorter than `DEBOUNCE_S` do not count; slower contacts are the robot
settling); the impulses are the integrals of the four magnitudes over the union of the
windows [t_impact, t_impact + window] (window from robot.json, default 50 ms).
"""

from __future__ import annotations

import numpy as np

from retarget.conventions import _rpy_matrix
from retarget.damage.impacts import DEBOUNCE_S, IMPACT_MIN_SPEED, debounce, foot_links
from retarget.damage.objective import PAPER, ObjectiveParams, objective
from retarget.damage.report import DamageReport, Impact
from retarget.robots.model import LOADS, Robot
from retarget.robots.mujoco_model import shaped_links
from retarget.sim.result import SimResult, contact_found, contact_point, energies, kinematics_at, sensor_index


def load_magnitudes(result: SimResult, robot: Robot, rows: np.ndarray | None = None) -> np.ndarray:
    """(T, n, 4) axial, radial force (N), rotational, radial torque (N m) per joint over time (or at `rows`
    only: (len(rows), n, 4))."""
    S = result.sensordata if rows is None else result.sensordata[rows]
    F = S[:, sensor_index(result, [f"force:{j}" for j in robot.joint_names])]
    Tq = S[:, sensor_index(result, [f"torque:{j}" for j in robot.joint_names])]
    return np.stack([np.abs(F[..., 2]), np.linalg.norm(F[..., :2], axis=-1),
                     np.abs(Tq[..., 2]), np.linalg.norm(Tq[..., :2], axis=-1)], axis=-1)


def part_lowest_point(robot: Robot, part, pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """(T,) lowest world z (m) of a valuable part's shapes, for its link at positions (T, 3) and
    orientations (T, 4) w-x-y-z."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=float).T
    up = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)  # (T, 3): R's z row
    low = np.full(len(pos), np.inf)
    for i in part.shape_index:
        sh = robot.links[part.link][1][i]
        up_s = up @ _rpy_matrix(sh.rpy)  # the z row of the shape's world rotation
        cz = pos[:, 2] + up @ np.asarray(sh.xyz)
        if sh.kind == "sphere":
            z = cz - sh.size[0]
        elif sh.kind == "box":
            z = cz - 0.5 * np.abs(up_s) @ np.asarray(sh.size)
        else:
            r, h = sh.size
            az = np.abs(up_s[:, 2])
            z = cz - 0.5 * h * az - r * np.sqrt(np.maximum(0.0, 1.0 - az * az))
        low = np.minimum(low, z)
    return low


def score(result: SimResult, robot: Robot, params: ObjectiveParams = PAPER,
          window: float | None = None, series: bool = False) -> DamageReport:
    """Score a simulated fall. A diverged simulation or one where the robot did not fall is reported as
    such, with no objective. `series=True` adds the time series the report plots (energies, first contact
    point speed)."""
    joints = robot.joint_names
    names = robot.damage.get("paper_joint_ids")
    obj_joints = tuple(names[str(k)] for k in range(1, len(names) + 1)) if names else joints
    window = float(robot.damage["window_s"] if window is None else window)
    pset = {"alpha": list(params.alpha), "mu": params.mu, "gamma": params.gamma, "window_s": window,
            "debounce_s": DEBOUNCE_S, "impact_min_speed": IMPACT_MIN_SPEED, "timestep_s": result.meta.get("timestep_s"),
            "floor_friction": result.meta.get("floor_friction"), "floor_solref": result.meta.get("floor_solref")}
    empty = np.zeros((len(joints), 4))
    if result.status != "ok":
        return DamageReport(robot.name, result.status, joints, empty, [], None, None, [], list(result.problems),
                            None, obj_joints, pset)
    t = result.times
    dt = np.diff(np.concatenate([[t[0] - result.meta["timestep_s"]], t]))
    after = t >= result.start_time - 1e-12
    links = shaped_links(robot)
    touching = contact_found(result, links) > 0
    touching = debounce(touching, int(round(DEBOUNCE_S / result.meta["timestep_s"])))
    onset = touching & ~np.vstack([touching[:1], touching[:-1]])
    onset[0] = False
    onset &= after[:, None]
    impacts: list[Impact] = []
    onsets = sorted(zip(*np.nonzero(onset)), key=lambda x: (x[0], x[1]))
    if onsets:
        steps = np.array([st for st, _ in onsets])
        onset_links = [links[b] for _, b in onsets]
        at = kinematics_at(result, steps, onset_links)
        before = kinematics_at(result, np.maximum(steps - 1, 0), onset_links)  # approach: the sample before
        r_world = contact_point(result, steps, onset_links) - at["pos"]
        v = before["linvel"] + np.cross(before["angvel"], r_world)  # (onsets, 3) contact point velocity
        speed = np.linalg.norm(v, axis=1)
        impacts = [Impact(float(t[step]), links[b], float(speed[i]), float(-v[i, 2]))
                   for i, (step, b) in enumerate(onsets) if speed[i] >= IMPACT_MIN_SPEED]
    in_window = np.zeros(len(t), dtype=bool)
    for imp in impacts:
        in_window |= (t >= imp.time - 1e-12) & (t < imp.time + window - 1e-12)
    rows = np.nonzero(in_window)[0]
    impulses = (load_magnitudes(result, robot, rows) * dt[rows][:, None, None]).sum(axis=0)
    feet = foot_links(robot)
    first = next((imp for imp in impacts if imp.link not in feet), None)

    valuable = []
    clearance = {}
    for part in robot.valuable_parts:
        low = part_lowest_point(robot, part, result.sensor(f"vpos:{part.name}")[after],
                                result.sensor(f"vquat:{part.name}")[after])
        clearance[part.name] = float(low.min()) if len(low) else None
        touch = sum(result.sensor(f"touch:{part.name}:{i}")[:, 0] for i in part.shape_index)
        hit = np.nonzero((touch > 0) & after)[0]
        if len(hit):
            k = max(hit[0] - 1, 0)
            vz = -float(kinematics_at(result, [k], part.link)["linvel"][0, 2])
            valuable.append({"part": part.name, "time": float(t[hit[0]]), "vertical_speed": vz,
                             "max_vertical_speed": part.max_vertical_speed, "peak_force": float(touch.max())})

    violations = []
    thr = robot.thresholds()
    for i, j in enumerate(joints):
        for k, load in enumerate(LOADS):
            if impulses[i, k] > thr[i, k]:
                violations.append(f"{j}: {load} impulse {impulses[i, k]:.3g} > threshold {thr[i, k]:.3g}")
    v_max = float(robot.damage.get("max_impact_speed", np.inf))
    if first is not None and first.speed > v_max:
        violations.append(f"impact speed {first.speed:.2f} m/s at {first.link} > {v_max:.2f} m/s")
    for c in valuable:
        if c["vertical_speed"] > c["max_vertical_speed"]:
            violations.append(f"valuable part {c['part']} hit the ground at {c['vertical_speed']:.2f} m/s "
                              f"(> {c['max_vertical_speed']:.2f} m/s)")
    over = np.maximum(result.qpos - robot.upper, robot.lower - result.qpos).max(axis=0)
    for j, o in zip(joints, over):
        if o > 0.02:
            violations.append(f"{j}: left its range by {o:.3f} rad")

    idx = [joints.index(j) for j in obj_joints]
    f = objective(impulses[idx], robot.weights()[idx], params)
    return DamageReport(robot.name, "ok", joints, impulses, impacts, first.link if first else None,
                        first.speed if first else None, valuable, violations, f, obj_joints, pset,
                        _series(result, first) if series else {}, clearance)


def _series(result: SimResult, first: Impact | None) -> dict:
    """Time series for the plots: energies, and the first contact point's speed and height (the point fixed
    in its link where it first touched)."""
    ke, pe = energies(result)
    out = {"time": result.times, "kinetic": ke, "potential": pe}
    if first is not None:
        step = int(np.searchsorted(result.times, first.time))
        rows = np.arange(len(result.times))
        kin = kinematics_at(result, rows, first.link)
        pos, rot = kin["pos"], kin["rot"]
        r_body = rot[step].T @ (contact_point(result, [step], [first.link])[0] - pos[step])
        r_world = rot @ r_body
        v = kin["linvel"] + np.cross(kin["angvel"], r_world)
        out.update({"contact_link": first.link, "contact_speed": np.linalg.norm(v, axis=1),
                    "contact_height": (pos + r_world)[:, 2]})
    return out
