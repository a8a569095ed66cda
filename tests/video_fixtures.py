"""Synthetic high-speed video with a known marker trajectory (written by the tests)."""

from __future__ import annotations

import numpy as np

FPS = 500.0
W, H = 1280, 1024
M_PER_PX = 0.001  # 1 mm per pixel
G = 9.81


def write_png_folder(frames, folder, *, bits: int = 8):
    """Write frames (index, time, grey float image) as PNG files (8 or 16 bit) into `folder`; return it."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    scale, dtype = (65535, np.uint16) if bits == 16 else (255, np.uint8)
    for k, _, img in frames:
        cv2.imwrite(str(folder / f"f{k:04d}.png"), (np.clip(img, 0, 1) * scale).astype(dtype))
    return folder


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


# A simple articulated human falling backwards, seen from its left side (facing right), with joint markers.
SEGMENTS = {"shin": 0.45, "thigh": 0.45, "torso": 0.52, "neck_head": 0.26, "upper_arm": 0.3, "forearm": 0.27,
            "ankle_height": 0.08, "foot": 0.18}
MARKER_RADIUS_PX = {"head": 9, "shoulder": 8, "elbow": 5, "wrist": 4, "hip": 8, "knee": 6, "ankle": 5, "toe": 4}


# (t s, pelvis x m, pelvis z m, hip flexion, knee flexion, torso lean back, arm forward), angles in rad
HUMAN_KEYS = [(0.0, 0.0, 0.98, 0.0, 0.0, 0.0, 0.0), (0.2, 0.0, 0.98, 0.0, 0.0, 0.0, 0.0),
              (0.55, -0.05, 0.62, 1.0, 1.6, -0.2, 0.9), (0.85, -0.25, 0.15, 2.3, 2.3, 0.5, 1.2),
              (1.1, -0.45, 0.12, 2.3, 1.8, 1.45, 1.0), (1.4, -0.45, 0.12, 2.3, 1.8, 1.45, 1.0)]


def human_back_fall(t: np.ndarray) -> dict[str, np.ndarray]:
    """Joint positions (T, 2) m (x forward, z up) of a backward fall of a simple articulated human: squat, sit
    down, roll onto the back with the legs up and the arms forward (pelvis-rooted chain, keyframed angles)."""
    keys = np.array(HUMAN_KEYS)
    v = np.stack([np.interp(t, keys[:, 0], keys[:, c]) for c in range(1, 7)], 1)
    x, z, hipf, knee, lean, arm = v.T
    S = SEGMENTS
    hip = np.stack([x, z], 1)

    def d(a: np.ndarray, length: float) -> np.ndarray:  # a segment hanging down, turned forward by a
        return length * np.stack([np.sin(a), -np.cos(a)], 1)

    knee_p = hip + d(hipf, S["thigh"])
    ankle = knee_p + d(hipf - knee, S["shin"])
    toe = ankle + np.array([S["foot"], -0.05])  # the foot stays flat
    shoulder = hip + S["torso"] * np.stack([-np.sin(lean), np.cos(lean)], 1)
    tuck = 0.5 * np.clip((t - 0.2) / 0.4, 0, 1)  # the chin tucks as the fall starts
    head = shoulder + S["neck_head"] * np.stack([-np.sin(lean - tuck), np.cos(lean - tuck)], 1)
    elbow = shoulder + d(arm + lean * 0.3, S["upper_arm"])
    wrist = elbow + d(arm + lean * 0.3 + 0.5, S["forearm"])
    return {"head": head, "shoulder": shoulder, "elbow": elbow, "wrist": wrist, "hip": hip, "knee": knee_p,
            "ankle": ankle, "toe": toe}


def render_human(fps: float = 100.0, duration: float = 1.4, *, width: int = 900, height: int = 700,
                 m_per_px: float = 0.0035, origin_px: tuple[float, float] = (560.0, 640.0), noise: float = 0.01):
    """Frames (index, time, grey image) of the marked human and the true joint positions (m) and pixels."""
    import cv2

    rng = np.random.default_rng(1)
    t = np.arange(int(duration * fps)) / fps
    truth = human_back_fall(t)
    px = {n: np.stack([origin_px[0] + p[:, 0] / m_per_px, origin_px[1] - p[:, 1] / m_per_px], 1)
          for n, p in truth.items()}
    frames = []
    for k in range(len(t)):
        img = np.full((height, width), 0.3, np.float32)
        for n, p in px.items():
            c = (int(round(p[k, 0] * 16)), int(round(p[k, 1] * 16)))
            cv2.circle(img, c, MARKER_RADIUS_PX[n] * 16, 0.95, -1, cv2.LINE_AA, 4)
        img += rng.normal(0, noise, img.shape).astype(np.float32)
        frames.append((k, t[k], img))
    return frames, truth, px


def textured_background(shape: tuple[int, int], *, level: float = 0.35, contrast: float = 0.08,
                        scale_px: float = 6.0, seed: int = 0) -> np.ndarray:
    """A static textured background (H, W) float32: Gaussian noise smoothed over `scale_px` px, mean `level`,
    standard deviation `contrast`."""
    import cv2

    z = cv2.GaussianBlur(np.random.default_rng(seed).standard_normal(shape).astype(np.float32), (0, 0), scale_px,
                         borderType=cv2.BORDER_REFLECT)
    return np.clip(level + contrast * (z - z.mean()) / z.std(), 0, 1).astype(np.float32)


def render_marker_on_texture(n_frames: int = 150, *, size: tuple[int, int] = (256, 256), fps: float = 500.0,
                             radius: float = 5.0, level: float = 0.9, exposure: float = 0.001, subframes: int = 9,
                             supersample: int = 8, noise: float = 0.01, seed: int = 0):
    """A small round marker (radius px, grey `level`) thrown across a static textured background: x = 60 + 150 t,
    y = 50 - 300 t + g t² / 2 px (2 mm per px, up to 2.4 px per frame), box exposure of `exposure` s (motion blur:
    `subframes` positions, each pixel sampled supersample² times), Gaussian sensor noise. Returns the frames (index,
    time s, (H, W) float32) and the true exposure-averaged centres (T, 2) px."""
    H, W = size
    rng = np.random.default_rng(seed)
    bg = textured_background(size, seed=seed + 1)
    sub = ((np.arange(subframes) + 0.5) / subframes - 0.5) * exposure
    t = (np.arange(n_frames) / fps)[:, None] + sub[None, :]  # (T, subframes) s
    centres = np.stack([60 + 150 * t, 50 - 300 * t + 0.5 * (G / 0.002) * t ** 2], -1)  # (T, subframes, 2) px
    off = (np.arange(supersample) + 0.5) / supersample - 0.5
    half = int(np.ceil(radius + 4))
    frames = []
    for k in range(n_frames):
        img = bg.copy()
        cx, cy = (int(round(v)) for v in centres[k].mean(axis=0))
        xs = (cx - half + np.arange(2 * half + 1)[:, None] + off).ravel()  # sample points across the patch
        ys = (cy - half + np.arange(2 * half + 1)[:, None] + off).ravel()
        cover = np.mean([(ys[:, None] - y) ** 2 + (xs[None, :] - x) ** 2 <= radius ** 2 for x, y in centres[k]], 0)
        cover = cover.reshape(2 * half + 1, supersample, 2 * half + 1, supersample).mean(axis=(1, 3))
        patch = img[cy - half:cy + half + 1, cx - half:cx + half + 1]
        img[cy - half:cy + half + 1, cx - half:cx + half + 1] = patch * (1 - cover) + level * cover
        frames.append((k, k / fps, (img + rng.normal(0, noise, img.shape)).astype(np.float32)))
    return frames, centres.mean(axis=1)
