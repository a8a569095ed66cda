"""The shipped recordings match their manifest."""

from pathlib import Path

from retarget.io import file_sha256
from retarget.mocap.falls import find_falls
from retarget.mocap.motion import load_motion
from retarget.mocap.shipped import MOCAP_DIR, manifest


def test_manifest_describes_every_shipped_clip():
    clips = manifest()
    assert sorted(c["file"] for c in clips) == sorted(p.name for p in MOCAP_DIR.glob("*.bvh"))
    for c in clips:
        path = MOCAP_DIR / c["file"]
        assert file_sha256(path) == c["sha256"]
        m = load_motion(path)
        assert round(1 / m.frame_time) == c["frame_rate_hz"] and m.n_frames == c["frames"]
        assert m.source["up_axis"] == c["up_axis"]
        assert find_falls(m), f"{c['file']}: no fall found"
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
