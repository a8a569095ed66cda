"""Find the falls in a long human clip (a LAFAN1 take holds several falls and get-ups).

From the pelvis height h(t) (smoothed over 0.1 s) and the standing pelvis height h_s (90th percentile):
- a fall is a drop from above 0.75 h_s to below 0.45 h_s, by at least 0.4 h_s from its onset; the next one
  needs the pelvis back above 0.75 h_s;
- onset: the last frame before the drop whose pelvis descent speed is below 0.2 m/s while above 0.6 h_s;
- impact: the first frame after onset where a body point other than the feet comes within 0.1 m of the floor
  (0.15 m for the pelvis and hips, whose joint centres sit higher when the body touches): the first contact
  body; when none does, the frame of peak descent speed;
- end: the first frame, not before the impact, where the pelvis is within 2 cm of its lowest point of the fall.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from retarget.errors import RetargetError
from retarget.mocap.motion import Motion

CONTACT_HEIGHT_M = 0.10
# a joint centre is this far above the floor when the body around it touches: the pelvis (buttocks) sits higher
CONTACT_HEIGHT_BY_KEYPOINT = {"pelvis": 0.15, "l_hip": 0.15, "r_hip": 0.15}
NON_FOOT = ("head", "head_top", "chest", "pelvis", "l_shoulder", "r_shoulder", "l_elbow", "r_elbow",
            "l_wrist", "r_wrist", "l_knee", "r_knee", "l_hip", "r_hip")


@dataclass(frozen=True)
class HumanFall:
    """One human fall found in a clip (not a robot's scored fall): frames (into the clip) and times (s), drop of
    the pelvis (m), peak descent speed (m/s), and the body point that reached the floor first."""

    index: int
    onset: int
    impact: int
    end: int
    onset_s: float
    impact_s: float
    end_s: float
    drop_m: float
    peak_descent_speed: float
    first_contact: str

    def as_dict(self) -> dict:
        return asdict(self)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, k, mode="valid")


def find_falls(motion: Motion) -> list[HumanFall]:
    """All falls in the clip, in time order (see module doc for the rules)."""
    dt = motion.frame_time
    h = _smooth(motion.kp("pelvis")[:, 2], max(1, round(0.1 / dt)))
    hs = float(np.percentile(h, 90))
    v = np.gradient(h, dt)
    low_names = [k for k in NON_FOOT if motion.has(k)]
    low = np.array([motion.kp(k)[:, 2] - CONTACT_HEIGHT_BY_KEYPOINT.get(k, CONTACT_HEIGHT_M) for k in low_names])
    falls: list[HumanFall] = []
    armed = False
    t = 0
    T = len(h)
    while t < T:
        if not armed:
            armed = h[t] > 0.75 * hs
            t += 1
            continue
        if h[t] >= 0.45 * hs:
            t += 1
            continue
        ground = t
        onset = ground
        while onset > 0 and not (-v[onset] < 0.2 and h[onset] > 0.6 * hs):
            onset -= 1
        touching = np.argwhere(low[:, onset:ground + round(1.0 / dt)] < 0.0)
        if len(touching):
            first = touching[np.argmin(touching[:, 1])]
            impact, contact = onset + int(first[1]), low_names[int(first[0])]
        else:
            impact = onset + int(np.argmin(v[onset:ground + 1]))
            contact = "unknown"
        stop = min(T, ground + round(2.0 / dt))
        rise = np.nonzero(h[ground:stop] > 0.75 * hs)[0]
        if len(rise):
            stop = ground + int(rise[0])
        h_min = float(h[ground:stop].min())
        end = max(impact, ground + int(np.nonzero(h[ground:stop] <= h_min + 0.02)[0][0]))
        if h[onset] - h_min >= 0.4 * hs:
            falls.append(HumanFall(len(falls), onset, impact, end, onset * dt, impact * dt, end * dt,
                              float(h[onset] - h_min), float(-v[onset:end + 1].min()), contact))
        armed = False
        t = end + 1
    return falls


def choose_fall(motion: Motion, falls: Sequence[HumanFall], *, index: int | None = None, start: float | None = None,
                end: float | None = None) -> tuple[int, int]:
    """Frame range [first, last) to retarget: a found fall by index (default the first), or a time range (s)."""
    if start is not None or end is not None:
        first = 0 if start is None else int(round(start / motion.frame_time))
        last = motion.n_frames if end is None else int(round(end / motion.frame_time)) + 1
        if not 0 <= first < last <= motion.n_frames:
            raise RetargetError(f"time range {start}..{end} s is outside the clip (0..{motion.times[-1]:.3f} s)",
                                file=motion.source.get("file"), fix="give --start/--end inside the clip")
        return first, last
    if not falls:
        raise RetargetError("no fall found in the clip", file=motion.source.get("file"),
                            fix="give the fall's time range with --start S --end E")
    k = 0 if index is None else index
    if not 0 <= k < len(falls):
        raise RetargetError(f"fall {k} does not exist: {len(falls)} falls found", file=motion.source.get("file"),
                            fix=f"use --fall 0..{len(falls) - 1}")
    f = falls[k]
    return f.onset, min(motion.n_frames, f.end + 1)
