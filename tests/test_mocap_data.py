"""The shipped recordings match their manifest."""

from retarget.data import MOCAP_DIR, manifest
from retarget.falls import find_falls
from retarget.io import file_sha256
from retarget.motion import load_motion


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
