"""Time-series filters the damage measures share: a centred moving average (a low-pass at a stated bandwidth), the
white top-hat that splits a load into its impact part and its quasi-static part (weight bearing), and a
Savitzky-Golay smoother for evenly spaced samples."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

QUASI_STATIC_S = 0.1  # s: a load held this long or longer is held (weight bearing, a stalled servo), not an impact


def rows_for(seconds: float, timestep: float) -> int:
    """How many rows of a record at `timestep` (s) span `seconds` (s): at least 1."""
    return max(1, int(round(seconds / timestep)))


def moving_average(x: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over `width` rows along axis 0 of x (T, ...), edges held; width 1: x itself.
    A moving average of width w·dt passes frequencies up to about 0.44 / (w·dt) (its -3 dB point)."""
    return x if width <= 1 else uniform_filter1d(np.asarray(x, dtype=float), width, axis=0, mode="nearest")


def quasi_static(x: np.ndarray, width: int, periods: np.ndarray | None = None) -> np.ndarray:
    """The quasi-static part of loads x (T, ...): their morphological opening along axis 0 with a flat element of
    `width` rows (a running minimum, then a running maximum). A load held for `width` rows or longer (standing,
    lying on the floor, a slow re-contact taking the weight) is kept whole; a peak shorter than that (an impact) is
    cut down to the level around it. Never above x, so x - quasi_static(x) >= 0 (the white top-hat).

    `periods` (T,) bool marks the rows inside impacts' periods. Inside each episode of impacts (the runs of
    `periods` less than `width` rows apart, joined) the quasi-static part is at most the level x holds over the
    `width` rows before the episode or over the `width` rows after it, whichever is higher (`held_around`): weight
    bearing is held outside the impacts too, while impacts so close together that their loads overlap for `width`
    rows or longer are not (without the cap the opening took such a chain for weight bearing, and the same impacts
    scored up to 30 % less clustered than apart: tests/test_damage_properties.py)."""
    if width <= 1:
        return np.zeros_like(x, dtype=float)
    lo = minimum_filter1d(x, width, axis=0, mode="nearest")
    # the running maximum over the reflected window (for an even width scipy's window is [i - w/2, i + w/2 - 1], its
    # reflection one row later): with the same window the result rose above x at a falling edge and lagged a rising
    # one by a row (a slow re-contact's weight counted as W · dt)
    q = maximum_filter1d(lo, width, axis=0, mode="nearest", origin=-1 if width % 2 == 0 else 0)
    if periods is not None:
        for a, b, cap in held_around(x, periods, width):
            q[a:b] = np.minimum(q[a:b], cap)
    return q


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The runs of True in `mask` (T,) bool as (start, end) rows, end exclusive, in order."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(edges == 1)[0].tolist(), np.nonzero(edges == -1)[0].tolist()))


def episodes(mask: np.ndarray, gap: int) -> list[tuple[int, int]]:
    """The runs of True in `mask` (T,) bool (`runs`) with those fewer than `gap` rows apart joined: (start, end)."""
    out: list[tuple[int, int]] = []
    for a, b in runs(mask):
        if out and a - out[-1][1] < gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


@lru_cache(maxsize=16)
def _savgol_rows(window: int, order: int, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Savitzky-Golay estimates as matrices (position and its first three derivatives): the interior's (4,
    window) over a centred window, and the first and last window // 2 samples' (4, window // 2, window) from the
    first and last windows' fits, for samples `delta` s apart."""
    half = window // 2
    pos = np.arange(window, dtype=float)
    coef = np.linalg.pinv(np.vander(pos - half, order + 1, increasing=True))  # (order + 1, window)
    fact = np.array([1.0, 1.0, 2.0, 6.0]) / delta ** np.arange(4)  # d^k/dt^k of (t / delta)^k at 0, times k!
    centre = coef[:4] * fact[:, None]
    def at(points: np.ndarray) -> np.ndarray:  # (4, len(points), window): derivative k of the fit at the points
        return np.stack([np.stack([sum(coef[m] * np.prod(range(m - k + 1, m + 1)) * (p - half) ** (m - k)
                                       for m in range(k, order + 1)) for p in points]) / delta ** k
                         for k in range(4)])
    return centre, at(pos[:half]), at(pos[window - half:])


def savgol_even(x: np.ndarray, window: int, order: int, delta: float) -> np.ndarray:
    """(4, F, ...) the position and its first three derivatives of samples x (F, ...) `delta` s apart, by
    Savitzky-Golay fits of `order` over `window` samples (odd; `retarget.tracking.smoothing.savgol` on even times,
    scipy's filter in mode "interp": at the ends the first and last windows' fits), with the fit matrices computed
    once per (window, order, delta)."""
    x = np.asarray(x, dtype=float)
    if window % 2 == 0 or len(x) < window or order >= window or order < 3:
        raise ValueError(f"an odd window of at least {order + 1} samples, at most the {len(x)} given, is needed")
    centre, first, last = _savgol_rows(window, order, float(delta))
    half = window // 2
    out = np.empty((4, *x.shape))
    out[:, half:len(x) - half] = np.einsum("kw,f...w->kf...", centre, sliding_window_view(x, window, axis=0))
    out[:, :half] = np.einsum("kpw,w...->kp...", first, x[:window])
    out[:, len(x) - half:] = np.einsum("kpw,w...->kp...", last, x[len(x) - window:])
    return out


def held_time(over: np.ndarray, dt: float, gap: int) -> np.ndarray:
    """(n,) s: per column of `over` (T, n) bool (rows dt s apart), the time of its episodes (`episodes`, runs fewer
    than `gap` rows apart joined) that last longer than QUASI_STATIC_S, less QUASI_STATIC_S each: how long a load
    above a limit is held beyond what an impact lasts."""
    tol = rows_for(QUASI_STATIC_S, dt)
    out = np.zeros(over.shape[1])
    for j in np.nonzero(over.any(axis=0))[0]:  # most joints never pass their rating
        out[j] = sum(max(0, b - a - tol) for a, b in episodes(over[:, j], gap)) * dt
    return out


def held_around(x: np.ndarray, periods: np.ndarray, width: int) -> list[tuple[int, int, np.ndarray]]:
    """Per episode [a, b) of `periods` (T,) bool (`episodes` joining runs fewer than `width` rows apart): (a, b, the
    level x (T, ...) holds just outside it), the level being the higher of x's minimum over the `width` rows before
    the episode and over the `width` rows after it (shape x.shape[1:]; 0 where the record has neither)."""
    out = []
    for a, b in episodes(periods, width):
        held = [x[max(a - width, 0):a].min(axis=0)] if a > 0 else []
        held += [x[b:b + width].min(axis=0)] if b < len(x) else []
        out.append((a, b, np.max(held, axis=0) if held else np.zeros(x.shape[1:])))
    return out


def impact_part(x: np.ndarray, width: int, periods: np.ndarray | None = None) -> np.ndarray:
    """x minus its quasi-static part (`quasi_static`, capped inside `periods` where given): the loads (T, ...) of
    impacts only, >= 0."""
    return x - quasi_static(x, width, periods)
