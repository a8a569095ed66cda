"""Position → velocity, acceleration and jerk from noisy tracked positions, each with its noise floor.

- `rts` (default): an impact-aware Rauch-Tung-Striebel smoother with a constant-jerk model. Its process noise is
  chosen by maximum likelihood; frames where the innovation jumps (impacts) get far more process noise in a second
  pass, so impact peaks survive (fixed low-pass filters cut them). Missing samples (NaN) are bridged.
- `butterworth`: zero-lag 2nd-order Butterworth (filtfilt), cutoff by Winter's residual analysis.
- `savgol`: Savitzky-Golay polynomial fits, derivatives analytic.

Noise floors: the standard deviation each estimate would have from measurement noise alone (the measurement
noise is estimated from the data: MAD of second differences).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from retarget.errors import RetargetError

METHODS = ("rts", "butterworth", "savgol")


def measurement_noise(x: np.ndarray) -> float:
    """Robust estimate of white measurement noise (same units as x) from second differences."""
    d2 = np.diff(x[np.isfinite(x)], 2)
    if len(d2) < 5:
        return 0.0
    return float(np.median(np.abs(d2 - np.median(d2))) / 0.6745 / np.sqrt(6.0))


def _fill(x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x)
    if ok.all():
        return x
    if ok.sum() < 2:
        raise RetargetError("too few valid samples to differentiate")
    idx = np.arange(len(x))
    return np.interp(idx, idx[ok], x[ok])


def savgol(x: np.ndarray, dt: float, window: int = 15, order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(4, T) position and its first three derivatives, and (4,) noise floors."""
    xf = _fill(x)
    sigma = measurement_noise(x)
    out, floors = [], []
    for k in range(4):
        out.append(signal.savgol_filter(xf, window, order, deriv=k, delta=dt))
        c = signal.savgol_coeffs(window, order, deriv=k, delta=dt)
        floors.append(sigma * float(np.sqrt(np.sum(c * c))))
    return np.array(out), np.array(floors)


def residual_cutoff(x: np.ndarray, dt: float) -> float:
    """Winter's residual analysis: the cutoff (Hz) where the residual meets the line fitted to its noise tail."""
    fs = 1.0 / dt
    xf = _fill(x)
    fcs = np.linspace(0.5, 0.45 * fs * 0.5, 60)
    res = []
    for fc in fcs:
        b, a = signal.butter(2, fc / (fs / 2))
        res.append(np.sqrt(np.mean((xf - signal.filtfilt(b, a, xf)) ** 2)))
    res = np.array(res)
    tail = fcs > 0.6 * fcs[-1]
    slope, icpt = np.polyfit(fcs[tail], res[tail], 1)
    above = np.nonzero(res <= icpt)[0]
    return float(fcs[above[0]] if len(above) else fcs[-1])


def butterworth(x: np.ndarray, dt: float, cutoff: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """(4, T) filtered position and finite-difference derivatives, (4,) noise floors, and the cutoff (Hz)."""
    fs = 1.0 / dt
    fc = residual_cutoff(x, dt) if cutoff is None else cutoff
    b, a = signal.butter(2, fc / (fs / 2))
    out = [signal.filtfilt(b, a, _fill(x))]
    for _ in range(3):
        out.append(np.gradient(out[-1], dt))
    # noise floors from the filter's response: white noise through |H|^4 (filtfilt) and k differentiations
    w, h = signal.freqz(b, a, worN=2048, fs=fs)
    sigma = measurement_noise(x)
    floors = [sigma * float(np.sqrt(np.mean(np.abs(h) ** 4 * (2 * np.pi * w) ** (2 * k)))) for k in range(4)]
    return np.array(out), np.array(floors), fc


def _kalman(z: np.ndarray, dt: float, r: float, q: np.ndarray):
    """Forward constant-jerk Kalman filter; q (T,) snap spectral densities per step. Returns filtered states,
    covariances, predictions and the log-likelihood."""
    F = np.array([[1, dt, dt ** 2 / 2, dt ** 3 / 6], [0, 1, dt, dt ** 2 / 2], [0, 0, 1, dt], [0, 0, 0, 1]])
    G = np.array([dt ** 4 / 24, dt ** 3 / 6, dt ** 2 / 2, dt])
    Q0 = np.outer(G, G) / dt  # white snap of unit density over one step
    T = len(z)
    x = np.array([z[np.isfinite(z)][0], 0, 0, 0], float)
    P = np.diag([r, 1e2, 1e6, 1e10])
    xs, Ps, xp, Pp = np.zeros((T, 4)), np.zeros((T, 4, 4)), np.zeros((T, 4)), np.zeros((T, 4, 4))
    ll = 0.0
    for k in range(T):
        if k:
            x, P = F @ x, F @ P @ F.T + q[k] * Q0
        xp[k], Pp[k] = x, P
        if np.isfinite(z[k]):
            s = P[0, 0] + r
            innov = z[k] - x[0]
            K = P[:, 0] / s
            x = x + K * innov
            P = P - np.outer(K, P[0, :])
            ll += -0.5 * (np.log(2 * np.pi * s) + innov * innov / s)
        xs[k], Ps[k] = x, P
    return F, xs, Ps, xp, Pp, ll


def _rts(F, xs, Ps, xp, Pp):
    out, cov = xs.copy(), Ps.copy()
    for k in range(len(xs) - 2, -1, -1):
        C = Ps[k] @ F.T @ np.linalg.inv(Pp[k + 1])
        out[k] = xs[k] + C @ (out[k + 1] - xp[k + 1])
        cov[k] = Ps[k] + C @ (cov[k + 1] - Pp[k + 1]) @ C.T
    return out, cov


def rts(x: np.ndarray, dt: float, impact_gain: float = 1e5) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """(4, T) smoothed position, velocity, acceleration, jerk; (4,) median noise floors; impact frames."""
    sigma = max(measurement_noise(x), 1e-9)
    r = sigma * sigma
    T = len(x)
    best = None
    for q in np.logspace(-2, 8, 21) * r / dt ** 7 * 1e-6:
        res = _kalman(x, dt, r, np.full(T, q))
        if best is None or res[-1] > best[1]:
            best = (q, res[-1], res)
    q, _, (F, xs, Ps, xp, Pp, _) = best
    innov = np.where(np.isfinite(x), (x - xp[:, 0]) / np.sqrt(Pp[:, 0, 0] + r), 0.0)
    innov[:8] = 0.0  # the filter's start-up transient is no impact
    impacts = [int(k) for k in np.nonzero(np.abs(innov) > 5.0)[0]]
    qs = np.full(T, q)
    for k in impacts:
        qs[max(0, k - 1):k + 2] = q * impact_gain
    F, xs, Ps, xp, Pp, _ = _kalman(x, dt, r, qs)
    sm, cov = _rts(F, xs, Ps, xp, Pp)
    floors = np.sqrt(np.median(np.stack([cov[:, i, i] for i in range(4)]), axis=1))
    return sm.T, floors, impacts


def kinematics(pos: np.ndarray, times: np.ndarray, method: str = "rts") -> dict:
    """Per point: positions (T, P, D) m → smoothed position, velocity, acceleration, jerk (T, P, D), speed
    (T, P) and per-axis noise floors (P, D, 4)."""
    if method not in METHODS:
        raise RetargetError(f"unknown smoother {method!r}", fix=f"use one of {', '.join(METHODS)}")
    dt = float(np.median(np.diff(times)))
    T, P, D = pos.shape
    out = np.zeros((4, T, P, D))
    floors = np.zeros((P, D, 4))
    extra: dict = {"impact_frames": {}, "cutoff_hz": {}}
    for p in range(P):
        for d in range(D):
            if method == "rts":
                est, fl, imp = rts(pos[:, p, d], dt)
                extra["impact_frames"].setdefault(p, []).extend(imp)
            elif method == "butterworth":
                est, fl, fc = butterworth(pos[:, p, d], dt)
                extra["cutoff_hz"][f"{p}:{d}"] = fc
            else:
                est, fl = savgol(pos[:, p, d], dt)
            out[:, :, p, d] = est
            floors[p, d] = fl
    return {"method": method, "dt": dt, "position": out[0], "velocity": out[1], "acceleration": out[2],
            "jerk": out[3], "speed": np.linalg.norm(out[1], axis=-1), "noise_floor": floors, **extra}
