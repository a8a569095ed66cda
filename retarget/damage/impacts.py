"""Impacts: the start of a new floor contact by a robot link after the reaction starts, approaching at
`IMPACT_MIN_SPEED` or faster (contact gaps shorter than `DEBOUNCE_S` do not count; slower contacts are the robot
settling), and the impulse windows after them."""

from __future__ import annotations

import numpy as np

from retarget.damage.report import Impact
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import shaped_links
from retarget.sim.result import SimResult, contact_found, contact_point, link_motion_at

DEBOUNCE_S = 0.01
IMPACT_MIN_SPEED = 0.2  # m/s: slower new contacts (settling on the floor) are not impacts


def debounce(on: np.ndarray, gap: int) -> np.ndarray:
    """(T, B) bool with every False run of at most `gap` steps between two True steps filled in."""
    T = len(on)
    idx = np.arange(T)[:, None]
    last = np.maximum.accumulate(np.where(on, idx, -1), axis=0)  # last True at or before each step (-1: none)
    nxt = np.minimum.accumulate(np.where(on, idx, T)[::-1], axis=0)[::-1]  # next True at or after (T: none)
    return on | ((last >= 0) & (nxt < T) & (nxt - last - 1 <= gap))


def foot_links(robot: Robot) -> set[str]:
    """The shaped links carrying the feet (the nearest shaped ancestor-or-self of each foot frame)."""
    parent = {j.child: j.parent for j in robot.joints + robot.fixed_joints}
    out = set()
    for key in ("left_foot", "right_foot"):
        ln = robot.frames[key]
        while ln is not None and not robot.links[ln][1]:
            ln = parent.get(ln)
        if ln:
            out.add(ln)
    return out


def find_impacts(result: SimResult, robot: Robot, after: np.ndarray) -> list[Impact]:
    """The impacts of a fall after the reaction starts (`after` (T,) bool): per shaped link, each start of a
    floor contact (gaps shorter than DEBOUNCE_S joined) whose contact point approached at IMPACT_MIN_SPEED or
    faster, with that speed taken one sample before contact; in time order."""
    t = result.times
    links = shaped_links(robot)
    touching = contact_found(result, links) > 0
    touching = debounce(touching, int(round(DEBOUNCE_S / result.meta["timestep_s"])))
    onset = touching & ~np.vstack([touching[:1], touching[:-1]])
    onset[0] = False
    onset &= after[:, None]
    onsets = sorted(zip(*np.nonzero(onset)), key=lambda x: (x[0], x[1]))
    if not onsets:
        return []
    steps = np.array([st for st, _ in onsets])
    onset_links = [links[b] for _, b in onsets]
    at = link_motion_at(result, steps, onset_links)
    before = link_motion_at(result, np.maximum(steps - 1, 0), onset_links)  # approach: the sample before
    r_world = contact_point(result, steps, onset_links) - at["pos"]
    v = before["linvel"] + np.cross(before["angvel"], r_world)  # (onsets, 3) contact point velocity
    speed = np.linalg.norm(v, axis=1)
    return [Impact(float(t[step]), links[b], float(speed[i]), float(-v[i, 2]))
            for i, (step, b) in enumerate(onsets) if speed[i] >= IMPACT_MIN_SPEED]


def window_rows(times: np.ndarray, impacts: list[Impact], window: float) -> np.ndarray:
    """(R,) the rows inside the union of the windows [t_impact, t_impact + window) (s)."""
    in_window = np.zeros(len(times), dtype=bool)
    for imp in impacts:
        in_window |= (times >= imp.time - 1e-12) & (times < imp.time + window - 1e-12)
    return np.nonzero(in_window)[0]


def first_contact(robot: Robot, impacts: list[Impact]) -> Impact | None:
    """The first impact of a link that is not a foot (the feet stand on the floor before the fall)."""
    feet = foot_links(robot)
    return next((imp for imp in impacts if imp.link not in feet), None)
