"""Find the falls in a long human clip (a LAFAN1 take holds several falls and get-ups).

From the pelvis height h(t) (smoothed over 0.1 s) and the standing pelvis height h_s (90th percentile):
- a fall is a drop from above 0.75 h_s to below 0.45 h_s (the ground frame: the first below), by at least 0.4 h_s
  from its descent start; the next one needs the pelvis back above 0.75 h_s;
- descent start: the last frame before the ground frame whose pelvis descent speed is below 0.2 m/s while above
  0.6 h_s (for a dive, the airborne apex);
- onset, where the human leaves balance: walking back from the ground frame (no further than the previous fall's
  end), the last frame where the human is balanced (`balanced`): a foot on the floor (its ankle or toe within
  `FOOT_ON_FLOOR_M` of it), the pelvis horizontally within `BALANCE_MARGIN_M` of the support (the convex hull of
  the ankles and toes of the feet on the floor), the trunk (pelvis → chest) within `UPRIGHT_DEG` of vertical and
  the pelvis above 0.6 h_s (not crouched, kneeling or sitting); where no frame there is, the last frame with a foot
  on the floor (`HumanFall.onset_balanced` False); where none has, the descent start. So a dive's onset is its
  take-off, never its apex, and a controlled descent (a squat before a breakfall) is part of the fall from where
  balance goes;
- impact: the first frame after onset where a body point other than the feet comes within 0.1 m of the floor
  (0.15 m for the pelvis and hips, whose joint centres sit higher when the body touches): the first contact
  body; when none does, the frame of peak descent speed;
- end: the first frame, not before the impact, where the pelvis is within 2 cm of its lowest point of the fall.

`reaction_frame` gives the frame of a fall where a robot's reaction starts when the robot falls as the human does:
the first frame from the onset where the human's trunk would fire the robot's fall detector (`retarget.detector`,
its tilt and angular rate in the robot's time), plus the detector's latency.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from retarget.detector import Detector
from retarget.errors import RetargetError
from retarget.mocap.motion import Motion

CONTACT_HEIGHT_M = 0.10
# a joint centre is this far above the floor when the body around it touches: the pelvis (buttocks) sits higher
CONTACT_HEIGHT_BY_KEYPOINT = {"pelvis": 0.15, "l_hip": 0.15, "r_hip": 0.15}
# The balance rule's constants, against LAFAN1's frames with the pelvis above 0.9 h_s (standing, walking, running):
# the lower foot joint is 0-0.03 m high in 90 % of them, the pelvis within 0.15-0.23 m of the feet's centre in 95 %
# (of their hull, less), the trunk within 12-41 deg of vertical in 95 %; the whole rule holds in 78-91 % of them
FOOT_ON_FLOOR_M = 0.05  # a foot is on the floor when its ankle or toe joint is this close to it
BALANCE_MARGIN_M = 0.15  # the pelvis to the support hull, horizontally
UPRIGHT_DEG = 30.0  # the trunk (pelvis → chest) from vertical
FEET = (("l_ankle", "l_toe"), ("r_ankle", "r_toe"))
DEFAULT_DETECTOR = Detector()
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
    descent: int = -1  # frame where the pelvis starts the drop (earlier versions' onset: a dive's airborne apex)
    onset_balanced: bool = True  # False: no balanced frame before the drop, the onset is the last foot on the floor

    def as_dict(self) -> dict:
        return asdict(self)


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return x
    k = np.ones(n) / n
    pad = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, k, mode="valid")


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T,) distance from points p (T, 2) to the segments a-b (T, 2) each."""
    ab = b - a
    u = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * ab), axis=-1)


def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a[:, 0] - o[:, 0]) * (b[:, 1] - o[:, 1]) - (a[:, 1] - o[:, 1]) * (b[:, 0] - o[:, 0])


def hull_distance(p: np.ndarray, points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T,) distance (m) from p (T, 2) to the convex hull of the valid ones of `points` (T, K, 2) (valid (T, K)
    bool), 0 inside it, inf where none is valid. The hull of a few points is the union of their triangles, and a
    point outside it is nearest to one of the segments between them."""
    K = points.shape[1]
    d = np.full(len(p), np.inf)
    for i in range(K):
        d = np.where(valid[:, i], np.minimum(d, np.linalg.norm(p - points[:, i], axis=-1)), d)
        for j in range(i + 1, K):
            both = valid[:, i] & valid[:, j]
            d = np.where(both, np.minimum(d, _segment_distance(p, points[:, i], points[:, j])), d)
            for k in range(j + 1, K):
                a, b, c = points[:, i], points[:, j], points[:, k]
                s1, s2, s3 = _cross(a, b, p), _cross(b, c, p), _cross(c, a, p)
                inside = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
                d = np.where(both & valid[:, k] & inside, 0.0, d)
    return d


def trunk_axis(motion: Motion) -> np.ndarray:
    """(T, 3) unit vector along the trunk, pelvis → chest (pelvis → neck where the clip has no chest)."""
    top = motion.kp("chest") if motion.has("chest") else motion.kp("neck")
    v = top - motion.kp("pelvis")
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)


def trunk_tilt_deg(motion: Motion) -> np.ndarray:
    """(T,) angle (deg) between the trunk (`trunk_axis`) and the vertical."""
    return np.degrees(np.arccos(np.clip(trunk_axis(motion)[:, 2], -1.0, 1.0)))


def foot_on_floor(motion: Motion) -> np.ndarray:
    """(T, 2) whether the left and the right foot is on the floor (ankle or toe within `FOOT_ON_FLOOR_M`)."""
    return np.stack([np.minimum(motion.kp(a)[:, 2], motion.kp(t)[:, 2]) < FOOT_ON_FLOOR_M for a, t in FEET], axis=1)


def balanced(motion: Motion, pelvis_height: np.ndarray, standing_height: float) -> np.ndarray:
    """(T,) whether the human is balanced at each frame (module doc: a foot on the floor, the pelvis over the support
    within `BALANCE_MARGIN_M`, the trunk within `UPRIGHT_DEG` of vertical, the pelvis above 0.6 of
    `standing_height`), from the pelvis height (T,) m."""
    on = foot_on_floor(motion)
    points = np.stack([motion.kp(k)[:, :2] for foot in FEET for k in foot], axis=1)
    valid = np.repeat(on, 2, axis=1)
    over = hull_distance(motion.kp("pelvis")[:, :2], points, valid) <= BALANCE_MARGIN_M
    return on.any(axis=1) & over & (trunk_tilt_deg(motion) <= UPRIGHT_DEG) & (pelvis_height > 0.6 * standing_height)


def _onset(steady: np.ndarray, on_floor: np.ndarray, first: int, ground: int, descent: int) -> tuple[int, bool]:
    """The onset (module doc) between frames first and ground: the last balanced frame, else the last with a foot on
    the floor, else the descent start; and whether it is balanced."""
    for frames, is_balanced in ((steady, True), (on_floor, False)):
        hits = np.nonzero(frames[first:ground])[0]
        if len(hits):
            return first + int(hits[-1]), is_balanced
    return descent, False


def find_falls(motion: Motion) -> list[HumanFall]:
    """All falls in the clip, in time order (see module doc for the rules)."""
    dt = motion.frame_time
    h = _smooth(motion.kp("pelvis")[:, 2], max(1, round(0.1 / dt)))
    hs = float(np.percentile(h, 90))
    v = np.gradient(h, dt)
    steady = balanced(motion, h, hs)
    on_floor = foot_on_floor(motion).any(axis=1)
    low_names = [k for k in NON_FOOT if motion.has(k)]
    low = np.array([motion.kp(k)[:, 2] - CONTACT_HEIGHT_BY_KEYPOINT.get(k, CONTACT_HEIGHT_M) for k in low_names])
    falls: list[HumanFall] = []
    armed = False
    t = 0
    after = 0  # the search for an onset goes no further back than the previous fall's end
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
        descent = ground
        while descent > 0 and not (-v[descent] < 0.2 and h[descent] > 0.6 * hs):
            descent -= 1
        onset, is_balanced = _onset(steady, on_floor, after, ground, descent)
        touching = np.argwhere(low[:, onset + 1:ground + round(1.0 / dt)] < 0.0)
        if len(touching):
            first = touching[np.argmin(touching[:, 1])]
            impact, contact = onset + 1 + int(first[1]), low_names[int(first[0])]
        else:
            impact = onset + int(np.argmin(v[onset:ground + 1]))
            contact = "unknown"
        stop = min(T, ground + round(2.0 / dt))
        rise = np.nonzero(h[ground:stop] > 0.75 * hs)[0]
        if len(rise):
            stop = ground + int(rise[0])
        h_min = float(h[ground:stop].min())
        end = max(impact, ground + int(np.nonzero(h[ground:stop] <= h_min + 0.02)[0][0]))
        if h[descent] - h_min >= 0.4 * hs:
            falls.append(HumanFall(len(falls), onset, impact, end, onset * dt, impact * dt, end * dt,
                                   float(h[descent] - h_min), float(-v[min(onset, descent):end + 1].min()), contact,
                                   descent, is_balanced))
        armed = False
        t = end + 1
        after = t
    return falls


def reaction_frame(motion: Motion, fall: HumanFall, time_scale: float, detector: Detector = DEFAULT_DETECTOR
                   ) -> int | None:
    """The frame of `fall` where a robot that falls as the human does starts its reaction: the first frame from the
    onset where the human's trunk (its tilt `trunk_tilt_deg`, and the rate its axis turns at, rad/s smoothed over
    0.1 s, divided by `time_scale`, robot time / human time) fires `detector`, plus its latency (robot s: latency /
    time_scale in the clip), at most the frame before the end; None where the detector would not fire before the
    impact."""
    dt = motion.frame_time
    tilt = trunk_tilt_deg(motion)
    n = max(1, round(0.1 / dt))  # the rate of the axis smoothed over 0.1 s, as the pelvis height (mocap jitter)
    axis = np.stack([_smooth(c, n) for c in trunk_axis(motion).T], axis=1)
    rate = np.linalg.norm(np.gradient(axis, dt, axis=0), axis=1) / time_scale
    for k in range(fall.onset, fall.impact):
        if detector.fires(float(tilt[k]), float(rate[k])):
            return min(fall.end - 1, k + round(detector.latency / time_scale / dt))
    return None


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
