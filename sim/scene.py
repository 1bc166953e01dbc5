"""Build the MJCF scene of a scenario with dm_control.mjcf, once per episode."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from dm_control import mjcf

from psomfb.sectors import N_SECTORS, ray_bearings
from world.scenario import Scenario

__all__ = ["build_scene"]

MODEL_DIR = Path(__file__).resolve().parents[1] / "models"
ROBOT_XML = MODEL_DIR / "disc_robot.xml"
ROBOT_HALF_HEIGHT = 0.1
OBSTACLE_HALF_HEIGHT = 0.25
#: Contact parameters of robot and obstacles alike (MuJoCo takes the larger friction of a
#: pair and mixes solref): rubber bumper on painted furniture, a stiff contact.
CONTACT_FRICTION = [0.5, 0.005, 0.0001]
CONTACT_SOLREF = [0.01, 1.0]


def build_scene(scenario: Scenario) -> mjcf.RootElement:
    """The scene: the robot of ``models/disc_robot.xml``, a floor, obstacles, rays.

    Args:
        scenario: the validated scenario.

    Returns:
        The MJCF root; compile it with ``Physics.from_mjcf_model``.
    """
    root = mjcf.from_path(str(ROBOT_XML))
    root.model = scenario.name
    root.option.timestep = scenario.timestep
    robot = root.find("body", "robot")
    robot.pos = [scenario.start[0], scenario.start[1], ROBOT_HALF_HEIGHT]
    body = root.find("geom", "body")
    body.size = [scenario.robot_radius, ROBOT_HALF_HEIGHT]
    # The drive is the model's: mass, a velocity servo whose gain gives the time
    # constant lag (m dv/dt = kv (u - v)), and force limits that cap the acceleration.
    realism = scenario.realism
    body.mass = realism.mass
    force = realism.mass * realism.max_accel
    for name in ("vx", "vy"):
        actuator = root.find("actuator", name)
        actuator.kv = realism.mass / realism.lag
        actuator.forcerange = [-force, force]
    # Start the joints at zero: the body's pos carries the start position.
    lo, hi = scenario.bounds[:2], scenario.bounds[2:]
    centre = (lo + hi) / 2.0
    half = (hi - lo) / 2.0 + 2.0
    root.worldbody.add("geom", name="floor", type="plane", pos=[centre[0], centre[1], 0],
                       size=[half[0], half[1], 0.05], rgba=[0.62, 0.64, 0.62, 1],
                       contype=0, conaffinity=0)
    root.worldbody.add("site", name="goal", type="cylinder",
                       pos=[scenario.goal[0], scenario.goal[1], 0.001],
                       size=[scenario.goal_tolerance + 0.05, 0.001], rgba=[0.1, 0.8, 0.2, 0.6])
    for i, obstacle in enumerate(scenario.obstacles):
        body = root.worldbody.add("body", name=f"obstacle_{i}", mocap=True,
                                  pos=[obstacle.center[0], obstacle.center[1],
                                       OBSTACLE_HALF_HEIGHT])
        body.add("geom", name=f"obstacle_{i}", type="cylinder",
                 size=[obstacle.radius, OBSTACLE_HALF_HEIGHT], contype=2, conaffinity=1,
                 friction=CONTACT_FRICTION, solref=CONTACT_SOLREF,
                 rgba=[0.85, 0.3, 0.2, 1] if obstacle.motion != "static" else [0.4, 0.4, 0.45, 1])
    # Cameras for --video: one above the arena looking down, one following the robot.
    span = float(max(hi - lo))
    root.worldbody.add("light", name="sun", pos=[centre[0], centre[1], span + 5.0],
                       dir=[0, 0, -1], directional=True, diffuse=[0.5, 0.5, 0.5])
    root.worldbody.add("camera", name="top", pos=[centre[0], centre[1], 1.05 * span + 1.0],
                       xyaxes=[1, 0, 0, 0, 1, 0], fovy=60)
    robot.add("camera", name="follow", mode="trackcom", pos=[0.0, -3.0, 3.0],
              xyaxes=[1, 0, 0, 0, 0.707, 0.707], fovy=60)
    bearings = ray_bearings(scenario.rays_per_sector)
    for k in range(N_SECTORS):
        for j, angle in enumerate(bearings[k]):
            name = f"ray_{k + 1:02d}_{j:02d}"
            robot.add("site", name=name, pos=[0, 0, 0], size=[0.005],
                      zaxis=[float(np.cos(angle)), float(np.sin(angle)), 0.0], group=4)
            root.sensor.add("rangefinder", name=name, site=name, cutoff=scenario.max_range)
    return root
