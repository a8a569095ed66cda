"""The paper's validation measures on a tracked point, and the comparison of a tracked point with the same
body point of a simulated fall (time-aligned at impact)."""

from __future__ import annotations

import numpy as np

from retarget.sim.result import SimResult, kinematics_at

IMPACT_WINDOW_S = 0.02  # s either side of the impact


def impact_measures(times: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, jerk: np.ndarray,
                    up: int = 1) -> dict:
    """Impact = peak acceleration magnitude. Measures over ±IMPACT_WINDOW_S: the vertical acceleration impulse
    (m/s, ∫ a_up dt), the peak acceleration (m/s²), the peak jerk (m/s³), and the speed just before the impact.
    velocity, acceleration, jerk: (T, D) with axis `up` vertical (positive up)."""
    acc = np.linalg.norm(acceleration, axis=1)
    k = int(np.nanargmax(acc))
    w = (times >= times[k] - IMPACT_WINDOW_S) & (times <= times[k] + IMPACT_WINDOW_S)
    dt = float(np.median(np.diff(times)))
    before = max(0, int(np.searchsorted(times, times[k] - IMPACT_WINDOW_S)) - 1)
    return {"time_s": float(times[k]), "vertical_acceleration_impulse_m_s": float(np.sum(acceleration[w, up]) * dt),
            "peak_acceleration_m_s2": float(acc[k]), "peak_jerk_m_s3": float(np.linalg.norm(jerk[w], axis=1).max()),
            "speed_before_m_s": float(np.linalg.norm(velocity[before]))}


def simulated_point(result: SimResult, link: str, offset=(0.0, 0.0, 0.0), plane=(0, 2)) -> dict:
    """A body point's path in a simulated fall (in the camera plane, axes `plane` of the world: x and z for a
    side view), with velocity, acceleration and jerk by finite differences of the recorded states."""
    rows = np.arange(len(result.times))
    kin = kinematics_at(result, rows + 1, link)  # row k + 1's instant is row k's state
    p = kin["pos"] + kin["rot"] @ np.asarray(offset)
    xy = p[:, list(plane)]
    t = result.times
    v = np.gradient(xy, t, axis=0)
    a = np.gradient(v, t, axis=0)
    j = np.gradient(a, t, axis=0)
    return {"times": t, "position": xy, "velocity": v, "acceleration": a, "jerk": j}


def compare(tracked: dict, simulated: dict) -> dict:
    """Tracked vs simulated (both dicts of times (T,), velocity, acceleration, jerk (T, 2)), aligned at their
    impacts; differences of speed (RMS over ±0.2 s around the impact) and of the impact measures."""
    mt = impact_measures(tracked["times"], tracked["velocity"], tracked["acceleration"], tracked["jerk"])
    ms = impact_measures(simulated["times"], simulated["velocity"], simulated["acceleration"], simulated["jerk"])
    shift = ms["time_s"] - mt["time_s"]
    t = tracked["times"]
    near = np.abs(t - mt["time_s"]) <= 0.2
    sim_speed = np.interp(t + shift, simulated["times"], np.linalg.norm(simulated["velocity"], axis=1))
    tr_speed = np.linalg.norm(tracked["velocity"], axis=1)
    diff = tr_speed[near] - sim_speed[near]
    return {"time_shift_s": float(shift), "tracked": mt, "simulated": ms,
            "speed_rms_difference_m_s": float(np.sqrt(np.nanmean(diff ** 2))),
            "ratios_tracked_over_simulated": {k: (mt[k] / ms[k] if ms[k] else None)
                                              for k in mt if k != "time_s"},
            "aligned": {"time_s": (t[near] - mt["time_s"]).tolist(), "tracked_speed": tr_speed[near].tolist(),
                        "simulated_speed": sim_speed[near].tolist()}}
