"""Render a simulated fall offscreen (MuJoCo's renderer; set MUJOCO_GL=egl on a machine without a display), from
a side camera, optionally with a bright marker on a link: for videos of falls and for validating the tracker
against the simulator. The recorded states are replayed, not simulated again; the marker is visual only.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np

from retarget.robots.model import Robot
from retarget.robots.mujoco_model import build_spec
from retarget.sim.result import SimResult


@dataclass(frozen=True)
class SideCamera:
    """A pinhole camera on the -y side looking along +y (the x-z plane of a front or back fall). pos (3,) m."""

    pos: tuple[float, float, float] = (0.0, -1.2, 0.25)
    fovy_deg: float = 45.0
    width: int = 640
    height: int = 480

    def project(self, p: np.ndarray) -> np.ndarray:
        """(…, 2) pixel coordinates (x right, y down) of world points p (…, 3)."""
        d = np.asarray(p) - np.asarray(self.pos)
        f = (self.height / 2) / np.tan(np.radians(self.fovy_deg) / 2)
        return np.stack([self.width / 2 + f * d[..., 0] / d[..., 1], self.height / 2 - f * d[..., 2] / d[..., 1]], -1)

    def m_per_px(self, depth_y: float) -> float:
        """Metres per pixel in the plane y = depth_y."""
        return 2 * (depth_y - self.pos[1]) * np.tan(np.radians(self.fovy_deg) / 2) / self.height


def render_fall(robot: Robot, result: SimResult, camera: SideCamera = SideCamera(), *, marker_link: str | None = None,
                marker_offset: tuple[float, float, float] = (0.0, 0.0, 0.0), marker_radius: float = 0.012,
                rows: range | None = None) -> Iterator[tuple[int, float, np.ndarray, np.ndarray | None]]:
    """Yield (row, time s, grey float32 frame (H, W), marker world position (3,) or None) for recorded rows."""
    spec = build_spec(robot, timestep=result.meta["timestep_s"])
    spec.compiler.discardvisual = False  # keep the visual-only marker (the URDF import discards such geoms)
    if marker_link:
        spec.body(marker_link).add_geom(name="marker", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                                        size=[marker_radius, 0, 0], pos=list(marker_offset), rgba=[1, 1, 1, 1],
                                        contype=0, conaffinity=0, mass=0.0)
    for g in spec.geoms:
        if g.name == "floor":
            g.rgba = [0.15, 0.15, 0.15, 1]
        elif g.name != "marker":
            g.rgba = [0.45, 0.45, 0.5, 1]
    spec.worldbody.add_camera(name="side", pos=list(camera.pos), xyaxes=[1, 0, 0, 0, 0, 1], fovy=camera.fovy_deg)
    model = spec.compile()
    data = mujoco.MjData(model)
    gid = model.geom("marker").id if marker_link else None
    with mujoco.Renderer(model, camera.height, camera.width) as renderer:
        for k in rows if rows is not None else range(len(result.times)):
            data.qpos[:] = result.state_qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="side")
            rgb = renderer.render()
            grey = (rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)) / 255.0
            yield k, float(result.times[k]), grey, (data.geom_xpos[gid].copy() if gid is not None else None)
