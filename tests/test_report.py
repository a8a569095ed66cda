"""The damage report a person reads at a glance: the headline card's numbers are the scores', the page is one
self-contained file, the pictures show the recorded falls (one camera, the impacting link highlighted, at rest
when the motion has died down), the body map's damage is the objective's weighting, and a machine without a
renderer still gets its report, saying why."""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import re

import mujoco
import numpy as np
import pytest
from mp4_helpers import orange_pixels, read_video
from PIL import Image, ImageSequence

from retarget.damage import measures
from retarget.damage.evaluate import ScoredFall, evaluate_named
from retarget.damage.measures import MEASURES, Measure
from retarget.damage.report import DamageReport
from retarget.reports import pictures as pictures_module
from retarget.reports.damage_report import write_report
from retarget.reports.pictures import (
    FRAME_SIZE,
    HIGHLIGHT_RGBA,
    REST_FRACTION,
    SAME_FRAME_S,
    TILE_GAP,
    VIDEO_COLUMNS,
    VIDEO_FPS,
    VIDEO_SLOWDOWN,
    VIDEO_TILE,
    animation_window,
    draw_pictures,
    joint_damage,
    key_frames,
    link_damage,
    link_joints,
    tile_layout,
)
from retarget.reports.report_page import headline, objectives
from retarget.reports.terms import MEASURE_NAMES
from retarget.robots.mujoco_model import build_spec
from retarget.sim import render
from retarget.sim.render import OrbitCamera, RenderUnavailable, gl_backend
from retarget.sim.result import energies
from retarget.sim.scenarios import scenario


@pytest.fixture(scope="module")
def falls(nao) -> list[ScoredFall]:
    scen = scenario("push-front")
    return [evaluate_named(nao, scen, "hold"), evaluate_named(nao, scen, "limp")]


@pytest.fixture(scope="module")
def pictures(nao, falls):
    try:
        return draw_pictures(nao, falls)
    except RenderUnavailable as exc:
        pytest.skip(f"offscreen rendering unavailable: {exc}")


@pytest.fixture(scope="module")
def report(nao, falls, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    summary = write_report(nao, falls, out, provenance={"inputs": {}})
    return out, summary, (out / "report.html").read_text()


def cells(page: str) -> dict[tuple[int, str], str]:
    """The headline card's cells: (fall index, key) -> data-value."""
    return {(int(i), k): v for i, k, v in re.findall(r'<td data-fall="(\d+)" data-key="([^"]+)" data-value="([^"]*)"',
                                                      page)}


def decode(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


def video_frames(falls: list[ScoredFall]) -> int:
    """The frames of the report's video of `falls`: one every 1 / (VIDEO_FPS × VIDEO_SLOWDOWN) simulated s over the
    animation's window."""
    window = animation_window(falls, [key_frames(f)[-1].time for f in falls])
    return len(np.arange(*window, 1.0 / (VIDEO_FPS * VIDEO_SLOWDOWN)))


def test_the_report_keeps_its_files_and_adds_the_pictures(report, pictures, falls):
    out, summary, _ = report
    for name in ("table.md", "table.csv", "impulses.png", "contact.png", "damage.json", "report.html", "fall.mp4",
                 "bodymap.png"):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "fall.gif").exists()  # a video writer works here: the GIF is only the fallback
    saved = json.loads((out / "damage.json").read_text())
    assert saved["pictures"] == {"files": ["fall.mp4", "bodymap.png"], "falls": ["no reaction", "limp"]}
    # a real H.264 MP4 that OpenCV decodes: every frame of the animation's window, the falls two to a row
    meta, count, frames = read_video(out / "fall.mp4")
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p") and meta["fps"] == VIDEO_FPS
    assert meta["size"] == tile_layout(2, VIDEO_TILE, VIDEO_COLUMNS)[0] == (2 * VIDEO_TILE[0] + TILE_GAP,
                                                                              VIDEO_TILE[1])
    assert count == len(frames) == video_frames(falls)
    assert saved["comparison"]["objective"]["ratio_a_over_b"] == pytest.approx(
        saved["falls"][0]["damage"]["objective"] / saved["falls"][1]["damage"]["objective"])


def test_the_page_is_one_self_contained_file(report, pictures):
    out, _, page = report
    text = re.sub(r"data:[^\"']*", "", page)  # the page without its embedded images
    assert not re.search(r"https?:|ftp:|file:|//[a-z]", text, re.IGNORECASE), "the page names an external resource"
    refs = re.findall(r"""(?:src|href|poster)\s*=\s*["']([^"']*)""", page)
    assert refs and all(r.startswith("data:") for r in refs)
    assert "url(" not in page and "@import" not in page
    kinds = re.findall(r'src="data:image/(\w+);base64,', page)
    assert kinds.count("jpeg") == sum(len(s) for s in pictures.strips)  # every filmstrip frame
    assert "gif" not in kinds and kinds.count("png") == 3  # body map, impulses, contact
    # the animation: one embedded MP4 a reader can play, pause and step
    videos = re.findall(r'<video ([^>]*)><source type="video/mp4" src="data:video/mp4;base64,', page)
    assert len(videos) == 1 and "controls" in videos[0].split()
    embedded = re.search(r'src="data:video/mp4;base64,([^"]+)"', page).group(1)
    assert base64.b64decode(embedded) == (out / "fall.mp4").read_bytes()  # the page's video is the file beside it


def test_headline_card_shows_the_scores(report, falls):
    _, _, page = report
    c = cells(page)
    f0 = falls[0].damage.objective
    for i, f in enumerate(falls):
        d = f.damage
        assert float(c[i, "objective"]) == d.objective
        assert float(c[i, "ratio"]) == pytest.approx(f0 / d.objective, rel=1e-12)
        assert float(c[i, "objective_unit_free"]) == d.objective_unit_free
        assert c[i, "first_contact"] == d.first_contact
        assert c[i, "valuable_parts"] == ",".join(v.part for v in d.valuable_contacts)
        assert float(c[i, "measure:peak_floor_force"]) == d.measures["peak_floor_force"]
        assert int(c[i, "violations"]) == len(d.violations)
    best = int(np.argmin([f.damage.objective for f in falls]))
    assert page.count("ranks best</span>") == 1
    assert re.search(rf'<th class="best">{re.escape(falls[best].label)}<span class="badge">ranks best', page)
    # the answer comes first: before the card, the card before the thresholds, those before the pictures
    assert page.index('id="answer"') < page.index('id="headline"') < page.index('id="thresholds"') < page.index(
        'id="pictures"') < page.index('id="joints"')
    # the falls are compared on a measure that converges at the default step, on the others their values alone
    reduction = 100 * (falls[1].damage.measures["gear_load"] / falls[0].damage.measures["gear_load"] - 1)
    assert MEASURES["gear_load"].converged and f"{reduction:+.0f} % vs no reaction" in page
    force = 100 * (falls[1].damage.measures["peak_floor_force"] / falls[0].damage.measures["peak_floor_force"] - 1)
    assert MEASURES["peak_floor_force"].converged and f"{force:+.0f} % vs no reaction" in page
    assert "(values only)" not in page  # every package measure converges (docs/convergence.md)


def test_a_measure_that_does_not_converge_shows_its_values_alone(nao, falls, tmp_path, monkeypatch):
    monkeypatch.setattr(measures, "CONVERGED", measures.CONVERGED - {"peak_floor_force"})
    write_report(nao, falls, tmp_path, provenance={"inputs": {}})
    page = (tmp_path / "report.html").read_text()
    force = 100 * (falls[1].damage.measures["peak_floor_force"] / falls[0].damage.measures["peak_floor_force"] - 1)
    assert not MEASURES["peak_floor_force"].converged and f"{force:+.0f} % vs no reaction" not in page
    assert "(values only)" in page
    gear = 100 * (falls[1].damage.measures["gear_load"] / falls[0].damage.measures["gear_load"] - 1)
    assert f"{gear:+.0f} % vs no reaction" in page


def test_thresholds_are_grouped_per_joint_and_collapsed(report, falls):
    _, _, page = report
    blocks = re.findall(r'<details class="violations">(.*?)</details>', page, re.S)
    assert len(blocks) == len(falls)
    for block, f in zip(blocks, falls):
        subjects = {v.subject for v in f.damage.violations}
        groups = dict(re.findall(r'<th colspan="4" style="text-align:left">([^<]+) \((\d+)\)</th>', block))
        assert groups == {s: str(sum(v.subject == s for v in f.damage.violations)) for s in subjects}
    assert "<details open" not in page
    # the joint table is heat-coloured: a crossed impulse is bold, every cell has a background
    crossed = sum(v.kind == "impulse" for f in falls for v in f.damage.violations)
    joints_table = page[page.index('id="joints"'):]
    assert joints_table.count('<td class="hot"') == crossed
    assert joints_table.count("background:rgb(") == sum(len(f.damage.joints) * 4 for f in falls)


def test_spread_is_shown_beside_its_ratio_and_checked(nao, falls, tmp_path):
    rng = {"min": 0.9, "median": 1.05, "max": 1.2, "n": 5}
    text = "spread: min 0.900 · median 1.050 · max 1.200 (n = 5)"
    for spread, key in (({"limp": rng}, "ratio:objective_unit_free"),  # by default f*'s ratio
                        ({"limp": {**rng, "objective": "objective"}}, "ratio")):
        write_report(nao, falls, tmp_path, pictures=False, spread=spread)
        page = (tmp_path / "report.html").read_text()
        cell = re.search(rf'<td data-fall="1" data-key="{key}"[^>]*>(.*?)</td>', page).group(1)
        assert text in cell and page.count("spread: ") == 1
    for spread, why in (({"seed": rng}, "'seed', which is not one of the falls"),
                        ({"limp": {"min": 1.0, "max": 2.0}}, "needs finite min, median, max"),
                        ({"limp": {**rng, "median": None}}, "needs finite min, median, max"),
                        ({"limp": {**rng, "objective": "f_star"}}, "objective 'f_star', which its report does not")):
        with pytest.raises(ValueError, match=why):
            write_report(nao, falls, tmp_path, pictures=False, spread=spread)


def test_the_card_takes_any_objective_and_measure(nao, falls, monkeypatch):
    """A measure registered later (peak joint torque) and an objective field added later reach the card."""
    monkeypatch.setitem(MEASURES, "peak_joint_torque", Measure("peak_joint_torque", "N m", "largest joint torque",
                                                               lambda ctx: None))

    @dataclasses.dataclass
    class Extended(DamageReport):
        objective_normalised: float | None = None

    def extend(f: ScoredFall, torque: float, norm: float) -> ScoredFall:
        d = Extended(**{k.name: getattr(f.damage, k.name) for k in dataclasses.fields(f.damage)},
                     objective_normalised=norm)
        d.measures = {**d.measures, "peak_joint_torque": torque}
        return ScoredFall(f.label, f.result, d)

    ext = [extend(falls[0], 20.0, 1.0), extend(falls[1], 5.0, 0.5)]
    assert list(objectives(ext[0].damage)) == ["objective", "objective_unit_free", "objective_normalised"]
    page = headline(nao, ext, None)
    c = cells(page)
    assert float(c[1, "measure:peak_joint_torque"]) == 5.0 and float(c[1, "ratio:objective_normalised"]) == 2.0
    assert f"{MEASURE_NAMES['peak_joint_torque']} (N m)" in page and "-75 % vs no reaction" in page
    assert "objective normalised(no reaction) / objective normalised" in page


def test_no_renderer_the_report_says_why(nao, falls, tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "off")
    summary = write_report(nao, falls, tmp_path)
    page = (tmp_path / "report.html").read_text()
    assert 'id="no-pictures"' in page and "MUJOCO_GL=off turns rendering off" in page
    assert not any((tmp_path / name).exists() for name in ("fall.mp4", "fall.gif", "bodymap.png"))
    assert "MUJOCO_GL=off" in summary["pictures"]["missing"]
    assert 'id="headline"' in page and (tmp_path / "table.csv").exists()


def test_a_failing_backend_is_reported_not_raised(nao, falls, pictures, tmp_path, monkeypatch):
    """A backend that cannot make a context leaves the report without pictures: here the other headless one, as
    PyOpenGL, once bound to one platform in a process, refuses the other."""
    other = "egl" if gl_backend() == "osmesa" else "osmesa"
    monkeypatch.setattr(render, "gl_backend", lambda: other)
    write_report(nao, falls, tmp_path)
    page = (tmp_path / "report.html").read_text()
    assert f"No pictures in this report: no offscreen renderer on this machine (OpenGL backend {other} failed" in page
    assert not (tmp_path / "fall.mp4").exists() and not (tmp_path / "fall.gif").exists()


def test_a_fall_that_was_not_scored_is_left_out_of_the_pictures(nao, falls, pictures, tmp_path):
    still = evaluate_named(nao, scenario("push-front", speed=0.05, max_wait=0.5), "hold", "pushed gently")
    assert still.damage.status == "no_fall"
    write_report(nao, [still], tmp_path / "alone")
    page = (tmp_path / "alone" / "report.html").read_text()
    assert "No pictures in this report: no fall was scored." in page
    assert "pushed gently was not scored (no_fall): " in page
    summary = write_report(nao, [falls[0], still], tmp_path / "mixed")
    assert summary["pictures"]["falls"] == ["no reaction"]
    c = cells((tmp_path / "mixed" / "report.html").read_text())
    assert c[1, "objective"] == "" and c[1, "ratio"] == "" and c[1, "violations"] == ""


def test_gl_backend_choice(monkeypatch):
    found = {"EGL": "libEGL.so.1", "OSMesa": "libOSMesa.so.8"}
    monkeypatch.setattr(render.ctypes.util, "find_library", lambda name: found.get(name))
    for value, backend in (("egl", "egl"), ("OSMesa", "osmesa"), ("glx", "glfw")):
        monkeypatch.setenv("MUJOCO_GL", value)
        assert gl_backend() == backend
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(RenderUnavailable, match="MUJOCO_GL=vulkan is not one of"):
        gl_backend()
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("DISPLAY", ":0")
    assert gl_backend() == "glfw"
    monkeypatch.delenv("DISPLAY")
    assert gl_backend() == "egl"
    del found["EGL"]
    assert gl_backend() == "osmesa"  # where EGL is missing
    found.clear()
    with pytest.raises(RenderUnavailable, match="neither libEGL nor libOSMesa"):
        gl_backend()


def test_key_frames_trigger_impacts_rest(falls):
    f = falls[0]
    r, d = f.result, f.damage
    frames = key_frames(f)
    assert [k.kind for k in frames] == ["trigger"] + ["impact"] * (len(frames) - 2) + ["rest"]
    assert r.times[frames[0].row] == pytest.approx(r.trigger_time)
    assert [i for k in frames for i in k.impacts] == d.impacts
    for k in frames[1:-1]:
        assert r.times[k.row] == pytest.approx(k.impacts[0].time)
        assert k.impacts[-1].time - k.impacts[0].time < SAME_FRAME_S
        imp = k.impacts[0]
        assert k.caption.startswith(f"{imp.time:.3f} s: {imp.link} hits at {imp.speed:.2f} m/s")
    rest = frames[-1].row
    ke = energies(r)[0]
    peak = ke[r.times >= r.trigger_time].max()
    assert r.times[rest] >= d.impacts[-1].time and ke[rest:].max() < REST_FRACTION * peak
    # the first such row: the one before is before the last impact, or moves again later
    assert r.times[rest - 1] < d.impacts[-1].time or ke[rest - 1:].max() >= REST_FRACTION * peak
    assert [k.kind for k in key_frames(f, max_impacts=1)] == ["trigger", "impact", "rest"]
    # impacts that start within SAME_FRAME_S of a frame's first share it
    first = d.impacts[0]
    near = dataclasses.replace(first, link="r_wrist", time=first.time + 0.8 * SAME_FRAME_S)
    later = dataclasses.replace(first, link="l_wrist", time=first.time + 1.2 * SAME_FRAME_S)
    groups = [k.impacts for k in key_frames(ScoredFall(f.label, r, dataclasses.replace(
        d, impacts=[first, near, later]))) if k.kind == "impact"]
    assert groups == [(first, near), (later,)]
    merged = key_frames(ScoredFall(f.label, r, dataclasses.replace(d, impacts=[first, near])))
    assert merged[1].caption == (f"{first.time:.3f} s: {first.link} hits at {first.speed:.2f} m/s, "
                                 f"r_wrist hits at {first.speed:.2f} m/s")


def test_joint_damage_is_the_objectives_weighting(nao, falls):
    for f in falls:
        d = f.damage
        dj = joint_damage(nao, d)
        inside = [nao.index(j) for j in d.objective_joints]
        assert np.isnan(np.delete(dj, inside)).all()  # the wrists: outside the objective
        J = d.impulses[inside]
        a = np.asarray(d.params["alpha"])
        worst = sum(d.params["mu"] * (a[k] * J[:, k].max()) ** d.params["gamma"] for k in range(4))
        assert dj[inside].sum() / len(inside) + worst == pytest.approx(d.objective, rel=1e-12)


def test_links_carry_the_joints_above_them(nao, falls):
    carry = link_joints(nao)
    assert carry["LBicep"] == ("LShoulderRoll", "LShoulderPitch")
    assert carry["Head"] == ("HeadPitch", "HeadYaw")
    assert carry["LThigh"] == ("LHipPitch", "LHipRoll", "LHipYawPitch")
    assert carry["torso"] == () and carry["l_wrist"] == ("LWristYaw",)
    dj = dict(zip(nao.joint_names, joint_damage(nao, falls[0].damage)))
    ld = link_damage(nao, falls[0].damage)
    assert "torso" not in ld and "l_wrist" not in ld
    assert ld["Head"] == max(dj["HeadPitch"], dj["HeadYaw"])


def test_orbit_camera_matches_mujoco_and_fits_the_spheres(nao):
    cam = OrbitCamera((0.3, -0.1, 0.2), 1.7, 120.0, -20.0)
    forward, right, up = cam.axes()
    model = build_spec(nao).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = mujoco.MjvScene(model, maxgeom=1000)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), mujoco.MjvPerturb(), cam.mjv(),
                           mujoco.mjtCatBit.mjCAT_ALL, scene)
    eyes = scene.camera  # MuJoCo's two eyes: one view, half the interpupillary distance either side of the head
    for gl in eyes:
        np.testing.assert_allclose(gl.forward, forward, atol=1e-6)
        np.testing.assert_allclose(gl.up, up, atol=1e-6)
    np.testing.assert_allclose((eyes[0].pos + eyes[1].pos) / 2, np.array(cam.lookat) - cam.distance * forward,
                               atol=1e-6)
    rng = np.random.default_rng(3)
    centres, radii = rng.normal(0, 0.4, (40, 3)), rng.uniform(0.01, 0.1, 40)
    fovy, aspect = 45.0, 4 / 3
    fit = OrbitCamera.fit(centres, radii, 120.0, -20.0, fovy, aspect, margin=1.0)
    q = centres - (np.array(fit.lookat) - fit.distance * forward)
    depth = q @ forward
    tan_v = np.tan(np.radians(fovy / 2))
    slack = np.minimum(depth * aspect * tan_v - (np.abs(q @ right) + radii), depth * tan_v - (np.abs(q @ up) + radii))
    assert slack.min() == pytest.approx(0.0, abs=1e-9)  # every sphere inside, the outermost on the frame's edge


def test_filmstrips_share_one_camera_and_highlight_the_impacting_link(pictures, falls):
    assert pictures.labels == [f.label for f in falls]
    hold, limp = pictures.strips
    # until the trigger both falls are the same motion: one camera draws the same picture
    assert np.abs(decode(hold[0][1]) - decode(limp[0][1])).mean() < 1.0
    assert decode(hold[0][1]).shape == (FRAME_SIZE[1], FRAME_SIZE[0], 3)
    for f, strip in zip(falls, (hold, limp)):
        assert [kf.kind for kf, _ in strip][::len(strip) - 1] == ["trigger", "rest"]
        assert orange_pixels(decode(strip[0][1])) == orange_pixels(decode(strip[-1][1])) == 0
        # the first contact's frame shows its link in orange (a later one may hide behind the body)
        kf, jpg = next((kf, jpg) for kf, jpg in strip if f.damage.first_contact in {i.link for i in kf.impacts})
        assert orange_pixels(decode(jpg)) > 100, kf.caption
    assert HIGHLIGHT_RGBA[0] > 0.9 > HIGHLIGHT_RGBA[2] + 0.8


def test_animation_and_body_maps(pictures, falls, nao, tmp_path):
    assert pictures.animation_kind == "mp4" and pictures.slowdown == VIDEO_SLOWDOWN
    (tmp_path / "fall.mp4").write_bytes(pictures.animation)
    meta, count, frames = read_video(tmp_path / "fall.mp4")
    assert count == len(frames) == video_frames(falls) > 10
    assert meta["duration"] == pytest.approx(count / VIDEO_FPS, abs=1 / VIDEO_FPS)
    lit = [orange_pixels(f) for f in frames]
    assert lit[0] == 0 and max(lit) > 1000  # standing on its feet before the trigger; links on the floor later
    assert pictures.damage_max == max(max(link_damage(nao, f.damage).values()) for f in falls)
    assert len(pictures.bodymaps) == len(falls)
    assert np.abs(pictures.bodymaps[0].astype(int) - pictures.bodymaps[1]).max() > 50  # different damage


def test_without_a_video_writer_the_animation_is_a_looping_gif(nao, falls, pictures, tmp_path, monkeypatch):
    def no_writer(*args, **kwargs):
        raise render.VideoUnavailable("imageio-ffmpeg is not installed")

    monkeypatch.setattr(pictures_module, "write_mp4", no_writer)
    summary = write_report(nao, falls, tmp_path)
    assert summary["pictures"]["files"] == ["fall.gif", "bodymap.png"] and not (tmp_path / "fall.mp4").exists()
    gif = Image.open(tmp_path / "fall.gif")
    assert gif.info["loop"] == 0 and gif.n_frames > 10
    assert gif.size[0] > len(falls) * FRAME_SIZE[0] and gif.size[1] == FRAME_SIZE[1]
    lit = [orange_pixels(np.asarray(f.convert("RGB"))) for f in ImageSequence.Iterator(gif)]
    assert lit[0] == 0 and max(lit) > 500
    page = (tmp_path / "report.html").read_text()
    assert "<video" not in page and page.count('src="data:image/gif;base64,') == 1
