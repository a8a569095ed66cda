"""Write mocap_data/authored_back_breakfall.bvh: a back breakfall (ushiro ukemi) keyframed by this project.

Authored, not captured: the keyframes follow the breakfall technique taught in judo: from standing, tuck the
chin and bring the arms forward, squat low over the heels, sit down close to the heels, roll back onto the
rounded back with the legs rising, and slap the floor with both arms at about 45° from the body while the head
stays off the ground. Human-sized skeleton (cm, Y up, Z forward, LAFAN1-style joint names, 60 fps).

Run `python mocap_data/authored/make_breakfall.py` to rewrite the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

FPS = 60
# joint: (parent, offset cm in the T-pose, channels)
SKELETON = [
    ("Hips", None, (0, 0, 0)),
    ("LeftUpLeg", "Hips", (9, -6, 0)), ("LeftLeg", "LeftUpLeg", (0, -42, 0)), ("LeftFoot", "LeftLeg", (0, -41, 0)),
    ("LeftToe", "LeftFoot", (0, -6, 13)),
    ("RightUpLeg", "Hips", (-9, -6, 0)), ("RightLeg", "RightUpLeg", (0, -42, 0)),
    ("RightFoot", "RightLeg", (0, -41, 0)), ("RightToe", "RightFoot", (0, -6, 13)),
    ("Spine", "Hips", (0, 10, 0)), ("Spine1", "Spine", (0, 12, 0)), ("Spine2", "Spine1", (0, 12, 0)),
    ("Neck", "Spine2", (0, 13, 0)), ("Head", "Neck", (0, 10, 0)),
    ("LeftShoulder", "Spine2", (4, 9, 0)), ("LeftArm", "LeftShoulder", (13, 0, 0)),
    ("LeftForeArm", "LeftArm", (28, 0, 0)), ("LeftHand", "LeftForeArm", (26, 0, 0)),
    ("RightShoulder", "Spine2", (-4, 9, 0)), ("RightArm", "RightShoulder", (-13, 0, 0)),
    ("RightForeArm", "RightArm", (-28, 0, 0)), ("RightHand", "RightForeArm", (-26, 0, 0)),
]
END_SITES = {"LeftToe": (0, 0, 5), "RightToe": (0, 0, 5), "Head": (0, 18, 0), "LeftHand": (8, 0, 0),
             "RightHand": (-8, 0, 0)}

# Key poses: time (s), root height (cm; replaced by `root_heights`, which keeps the feet on the floor), forward
# position (cm), root pitch (deg, + = leaning forward), and per
# joint (X, Y, Z) Euler angles (deg). X rotation: + bends forward for the spine/neck, - lifts the thigh forward,
# + folds the knee; arms: degrees below the horizontal and (-arm_fwd) degrees in front of the body's side.
KEYS = [
    (0.00, 93, 0, 0, {"arms_down": 80, "arm_fwd": 0, "hip": 0, "knee": 0, "ankle": 0, "spine": 0, "neck": 0,
                      "elbow": 5}),
    (0.50, 93, 0, 0, {"arms_down": 80, "arm_fwd": 0, "hip": 0, "knee": 0, "ankle": 0, "spine": 0, "neck": 0,
                      "elbow": 5}),
    (0.80, 65, 3, 20, {"arms_down": 60, "arm_fwd": -70, "hip": -70, "knee": 95, "ankle": -25, "spine": 10,
                       "neck": 25, "elbow": 10}),
    (1.05, 36, -2, 30, {"arms_down": 45, "arm_fwd": -80, "hip": -115, "knee": 140, "ankle": -30, "spine": 20,
                        "neck": 35, "elbow": 10}),
    (1.25, 12, -12, -25, {"arms_down": 40, "arm_fwd": -70, "hip": -110, "knee": 125, "ankle": -20, "spine": 25,
                          "neck": 40, "elbow": 10}),
    (1.45, 7, -22, -70, {"arms_down": 45, "arm_fwd": -20, "hip": -95, "knee": 80, "ankle": 0, "spine": 25,
                          "neck": 45, "elbow": 5}),
    (1.60, 6, -28, -85, {"arms_down": 45, "arm_fwd": 10, "hip": -80, "knee": 60, "ankle": 10, "spine": 15,
                          "neck": 45, "elbow": 0}),
    (2.20, 6, -30, -85, {"arms_down": 45, "arm_fwd": 10, "hip": -70, "knee": 60, "ankle": 10, "spine": 10,
                          "neck": 40, "elbow": 0}),
]


def smoothstep(a: float, b: float, s: np.ndarray) -> np.ndarray:
    s = s * s * (3 - 2 * s)
    return a + (b - a) * s


def sample(t: float) -> tuple[float, float, float, dict]:
    times = [k[0] for k in KEYS]
    i = max(0, min(len(KEYS) - 2, int(np.searchsorted(times, t, side="right") - 1)))
    t0, t1 = times[i], times[i + 1]
    s = np.clip((t - t0) / (t1 - t0), 0, 1)
    a, b = KEYS[i], KEYS[i + 1]
    pose = {k: float(smoothstep(a[4][k], b[4][k], s)) for k in a[4]}
    return float(smoothstep(a[1], b[1], s)), float(smoothstep(a[2], b[2], s)), float(smoothstep(a[3], b[3], s)), pose


def arm_euler(sign: float, down: float, forward: float) -> tuple[float, float, float]:
    """(Z, Y, X) degrees turning the T-pose arm (±X) to point `down` degrees below the horizontal and
    `forward` degrees in front of the body's side."""
    from scipy.spatial.transform import Rotation

    d, f = np.radians(down), np.radians(forward)
    target = np.array([sign * np.cos(d) * np.cos(f), -np.sin(d), np.cos(d) * np.sin(f)])
    rot, _ = Rotation.align_vectors([target], [[sign, 0.0, 0.0]])
    z, y, x = rot.as_euler("ZYX", degrees=True)
    return float(z), float(y), float(x)


def rotations(p: dict) -> dict[str, tuple[float, float, float]]:
    """Per joint (Z, Y, X) degrees for the channels "Zrotation Yrotation Xrotation"."""
    out = {name: (0.0, 0.0, 0.0) for name, _, _ in SKELETON}
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        out[f"{side}UpLeg"] = (0.0, 0.0, p["hip"])
        out[f"{side}Leg"] = (0.0, 0.0, p["knee"])
        out[f"{side}Foot"] = (0.0, 0.0, p["ankle"])
        out[f"{side}Arm"] = arm_euler(sign, p["arms_down"], -p["arm_fwd"])
        out[f"{side}ForeArm"] = (0.0, -sign * p["elbow"], 0.0)
    out["Spine"] = out["Spine1"] = (0.0, 0.0, p["spine"] / 2)
    out["Neck"] = (0.0, 0.0, p["neck"] * 0.6)
    out["Head"] = (0.0, 0.0, p["neck"] * 0.4)
    return out


def hierarchy() -> list[str]:
    children: dict[str | None, list[str]] = {}
    offsets = {}
    for name, parent, off in SKELETON:
        children.setdefault(parent, []).append(name)
        offsets[name] = off
    lines = ["HIERARCHY"]

    def emit(name: str, depth: int) -> None:
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:.2f}' for v in offsets[name])}")
        chans = "Xposition Yposition Zposition Zrotation Yrotation Xrotation" if depth == 0 else \
            "Zrotation Yrotation Xrotation"
        lines.append(f"{pad}  CHANNELS {6 if depth == 0 else 3} {chans}")
        for c in children.get(name, []):
            emit(c, depth + 1)
        if name in END_SITES:
            offset = " ".join(f"{v:.2f}" for v in END_SITES[name])
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {offset}", f"{pad}  }}"])
        lines.append(pad + "}")

    emit("Hips", 0)
    return lines


def _rows(heights: np.ndarray) -> list[list[float]]:
    rows = []
    for k, h in enumerate(heights):
        _, fwd, pitch, pose = sample(k / FPS)
        rot = rotations(pose)
        vals = [0.0, float(h), fwd, 0.0, 0.0, pitch]
        for name, _, _ in SKELETON[1:]:
            vals += list(rot[name])
        rows.append(vals)
    return rows


def _text(rows: list[list[float]]) -> str:
    body = [" ".join(f"{v:.4f}" for v in r) for r in rows]
    return "\n".join(hierarchy() + ["MOTION", f"Frames: {len(rows)}", f"Frame Time: {1 / FPS:.7f}"] + body) + "\n"


def root_heights(n: int, tmp: Path) -> np.ndarray:
    """Root height per frame (cm): feet planted (lowest foot joint 2 cm above the floor) until the sit-down,
    pelvis 9 cm above the floor once lying, nothing lower than 2 cm; blended in between."""
    from retarget.mocap.bvh import forward_kinematics, read_bvh

    tmp.write_text(_text(_rows(np.zeros(n))))
    data = read_bvh(tmp)
    pos, _ = forward_kinematics(data)
    y = pos[..., 1]
    names = data.skeleton.names
    feet = [names.index(j) for j in ("LeftFoot", "LeftToe", "RightFoot", "RightToe")]
    planted = 2.0 - y[:, feet].min(axis=1)
    lying = np.maximum(9.0, 2.0 - y.min(axis=1))
    t = np.arange(n) / FPS
    w = smoothstep(0.0, 1.0, np.clip((t - 1.05) / 0.40, 0.0, 1.0))
    return (1 - w) * planted + w * lying


def main() -> None:
    n = int(KEYS[-1][0] * FPS) + 1
    out = Path(__file__).resolve().parents[1] / "authored_back_breakfall.bvh"
    heights = root_heights(n, out.with_suffix(".tmp"))
    out.with_suffix(".tmp").unlink()
    out.write_text(_text(_rows(heights)))
    print(f"wrote {out} ({n} frames)")


if __name__ == "__main__":
    main()
