"""Synthetic high-speed video with a known marker trajectory (written by the tests)."""

from __future__ import annotations

import numpy as np

FPS = 500.0
W, H = 1280, 1024
M_PER_PX = 0.001  # 1 mm per pixel
G = 9.81


def trajectory(t: np.ndarray, t_impact: float = 0.2, tau: float = 0.010, e: float = 0.3):
    """Vertical marker motion (m, downward positive): free fall from rest, a half-sine impact of duration tau
    that turns the velocity v to -e v, then free flight. Returns position, velocity, acceleration at t."""
    fine = np.arange(0, t.max() + 0.01, 1e-6)
    v_i = G * t_impact
    A = np.pi * (1 + e) * v_i / (2 * tau)
    acc = np.full_like(fine, G)
    pulse = (fine >= t_impact) & (fine < t_impact + tau)
    acc[pulse] = G - A * np.sin(np.pi * (fine[pulse] - t_impact) / tau)
    vel = np.concatenate([[0.0], np.cumsum((acc[1:] + acc[:-1]) / 2 * 1e-6)])
    pos = np.concatenate([[0.0], np.cumsum((vel[1:] + vel[:-1]) / 2 * 1e-6)])
    return np.interp(t, fine, pos), np.interp(t, fine, vel), np.interp(t, fine, acc), A


def render(n_frames: int = 200, *, x0: float = 640.3, y0: float = 300.7, noise: float = 0.01,
           exposure: float = 0.0005, occlude: tuple[int, int] | None = None, seed: int = 0):
    """Yield (index, time, frame) of a bright disk marker with a dark ring on a grey background, blurred over the
    exposure, with Gaussian sensor noise; and the true exposure-averaged positions (n, 2) px."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / FPS
    sub = np.linspace(-exposure / 2, exposure / 2, 5)
    truth = np.zeros((n_frames, 2))
    frames = []
    yy, xx = np.mgrid[0:H, 0:W]
    for k in range(n_frames):
        img = np.full((H, W), 0.35, np.float32)
        ys = y0 + trajectory(np.clip(t[k] + sub, 0, None))[0] / M_PER_PX
        truth[k] = [x0, ys.mean()]
        if occlude and occlude[0] <= k < occlude[1]:
            pass  # something covers the marker
        else:
            cy = int(ys.mean())
            r0, r1 = max(0, cy - 40), min(H, cy + 41)
            patch = np.zeros((r1 - r0, 81), np.float32)
            for y in ys:
                d = np.hypot(xx[r0:r1, int(x0) - 40:int(x0) + 41] - x0, yy[r0:r1, int(x0) - 40:int(x0) + 41] - y)
                disk = np.clip(7.0 - d + 0.5, 0, 1)
                ring = np.clip(11.0 - d + 0.5, 0, 1) - disk
                patch += (0.95 * disk + 0.05 * ring + 0.35 * (1 - disk - ring)) / len(ys)
            img[r0:r1, int(x0) - 40:int(x0) + 41] = patch
        img += rng.normal(0, noise, img.shape).astype(np.float32)
        frames.append((k, t[k], img))
    return frames, truth
