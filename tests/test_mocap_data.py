"""The shipped recordings match their manifest."""

from pathlib import Path

import numpy as np

from retarget.io import file_sha256
from retarget.mocap.falls import find_falls, foot_on_floor
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import MOCAP_DIR, manifest, shipped_clip


def test_manifest_describes_every_shipped_clip():
    clips = manifest()
    assert sorted(c["file"] for c in clips) == sorted(p.name for p in MOCAP_DIR.glob("*.bvh"))
    for c in clips:
        path = MOCAP_DIR / c["file"]
        assert file_sha256(path) == c["sha256"]
        m = load_motion(path)
        assert round(1 / m.frame_time) == c["frame_rate_hz"] and m.n_frames == c["frames"]
        assert m.source["up_axis"] == c["up_axis"]
        falls = find_falls(m)
        assert falls, f"{c['file']}: no fall found"
        for f in falls:  # the onset is on the floor and before the impact
            assert foot_on_floor(m)[f.onset].any() and f.onset < f.impact, f"{c['file']}: fall {f.index}"
        for key in ("source", "licence", "what", "kind"):
            assert c[key]
        assert c["kind"] in ("captured", "authored")


def test_authored_breakfall_is_its_generator_output(tmp_path):
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location(
        "make_breakfall", Path(__file__).resolve().parents[1] / "mocap_data" / "authored" / "make_breakfall.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["make_breakfall"] = mod
    spec.loader.exec_module(mod)
    n = int(mod.KEYS[-1][0] * mod.FPS) + 1
    text = mod._text(mod._rows(mod.root_heights(n, tmp_path / "x.tmp")))
    assert text == (MOCAP_DIR / "authored_back_breakfall.bvh").read_text()


def test_the_cmu_dive_starts_on_the_floor_before_its_take_off():
    """The fall's onset is where the diver leaves balance (standing, before the feet leave the floor), not the
    airborne apex where the pelvis starts its drop (1.48 m high, the trunk 87 deg from vertical)."""
    m = load_motion(shipped_clip())
    fall = find_falls(m)[0]
    on = foot_on_floor(m).any(axis=1)
    take_off = int(np.argmin(on))  # the first frame with no foot on the floor
    assert take_off > 0 and not on[take_off:fall.impact].any()  # in the air from the take-off to the impact
    assert fall.onset < take_off < fall.descent < fall.impact and fall.onset_balanced
    assert m.kp("pelvis")[fall.descent, 2] > 1.4 > 1.0 > m.kp("pelvis")[fall.onset, 2]
