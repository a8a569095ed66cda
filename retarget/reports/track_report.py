"""Outputs of a tracked recording: CSV per point, a JSON summary, and a plot of speed and acceleration."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from retarget.io import provenance, write_bytes_atomic, write_json_atomic, write_text_atomic
from retarget.tracking.impact import impact_measures
from retarget.tracking.track import Track


def write_track(track: Track, deriv: dict | None, out: str | Path, *, inputs: dict | None = None) -> dict:
    """Write <point>.csv (capture time s, pixels, validity, quality, and with `deriv` (from
    `retarget.tracking.smoothing.derivatives`) metres, velocity, acceleration, jerk), track.json (the recording's
    description under "video", how it was tracked, the calibration, invalid frames, and the derivatives' noise
    floors, peaks and impact measures) and speed_acceleration.png into `out`; returns the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"format": "retarget-track/1", "points": list(track.names), "frames": len(track.times),
               "fps": float(1 / np.median(np.diff(track.times))) if len(track.times) > 1 else None,
               "video": track.video, "tracking": track.meta,
               "calibration": track.calibration.as_dict() if track.calibration else None,
               "invalid_frames": {n: np.nonzero(~track.valid[:, p])[0].tolist() for p, n in enumerate(track.names)},
               "provenance": provenance(inputs or {})}
    for p, name in enumerate(track.names):
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        head = ["time_s", "x_px", "y_px", "valid", "quality"]
        if deriv:
            head += ["x_m", "y_m", "vx_m_s", "vy_m_s", "speed_m_s", "ax_m_s2", "ay_m_s2", "jx_m_s3", "jy_m_s3"]
        w.writerow(head)
        for k, t in enumerate(track.times):
            row = [f"{t:.9f}", f"{track.pos[k, p, 0]:.4f}", f"{track.pos[k, p, 1]:.4f}", int(track.valid[k, p]),
                   f"{track.quality[k, p]:.4f}"]
            if deriv:
                row += [f"{v:.6g}" for v in (*deriv["position"][k, p], *deriv["velocity"][k, p], deriv["speed"][k, p],
                                             *deriv["acceleration"][k, p], *deriv["jerk"][k, p])]
            w.writerow(row)
        write_text_atomic(out / f"{name}.csv", buf.getvalue())
    if deriv:
        acc = np.linalg.norm(deriv["acceleration"], axis=-1)
        floor = deriv["noise_floor"]
        summary["kinematics"] = {
            "method": deriv["method"],
            "noise_floor": {n: {"position_m": floor[p, :, 0].tolist(), "velocity_m_s": floor[p, :, 1].tolist(),
                                "acceleration_m_s2": floor[p, :, 2].tolist(), "jerk_m_s3": floor[p, :, 3].tolist()}
                            for p, n in enumerate(track.names)},
            "peak": {n: {"speed_m_s": float(deriv["speed"][:, p].max()), "acceleration_m_s2": float(acc[:, p].max()),
                         "time_of_peak_acceleration_s": float(track.times[int(np.argmax(acc[:, p]))]),
                         "jerk_m_s3": float(np.linalg.norm(deriv["jerk"][:, p], axis=-1).max())}
                     for p, n in enumerate(track.names)},
            "impact_frames": {track.names[int(p)]: sorted(set(v)) for p, v in deriv.get("impact_frames", {}).items()},
            "impact": {n: impact_measures(track.times, deriv["velocity"][:, p], deriv["acceleration"][:, p],
                                          deriv["jerk"][:, p]) for p, n in enumerate(track.names)}}
        write_bytes_atomic(out / "speed_acceleration.png", _plot(track, deriv, acc))
    write_json_atomic(out / "track.json", summary)
    return summary


def _plot(track: Track, deriv: dict, acc: np.ndarray) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for p, n in enumerate(track.names):
        axes[0].plot(track.times, deriv["speed"][:, p], label=n)
        axes[1].plot(track.times, acc[:, p], label=n)
    axes[0].set_ylabel("speed (m/s)")
    axes[1].set_ylabel("acceleration (m/s²)")
    axes[1].set_xlabel("time (s)")
    axes[0].legend()
    axes[0].set_title(f"tracked points ({deriv['method']} smoother)")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def read_derivatives(folder: str | Path, point: str) -> dict:
    """A calibrated tracked point's derivatives from its CSV: times (T,) s, velocity (T, 2) m/s, acceleration
    (T, 2) m/s², jerk (T, 2) m/s³, speed (T,) m/s and acceleration magnitude `acc` (T,) m/s²."""
    from retarget.errors import RetargetError

    path = Path(folder) / f"{point}.csv"
    if not path.is_file():
        raise RetargetError(f"no track of point {point!r}", file=path, fix="run retarget track with --point")
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows or "speed_m_s" not in rows[0]:
        raise RetargetError("the track has no speed or acceleration (not calibrated)", file=path,
                            fix="track with --scale-bar or --homography to calibrate it")
    col = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    acc = np.stack([col["ax_m_s2"], col["ay_m_s2"]], 1)
    return {"times": col["time_s"], "velocity": np.stack([col["vx_m_s"], col["vy_m_s"]], 1), "acceleration": acc,
            "jerk": np.stack([col["jx_m_s3"], col["jy_m_s3"]], 1), "speed": col["speed_m_s"],
            "acc": np.linalg.norm(acc, axis=1)}


def plot_two_falls(a: dict, b: dict, labels: tuple[str, str], out: str | Path) -> Path:
    """The paper's Figs. 9-10 style: speed and acceleration of the contact point of two falls, side by side,
    each aligned at its impact (peak acceleration)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True, sharey="row")
    for c, (d, label) in enumerate(zip((a, b), labels)):
        t = d["times"] - d["times"][int(np.nanargmax(d["acc"]))]
        axes[0, c].plot(t, d["speed"])
        axes[1, c].plot(t, d["acc"])
        axes[0, c].set_title(f"{label}: peak acceleration {np.nanmax(d['acc']):.0f} m/s²")
        axes[1, c].set_xlabel("time from impact (s)")
    axes[0, 0].set_ylabel("speed (m/s)")
    axes[1, 0].set_ylabel("acceleration (m/s²)")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return write_bytes_atomic(out, buf.getvalue())


def plot_comparison(c: dict, out: str | Path) -> Path:
    """A tracked point's speed beside the simulated one, aligned at impact (from `retarget.tracking.impact.compare`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = c["aligned"]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(a["time_s"], a["tracked_speed"], label="tracked")
    ax.plot(a["time_s"], a["simulated_speed"], "--", label="simulated")
    ax.set_xlabel("time from impact (s)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title(f"speed RMS difference {c['speed_rms_difference_m_s']:.3f} m/s")
    ax.legend()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return write_bytes_atomic(out, buf.getvalue())


def write_annotated(frames, track: Track, path: str | Path, fps: float = 30.0) -> Path:
    """The recording with the tracked points drawn (green: valid, red: invalid), as an MJPG AVI."""
    import cv2

    path = Path(path)
    writer = None
    try:
        for k, _, img in frames:
            bgr = cv2.cvtColor((np.clip(img, 0, 1) * 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)
            if writer is None:
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, bgr.shape[1::-1])
            for p, name in enumerate(track.names):
                x, y = track.pos[k, p] if track.valid[k, p] else track.pos[max(0, k - 1), p]
                if np.isfinite(x):
                    color = (0, 220, 0) if track.valid[k, p] else (0, 0, 255)
                    cv2.circle(bgr, (int(round(x)), int(round(y))), 10, color, 2, cv2.LINE_AA)
                    cv2.putText(bgr, name, (int(x) + 12, int(y) - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.5, color, 1)
            writer.write(bgr)
    finally:
        if writer is not None:
            writer.release()
    return path
