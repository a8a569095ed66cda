"""A MuJoCo-rendered video of the NAO falling, with a marker on the head: the tracked head speed matches the
simulated one within 5 % after calibration (software EGL rendering: MUJOCO_GL=egl)."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.mark.slow  # renders every recorded frame of a 0.5 ms simulation (about 1.5 min on 2 cores)
def test_tracked_head_speed_matches_the_simulation(nao):
    from retarget.damage.score import score
    from retarget.sim.render import SideCamera, render_fall
    from retarget.sim.rollout import simulate
    from retarget.sim.scenarios import scenario
    from retarget.tracking.calibration import ScaleBar, to_metres
    from retarget.tracking.smoothing import derivatives
    from retarget.tracking.trackers import track_points

    res = simulate(nao, scenario("push-back", reaction="hold", after=0.6))
    impact = score(res, nao).impacts[0].time
    rows = range(int(np.searchsorted(res.times, res.start_time - 0.05)), int(np.searchsorted(res.times, impact)))
    cam = SideCamera(width=480, height=360)
    try:
        out = list(render_fall(nao, res, cam, marker_link="Head", marker_offset=(0.0, -0.07, 0.055), rows=rows))
    except Exception as exc:  # no OpenGL on this machine
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    frames = [(k, t, img) for k, t, img, _ in out]
    marker = np.array([p for *_, p in out])  # true marker positions (m)
    track = track_points(frames, {"head": tuple(cam.project(marker[0]))}, template_half=8, search_half=25)
    assert track.valid.all()
    assert np.abs(marker[:, 1] - marker[0, 1]).max() < 1e-3  # the marker stays in its plane: one scale holds
    m = cam.m_per_px(marker[0, 1])
    cal = ScaleBar((0.0, 0.0), (1.0 / m, 0.0), 1.0)
    kin = derivatives(to_metres(track, cal), track.times, "rts")
    v_true = np.linalg.norm(np.gradient(marker[:, [0, 2]], track.times, axis=0), axis=1)
    fast = (v_true > 0.5) & (track.times < track.times[-1] - 0.01)
    rel = np.abs(kin["speed"][fast, 0] - v_true[fast]) / v_true[fast]
    assert rel.mean() < 0.05
    assert abs(kin["speed"][fast, 0].max() - v_true[fast].max()) < 0.05 * v_true[fast].max()
    # the simulated body point the comparison uses is the rendered marker's path
    from retarget.sim.result import body_point_path

    sim = body_point_path(res, "Head", (0.0, -0.07, 0.055))
    np.testing.assert_allclose(sim["position"][list(rows)], marker[:, [0, 2]], atol=1e-9)
