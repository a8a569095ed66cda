"""Real high-speed camera files (Phantom CINE in both layouts, Photron MRAW/CIHX) from ../shared/data/video: frame
counts, image sizes, bit depths, the real frame spacing from the per-frame time stamps, the file's metadata,
pixel values against PIMS and against a plain decode of the file, and files the reader must refuse."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
from conftest import SHARED, shared_or_skip

from retarget.tracking.readers import UnsupportedCineError, open_video, probe

VIDEO = SHARED / "data" / "video"
CINE_781 = VIDEO / "phantom_cine_781.cine"
CINE_2008 = VIDEO / "phantom_legacy_2008.cine"
BALL = VIDEO / "photron_ball_12bit.cihx"

pytest.importorskip("pims")


def plain_decode(path) -> np.ndarray:
    """(N, H, W) uint16 pixels straight from the file: the image offsets table, each image's annotation size, then
    its bottom-up rows (the independent reference for 16-bit monochrome files)."""
    b = path.read_bytes()
    n, off_header, off_offsets = struct.unpack_from("<I", b, 20)[0], *struct.unpack_from("<I", b, 24), \
        struct.unpack_from("<I", b, 32)[0]
    w, h = struct.unpack_from("<ii", b, off_header + 4)
    out = []
    for o in struct.unpack_from(f"<{n}Q", b, off_offsets):
        ann = struct.unpack_from("<I", b, o)[0]
        out.append(np.frombuffer(b, "<u2", w * h, o + ann).reshape(h, w)[::-1])
    return np.array(out)


def test_cine_781_frames_times_and_metadata():
    path = shared_or_skip(CINE_781)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # header 90,000 fps / decimation 10 agrees with the stamps: no warning
        info = probe(path)
    assert (info.kind, info.n_frames, info.width, info.height, info.bit_depth) == ("cine", 15, 256, 256, 12)
    assert info.time_source == "cine-stamps"
    spacing = np.diff(info.times)
    assert spacing.mean() == pytest.approx(1 / 9000, rel=1e-3)  # not the header's 1/90,000 s
    assert info.fps == pytest.approx(9003.21, abs=0.01) and np.ptp(spacing) < 1e-9
    assert info.times[0] == pytest.approx(-5417 / 9003.21, abs=2e-5)  # s from the trigger
    m = info.meta
    assert (m["camera"], m["camera_serial"], m["record_fps"], m["decimation"], m["header_fps"]) == \
        ("Phantom v2012", 20861, 90000.0, 10.0, 9000.0)
    assert m["first_image"] == -5417 and m["trigger_time"] == "2019-02-26T23:17:26.525629+00:00"
    assert m["exposure_s"] == pytest.approx(10e-6) and m["frame_exposure_s"] == pytest.approx(9.696e-6, abs=1e-9)


def test_cine_2008_legacy_layout():
    path = shared_or_skip(CINE_2008)
    info = probe(path)
    assert (info.n_frames, info.width, info.height, info.bit_depth, info.time_source) == \
        (97, 128, 128, 14, "cine-stamps")
    assert np.diff(info.times).mean() == pytest.approx(1 / 35087, rel=1e-4)
    # this layout keeps whole microseconds (28 or 29 us steps): read as the even clock they come from
    assert 0 < info.meta["stamp_scatter_s"] <= 0.5e-6 and np.ptp(np.diff(info.times)) < 1e-12
    m = info.meta
    assert (m["camera"], m["camera_serial"], m["first_image"], m["header_fps"]) == (None, 7327, -7722, 35087.0)
    assert m["trigger_time"].startswith("2008-05-08T19:46:39.4126")


@pytest.mark.parametrize("path", [CINE_781, CINE_2008], ids=["781", "2008"])
def test_cine_pixels_are_the_files_own(path):
    from pims.cine import Cine

    shared_or_skip(path)
    raw = np.array(list(open_video(path).raw()))
    assert raw.dtype == np.uint16
    np.testing.assert_array_equal(raw, plain_decode(path))
    ref = Cine(str(path))  # the reference library, through its public interface
    np.testing.assert_array_equal(raw, np.array([np.asarray(ref[k]) for k in range(len(ref))]))
    first = next(open_video(path).frames())[2]  # grey in [0, 1] over the significant bits
    np.testing.assert_allclose(first, raw[0] / (2 ** probe(path).bit_depth - 1), rtol=1e-6)


def test_tracked_point_takes_its_time_axis_from_the_stamps(tmp_path):
    """`retarget track` on the CINE file: the point's CSV times are the stamps (to the nanosecond), and track.json
    keeps the camera, header and real rates, first image number, trigger time, bit depth and exposure."""
    import csv
    import json
    import subprocess
    import sys

    path = shared_or_skip(CINE_781)
    res = subprocess.run([sys.executable, "-m", "retarget.cli", "track", str(path), "--point", "needle=120,240",
                          "--template", "8", "--scale-bar", "0,0,1000,0,1", "-o", str(tmp_path)],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "times from cine-stamps" in res.stdout and "warning" not in res.stderr
    with open(tmp_path / "needle.csv") as f:
        rows = list(csv.DictReader(f))
    np.testing.assert_allclose([float(r["time_s"]) for r in rows], probe(path).times, rtol=0, atol=1e-9)
    assert all(r["valid"] == "1" for r in rows)
    px = np.array([[float(r["x_px"]), float(r["y_px"])] for r in rows])
    assert np.ptp(px, axis=0).max() < 0.5  # the needle stands still
    video = json.loads((tmp_path / "track.json").read_text())["video"]
    assert {k: video[k] for k in ("format", "camera", "header_fps", "record_fps", "first_image", "trigger_time",
                                  "bit_depth", "exposure_s", "time_source")} == {
        "format": "cine", "camera": "Phantom v2012", "header_fps": 9000.0, "record_fps": 90000.0,
        "first_image": -5417, "trigger_time": "2019-02-26T23:17:26.525629+00:00", "bit_depth": 12,
        "exposure_s": 1e-05, "time_source": "cine-stamps"}
    assert video["real_fps"] == pytest.approx(9003.21, abs=0.01)


def test_photron_ball_header_times_and_pixels():
    import pyMRAW

    path = shared_or_skip(BALL)
    info = probe(path)
    assert (info.kind, info.n_frames, info.width, info.height, info.bit_depth, info.time_source) == \
        ("photron", 15, 384, 384, 12, "metadata")
    np.testing.assert_allclose(info.times, (52 + np.arange(15)) / 30000)  # start frame 52 after the trigger
    assert info.meta["exposure_s"] == pytest.approx(1 / 50000) and info.meta["camera"].startswith("FASTCAM Nova")
    ref, _ = pyMRAW.load_video(str(path))
    np.testing.assert_array_equal(np.array(list(open_video(path).raw())), ref)


def _variant(tmp_path, name: str, patches) -> object:
    """A copy of the 781 file with (offset, struct format, value) patches."""
    b = bytearray(shared_or_skip(CINE_781).read_bytes())
    for off, fmt, val in patches:
        struct.pack_into(fmt, b, off, val)
    out = tmp_path / f"{name}.cine"
    out.write_bytes(bytes(b))
    return out


def _setup_offset(field: str) -> int:
    """The byte offset of a SETUP field PIMS reads, in the 781 file (SETUP at 84)."""
    from pims.cine import SETUP_FIELDS

    off = 84
    for name, fmt in SETUP_FIELDS:
        if name == field:
            return off
        off += struct.calcsize("<" + fmt)
    raise KeyError(field)


@pytest.mark.parametrize("name, patches, message", [
    ("bayer", [(4, "<H", 2)], "colour CINE"),
    ("cfa", [("cfa", "<I", 3)], "colour CINE"),
    ("rgb", [(44 + 14, "<H", 24)], "colour CINE"),
    ("packed10", [(44 + 20, "<I", 256 * 256 * 10 // 8)], "packed pixels"),
    ("jpeg", [(4, "<H", 1)], "JPEG-compressed"),
])
def test_colour_packed_and_compressed_cine_are_refused(tmp_path, name, patches, message):
    patches = [(_setup_offset(o) if isinstance(o, str) else o, f, v) for o, f, v in patches]
    with pytest.raises(UnsupportedCineError, match=message) as exc:
        probe(_variant(tmp_path, name, patches))
    assert "monochrome CINE" in exc.value.fix


def test_cine_without_time_block_uses_the_header_and_a_wrong_header_rate_is_named(tmp_path):
    from pims.cine import SETUP_FIELDS

    from retarget.tracking.readers import _SETUP_TAIL

    b = shared_or_skip(CINE_781).read_bytes()
    block = 84 + struct.unpack_from("<H", b, _setup_offset("length"))[0]  # tagged blocks follow SETUP
    assert struct.unpack_from("<H", b, block + 4)[0] == 1002  # the first one holds the time stamps
    info = probe(_variant(tmp_path, "untimed", [(block + 4, "<H", 9999)]))
    assert info.time_source == "metadata"
    np.testing.assert_allclose(np.diff(info.times), 1 / 9000)  # the header's 90,000 fps / decimation 10
    assert info.times[0] == pytest.approx(-5417 / 9000)
    tail = [n for n, _ in _SETUP_TAIL]
    decimation = 84 + sum(struct.calcsize("<" + f) for _, f in SETUP_FIELDS) + sum(
        struct.calcsize("<" + f) for _, f in _SETUP_TAIL[:tail.index("fDecimation")])
    assert struct.unpack_from("<f", b, decimation)[0] == 10.0
    with pytest.warns(UserWarning, match=r"header's frame rate 90000 frames/s and the time stamps' 9003.21"):
        probe(_variant(tmp_path, "undecimated", [(decimation, "<f", 1.0)]))


def test_cine_without_pims_names_the_extra(monkeypatch):
    import sys

    from retarget.tracking.readers import VideoError

    monkeypatch.setitem(sys.modules, "pims", None)
    monkeypatch.setitem(sys.modules, "pims.cine", None)
    with pytest.raises(VideoError, match="Phantom CINE needs the optional reader") as exc:
        probe(shared_or_skip(CINE_781))
    assert "retarget[highspeed]" in exc.value.fix
