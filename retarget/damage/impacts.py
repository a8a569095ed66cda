"""Impacts: the start of a new floor contact by a robot link after the reaction starts, approaching at
`IMPACT_MIN_SPEED` or faster (contact gaps shorter than `DEBOUNCE_S` do not count; slower contacts are the robot
settling), and the period after each one over which its loads count."""

from __future__ import annotations

import numpy as np

from retarget.damage.report import Impact, SelfImpact
from retarget.robots import sensors
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import shaped_links
from retarget.sim.result import (
    SimResult,
    any_contact_found,
    contact_found,
    contact_point,
    link_motion_at,
    point_velocity_at,
    self_contacts_at,
)

DEBOUNCE_S = 0.01
IMPACT_MIN_SPEED = 0.1  # m/s: slower new contacts (settling on the floor) are not impacts
IMPACT_FULL_SPEED = 0.3  # m/s: from here an impact's window counts whole; between the two it counts in proportion,
# so a contact at 0.19 or 0.21 m/s cannot switch a whole window of loads on or off (the score stays continuous)


def debounce(on: np.ndarray, gap: int) -> np.ndarray:
    """(T, B) bool with every False run of at most `gap` steps between two True steps filled in."""
    out = np.array(on, dtype=bool)
    T = len(out)
    for b in np.nonzero(out.any(axis=0))[0]:  # most links never touch
        d = np.diff(np.concatenate([[0], out[:, b].astype(np.int8), [0]]))
        starts, stops = np.flatnonzero(d == 1), np.flatnonzero(d == -1)  # True runs [start, stop)
        short = starts[1:] - stops[:-1] <= gap  # the False run between two True runs, its length
        if short.any():
            fill = np.zeros(T + 1, dtype=np.int32)
            np.add.at(fill, stops[:-1][short], 1)
            np.add.at(fill, starts[1:][short], -1)
            out[:, b] |= np.cumsum(fill[:T]) > 0
    return out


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


def find_self_impacts(result: SimResult, robot: Robot, after: np.ndarray) -> list[SelfImpact]:
    """The self-impacts of a fall after the reaction starts: each start of a contact between two of the robot's
    links (from the any-contact minus the floor-contact sensors; gaps shorter than DEBOUNCE_S joined) whose
    contact points approached each other at IMPACT_MIN_SPEED or faster (taken one sample before contact); one per
    pair and instant, in time order. Empty for a model built without self-collisions."""
    links = shaped_links(robot)
    if sensors.any_contact(links[0]) not in result.sensors:
        return []
    touching = (any_contact_found(result, links) - contact_found(result, links)) > 0
    touching = debounce(touching, int(round(DEBOUNCE_S / result.meta["timestep_s"])))
    onset = touching & ~np.vstack([touching[:1], touching[:-1]])
    onset[0] = False
    onset &= after[:, None]
    out = []
    for step in np.unique(np.nonzero(onset)[0]):
        starting = {links[k] for k in np.nonzero(onset[step])[0]}
        reported = set()
        for a, b, point, _ in sorted(self_contacts_at(result, int(step)), key=lambda c: c[3]):  # deepest first
            if (a, b) in reported or not {a, b} & starting:
                continue
            reported.add((a, b))
            before = max(int(step) - 1, 0)
            v = point_velocity_at(result, before, a, point) - point_velocity_at(result, before, b, point)
            speed = float(np.linalg.norm(v))
            if speed >= IMPACT_MIN_SPEED:
                out.append(SelfImpact(float(result.times[step]), a, b, speed))
    return out


def impact_weight(speed: float) -> float:
    """How much of an impact's window counts (0..1): a linear ramp from IMPACT_MIN_SPEED to IMPACT_FULL_SPEED."""
    return float(np.clip((speed - IMPACT_MIN_SPEED) / (IMPACT_FULL_SPEED - IMPACT_MIN_SPEED), 0.0, 1.0))


def impact_spans(times: np.ndarray, impacts: list[Impact | SelfImpact], window: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each impact's own period [t_impact, t_impact + window) (s) as rows: starts (I,), ends (I,) (exclusive) and
    the share of it that counts, `impact_weight` (I,). Periods may overlap: each impact counts the loads of its own
    period, so impacts closer together never count less than the same impacts apart."""
    t0 = np.array([imp.time for imp in impacts], dtype=float)
    starts = np.searchsorted(times, t0 - 1e-12)
    ends = np.searchsorted(times, t0 + window - 1e-12)
    return starts, ends, np.array([impact_weight(imp.speed) for imp in impacts], dtype=float)


def span_rows(n_rows: int, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(R,) the rows inside at least one of the periods [starts, ends) (their union), in order."""
    inside = np.zeros(n_rows + 1, dtype=int)
    np.add.at(inside, starts, 1)
    np.add.at(inside, ends, -1)
    return np.nonzero(np.cumsum(inside[:-1]) > 0)[0]


def first_contact(robot: Robot, impacts: list[Impact]) -> Impact | None:
    """The first impact of a link that is not a foot (the feet stand on the floor before the fall); of links that
    strike in the same step, the fastest (`impacts` are in time order)."""
    feet = foot_links(robot)
    hits = [imp for imp in impacts if imp.link not in feet]
    return max((imp for imp in hits if imp.time == hits[0].time), key=lambda imp: imp.speed) if hits else None
