"""The paper's validation measures on a tracked point, and the comparison of a tracked point with the same
body point of a simulated fall (time-aligned at impact). Plain numpy: no simulator needed."""

from __future__ import annotations

import numpy as np

IMPACT_WINDOW_S = 0.02  # s either side of the impact


def impact_measures(times: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, jerk: np.ndarray,
                    up: int = 1) -> dict:
    """Impact = peak acceleration magnitude. Measures over ±IMPACT_WINDOW_S: the vertical acceleration impulse
    (m/s, ∫ a_up dt over the frames' own intervals), the peak acceleration (m/s²), the peak jerk (m/s³), and the
    speed just before the impact. times (T,) s, even or not; velocity, acceleration, jerk: (T, D) with axis `up`
    vertical (positive up)."""
    acc = np.linalg.norm(acceleration, axis=1)
    k = int(np.nanargmax(acc))
    w = (times >= times[k] - IMPACT_WINDOW_S) & (times <= times[k] + IMPACT_WINDOW_S)
    dt = np.gradient(times)  # (T,) s: each sample's share of the time axis
    before = max(0, int(np.searchsorted(times, times[k] - IMPACT_WINDOW_S)) - 1)
    return {"time_s": float(times[k]), "vertical_acceleration_impulse_m_s": float(np.sum(acceleration[w, up] * dt[w])),
            "peak_acceleration_m_s2": float(acc[k]), "peak_jerk_m_s3": float(np.linalg.norm(jerk[w], axis=1).max()),
            "speed_before_m_s": float(np.linalg.norm(velocity[before]))}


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
