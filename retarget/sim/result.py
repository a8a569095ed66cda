"""A simulated fall and its queries: sensors by name, floor contacts, link motion and energies at recorded rows."""

from __future__ import annotations

import copy
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import mujoco.rollout
import numpy as np

from retarget.conventions import state_row
from retarget.robots import sensors


@dataclass
class SimResult:
    """One simulated fall. times (T,) s of each recorded step; qpos (T, n) joint angles (robot order);
    base (T, 7) root position and w-x-y-z quaternion; state_qpos (T, nq) and state_qvel (T, nv) the full
    MuJoCo state; sensordata (T, nsensordata) raw sensors. As `mujoco.rollout` records them, row k holds the
    state after step k and the sensors computed at the start of step k, i.e. at the state of row k - 1."""

    robot: str
    scenario: dict
    reaction: str
    times: np.ndarray
    qpos: np.ndarray
    base: np.ndarray
    state_qpos: np.ndarray
    state_qvel: np.ndarray
    sensordata: np.ndarray
    sensors: dict  # name -> slice into sensordata
    model: mujoco.MjModel
    trigger_time: float | None
    start_time: float | None
    status: str  # "ok", "diverged" or "no_fall"
    problems: list[str] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    def sensor(self, name: str) -> np.ndarray:
        """(T, dim) time series of one sensor."""
        return self.sensordata[:, self.sensors[name]]


def sensor_index(result: SimResult, names: list[str]) -> np.ndarray:
    """(len(names), dim) sensordata columns of equally sized sensors, for fancy indexing."""
    return np.array([np.arange(result.sensors[n].start, result.sensors[n].stop) for n in names])


def contact_point(result: SimResult, rows: np.ndarray, links: Sequence[str]) -> np.ndarray:
    """(R, 3) world mean floor-contact point of link links[i] at row rows[i] (from its contact sensor)."""
    starts = np.array([result.sensors[sensors.floor_contact(ln)].start for ln in links], dtype=int)
    cols = starts[:, None] + np.arange(sensors.CONTACT_POINT.start, sensors.CONTACT_POINT.stop)
    return result.sensordata[np.asarray(rows, dtype=int)[:, None], cols].reshape(-1, 3)


def any_contact_found(result: SimResult, links: Sequence[str]) -> np.ndarray:
    """(T, B) number of contacts of each link with anything (the floor or the robot's own shapes) at each row."""
    return result.sensordata[:, [result.sensors[sensors.any_contact(ln)].start + sensors.CONTACT_FOUND
                                 for ln in links]]


def contact_found(result: SimResult, links: Sequence[str]) -> np.ndarray:
    """(T, B) number of floor contacts of each link at each row."""
    return result.sensordata[:, [result.sensors[sensors.floor_contact(ln)].start + sensors.CONTACT_FOUND
                                 for ln in links]]


_SCRATCH = threading.local()


def _scratch(model: mujoco.MjModel) -> mujoco.MjData:
    """A scratch MjData for `model`, one per thread, kept for the next call (allocating one costs about as much
    as the rest of a fall's scoring)."""
    cache = _SCRATCH.__dict__.setdefault("data", {})  # id -> (model, data): holding the model keeps its id unique
    if id(model) not in cache:
        if len(cache) >= 8:
            cache.clear()
        cache[id(model)] = (model, mujoco.MjData(model))
    return cache[id(model)][1]


def link_motion_at(result: SimResult, rows: np.ndarray, links: str | Sequence[str]) -> dict[str, np.ndarray]:
    """A link's world position "pos" (R, 3), rotation "rot" (R, 3, 3), and the velocity of its origin,
    "linvel" and "angvel" (R, 3) m/s, rad/s, at the instants the sensors of `rows` (R,) describe
    (`retarget.conventions.state_row`).
    `links`: one link for every row, or one per row. The numbers MuJoCo's framepos/framelinvel/frameangvel
    sensors would give."""
    model = result.model
    data = _scratch(model)
    rows = np.asarray(rows, dtype=int)
    ids = [model.body(links).id] * len(rows) if isinstance(links, str) else [model.body(ln).id for ln in links]
    out = {"pos": np.empty((len(rows), 3)), "rot": np.empty((len(rows), 3, 3)), "linvel": np.empty((len(rows), 3)),
           "angvel": np.empty((len(rows), 3))}
    v6 = np.empty(6)
    for i, (j, body) in enumerate(zip(state_row(rows), ids)):
        data.qpos[:], data.qvel[:] = result.state_qpos[j], result.state_qvel[j]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_comVel(model, data)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, body, v6, 0)
        out["pos"][i], out["rot"][i] = data.xpos[body], data.xmat[body].reshape(3, 3)
        out["angvel"][i], out["linvel"][i] = v6[:3], v6[3:]
    return out


def energies(result: SimResult) -> tuple[np.ndarray, np.ndarray]:
    """Whole-body kinetic and potential energy (T,) J at each row's sensor instant (for reports)."""
    model = copy.deepcopy(result.model)
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    data = mujoco.MjData(model)
    T = len(result.times)
    ke, pe = np.empty(T), np.empty(T)
    for k, j in enumerate(state_row(np.arange(T))):
        data.qpos[:], data.qvel[:] = result.state_qpos[j], result.state_qvel[j]
        mujoco.mj_fwdPosition(model, data)
        mujoco.mj_fwdVelocity(model, data)
        mujoco.mj_energyPos(model, data)
        mujoco.mj_energyVel(model, data)
        pe[k], ke[k] = data.energy
    return ke, pe


def body_point_path(result: SimResult, link: str, offset=(0.0, 0.0, 0.0), plane=(0, 2)) -> dict:
    """A body point's path in a simulated fall (in the camera plane, axes `plane` of the world: x and z for a
    side view), with velocity, acceleration and jerk by finite differences of the recorded states: times (T,) s,
    position (T, 2) m, velocity, acceleration, jerk (T, 2)."""
    rows = np.arange(len(result.times))
    kin = link_motion_at(result, rows + 1, link)  # sensor row k + 1 describes state row k: the states themselves
    p = kin["pos"] + kin["rot"] @ np.asarray(offset)
    xy = p[:, list(plane)]
    t = result.times
    v = np.gradient(xy, t, axis=0)
    a = np.gradient(v, t, axis=0)
    j = np.gradient(a, t, axis=0)
    return {"times": t, "position": xy, "velocity": v, "acceleration": a, "jerk": j}


def self_contacts_at(result: SimResult, row: int) -> list[tuple[str, str, np.ndarray, float]]:
    """The robot's self-contacts at the instant sensor row `row` describes: (link a, link b, point (3,) world m,
    distance m (negative: penetration)) per contact, a and b sorted."""
    model = result.model
    data = _scratch(model)
    j = int(state_row([row])[0])
    data.qpos[:], data.qvel[:] = result.state_qpos[j], result.state_qvel[j]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    out = []
    for c in data.contact[: data.ncon]:
        b1, b2 = int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])
        if b1 == 0 or b2 == 0:  # the floor belongs to the world body
            continue
        a, b = sorted((model.body(b1).name, model.body(b2).name))
        out.append((a, b, np.array(c.pos), float(c.dist)))
    return out


def point_velocity_at(result: SimResult, row: int, link: str, point: np.ndarray) -> np.ndarray:
    """(3,) world velocity (m/s) of the point of `link` at world position `point` (3,) m, at the instant sensor
    row `row` describes."""
    m = link_motion_at(result, [row], link)
    return m["linvel"][0] + np.cross(m["angvel"][0], np.asarray(point) - m["pos"][0])


def floor_penetration(result: SimResult, rows) -> np.ndarray:
    """(R,) the deepest floor penetration (m, positive into the floor; 0 without floor contact) of the robot's
    shapes at recorded state rows `rows` (R,)."""
    model = result.model
    data = _scratch(model)
    floor = model.geom("floor").id
    out = []
    for j in rows:
        data.qpos[:], data.qvel[:] = result.state_qpos[j], result.state_qvel[j]
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        ds = [c.dist for c in data.contact[: data.ncon] if floor in (c.geom1, c.geom2)]
        out.append(-min(ds) if ds else 0.0)
    return np.array(out)
