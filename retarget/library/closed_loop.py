"""The simulated robot driven by the fall runtime in a closed loop: what is scored is what runs on the robot.

Every control period (the library's, 10 ms by default) the runtime is fed the simulated IMU (the torso
orientation and angular rate sensors) at that time; until it detects a fall the robot stands on its stance gains,
as in any scenario; once its fall starts, its joint targets and stiffness go to the servo model (rate-limited to
the joint speeds, held between control steps), with the robot's fall gains scaled by the stiffness.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from retarget.library.library import FallLibrary
from retarget.library.runtime import FallRuntime
from retarget.robots import sensors
from retarget.robots.model import Robot
from retarget.robots.mujoco_model import MjIndex
from retarget.sim.result import SimResult
from retarget.sim.rollout import SimulationError, control_tick, play, reaction_steps, run_to_trigger, scenario_model
from retarget.sim.scenarios import Scenario


def simulate_library(robot: Robot, scen: Scenario, library: FallLibrary) -> tuple[SimResult, FallRuntime]:
    """One fall of `robot` under `scen` (its push, floor, time step; its detector and control period are replaced by
    the library's) with the runtime in the loop; returns the result and the runtime (which fall it picked, the
    direction it measured)."""
    if library.robot != robot.name:
        raise SimulationError(f"the library is for robot {library.robot!r}, not {robot.name!r}",
                              fix=f"build a library for {robot.name} (retarget library build)")
    if tuple(library.joint_names) != tuple(robot.joint_names):
        raise SimulationError("the library's joints are not the robot's", fix="rebuild the library for this robot")
    scen = replace(scen, detector=library.detector, reaction="sequence", control_period=library.control_period_s)
    model = scenario_model(robot, scen)
    idx = MjIndex.of(model, robot)
    quat, gyro = idx.sensors[sensors.IMU_QUAT], idx.sensors[sensors.IMU_GYRO]
    runtime = FallRuntime(library)

    def tick(data: mujoco.MjData) -> bool:
        return control_tick(data.time, model.opt.timestep, scen.control_period)

    def detect(data: mujoco.MjData) -> float | None:
        if tick(data):
            runtime.step(data.time, data.sensordata[quat], data.sensordata[gyro])
        return runtime.detected_at

    pre = run_to_trigger(robot, scen, detect)
    held: list[np.ndarray | None] = [None, None]

    def command(k: int, data: mujoco.MjData) -> tuple[np.ndarray | None, np.ndarray | None]:
        if tick(data):
            cmd = runtime.step(data.time, data.sensordata[quat], data.sensordata[gyro])
            if cmd is not None:
                held[:] = cmd.targets[idx.motor_joint], cmd.stiffness[idx.motor_joint]
        return held[0], held[1]

    played = [f.sequence for f in library.falls if f.name in runtime.playing]  # picked at detection
    n_steps = reaction_steps(scen, played, model.opt.timestep)
    return play(robot, scen, pre, command, n_steps), runtime
