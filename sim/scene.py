"""Build the MJCF scene of a scenario as XML text, once per episode.

The robot comes from ``models/disc_robot.xml``; the scenario sets its start, radius,
mass and drive, and adds the floor, the goal marker, one cylinder body per obstacle,
the cameras and the rangefinder fan. Numbers are written with Python's ``repr`` (the
shortest text that reads back as the same double), so the compiled model holds exactly
the scenario's values. The standard library's ElementTree builds the tree; the
rangefinder fan, the same for every scene of the same rays and range, is made once a
process and put in as text: half a millisecond a scene, where an episode of a sweep
lasts a tenth of a second.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import numpy as np

from psomfb.sectors import N_SECTORS, ray_bearings
from world.assets import models_dir
from world.scenario import Obstacle, Scenario

__all__ = ["scene_xml"]

MODEL_DIR = models_dir()  # the checkout's models/, or the installed package data
ROBOT_XML = MODEL_DIR / "disc_robot.xml"
ROBOT_HALF_HEIGHT = 0.1
OBSTACLE_HALF_HEIGHT = 0.25
#: Contact parameters of robot and obstacles alike (MuJoCo takes the larger friction of a
#: pair and mixes solref): rubber bumper on painted furniture, a stiff contact.
CONTACT_FRICTION = [0.5, 0.005, 0.0001]
CONTACT_SOLREF = [0.01, 1.0]
#: The mass of a kinematic mover (kg): next to the robot's few kilograms (or a
#: pedestrian's 70), a contact changes its velocity by a billionth of theirs within a
#: step, after which the task gives it its law's velocity again: infinite mass, as a
#: kinematic body has, for the contact solver.
KINEMATIC_MASS = 1e9
#: Placeholders where the fan's text goes (see :func:`_fan_xml`).
_FAN_SITES, _FAN_SENSORS = "fan_sites_here", "fan_sensors_here"


def _num(values: float | Iterable[float]) -> str:
    """MJCF text of a number or a vector: integers as such, floats' shortest exact decimal."""
    if isinstance(values, int | np.integer):
        return str(int(values))
    if isinstance(values, float | np.floating):
        return repr(float(values))
    return " ".join(repr(float(v)) for v in values)


def _add(parent: ET.Element, tag: str, **attributes: object) -> ET.Element:
    """A child element; numbers and vectors written exactly, strings and flags as they are."""
    text = {}
    for key, value in attributes.items():
        if isinstance(value, bool):
            text[key] = "true" if value else "false"
        elif isinstance(value, str):
            text[key] = value
        else:
            text[key] = _num(value)
    return ET.SubElement(parent, tag, text)


def _add_obstacle(world: ET.Element, i: int, obstacle: Obstacle) -> None:
    """Obstacle i as a body: welded to the world if it never moves, else on two slide joints.

    A moving obstacle is a body whose velocity MuJoCo's contact solver sees (its joints'
    ``qvel``), so that a contact is damped on the relative velocity of the two bodies.
    A kinematic mover (every law but ``pedestrian``) is given its law's position and
    velocity every step by the task and is heavy enough
    (:data:`KINEMATIC_MASS`) that a contact does not move it within the step: it keeps
    its path whatever it touches. A pedestrian has its own mass, is driven by the
    social force and is pushed by what it touches. The body stands at the origin and
    the joints' coordinates are the obstacle's centre, exactly.
    """
    colour = [0.4, 0.4, 0.45, 1] if obstacle.motion == "static" else [0.85, 0.3, 0.2, 1]
    geom = {"type": "cylinder", "size": [obstacle.radius, OBSTACLE_HALF_HEIGHT],
            "contype": 2, "conaffinity": 1, "friction": CONTACT_FRICTION,
            "solref": CONTACT_SOLREF, "rgba": colour}
    if obstacle.motion == "static" or obstacle.speed <= 0.0:  # it never moves: welded
        holder = _add(world, "body", name=f"obstacle_{i}",
                      pos=[obstacle.center[0], obstacle.center[1], OBSTACLE_HALF_HEIGHT])
        _add(holder, "geom", name=f"obstacle_{i}", **geom)
        return
    holder = _add(world, "body", name=f"obstacle_{i}", pos=[0.0, 0.0, OBSTACLE_HALF_HEIGHT])
    for axis, label in (([1, 0, 0], "x"), ([0, 1, 0], "y")):
        _add(holder, "joint", name=f"obstacle_{i}_{label}", type="slide", axis=axis,
             damping=0.0, armature=0.0, limited=False)
    if obstacle.motion == "pedestrian":
        # a person: pushed by the robot, the movers and the other people (contype 4)
        geom.update(contype=4, conaffinity=7, mass=obstacle.mass, rgba=[0.95, 0.75, 0.2, 1])
    else:
        geom["mass"] = KINEMATIC_MASS
    _add(holder, "geom", name=f"obstacle_{i}", **geom)


def scene_xml(scenario: Scenario) -> str:
    """The scene: the robot of ``models/disc_robot.xml``, a floor, obstacles, rays.

    Args:
        scenario: the validated scenario.

    Returns:
        The MJCF text; compile it with ``Physics.from_xml_string``.
    """
    root = ET.parse(ROBOT_XML).getroot()
    root.set("model", scenario.name)
    root.find("option").set("timestep", _num(scenario.timestep))
    robot = root.find("worldbody/body[@name='robot']")
    robot.set("pos", _num([scenario.start[0], scenario.start[1], ROBOT_HALF_HEIGHT]))
    body = robot.find("geom[@name='body']")
    body.set("size", _num([scenario.robot_radius, ROBOT_HALF_HEIGHT]))
    # The drive is the model's: mass, a velocity servo whose gain gives the time
    # constant lag (m dv/dt = kv (u - v)), and force limits that cap the acceleration.
    realism = scenario.realism
    body.set("mass", _num(realism.mass))
    force = realism.mass * realism.max_accel
    for name in ("vx", "vy"):
        actuator = root.find(f"actuator/velocity[@name='{name}']")
        actuator.set("kv", _num(realism.mass / realism.lag))
        actuator.set("forcerange", _num([-force, force]))
    # Start the joints at zero: the body's pos carries the start position.
    lo, hi = scenario.bounds[:2], scenario.bounds[2:]
    centre = (lo + hi) / 2.0
    half = (hi - lo) / 2.0 + 2.0
    world = root.find("worldbody")
    _add(world, "geom", name="floor", type="plane", pos=[centre[0], centre[1], 0],
         size=[half[0], half[1], 0.05], rgba=[0.62, 0.64, 0.62, 1], contype=0,
         conaffinity=0)
    _add(world, "site", name="goal", type="cylinder",
         pos=[scenario.goal[0], scenario.goal[1], 0.001],
         size=[scenario.goal_tolerance + 0.05, 0.001], rgba=[0.1, 0.8, 0.2, 0.6])
    for i, obstacle in enumerate(scenario.obstacles):
        _add_obstacle(world, i, obstacle)
    # Cameras for --video: one above the arena looking down, one following the robot.
    span = float(max(hi - lo))
    _add(world, "light", name="sun", pos=[centre[0], centre[1], span + 5.0],
         dir=[0, 0, -1], directional=True, diffuse=[0.5, 0.5, 0.5])
    _add(world, "camera", name="top", pos=[centre[0], centre[1], 1.05 * span + 1.0],
         xyaxes=[1, 0, 0, 0, 1, 0], fovy=60)
    _add(robot, "camera", name="follow", mode="trackcom", pos=[0.0, -3.0, 3.0],
         xyaxes=[1, 0, 0, 0, 0.707, 0.707], fovy=60)
    sensors = root.find("sensor")
    if sensors is None:
        sensors = ET.SubElement(root, "sensor")
    # The fan (216 elements) is the same for every scene of the same rays and range:
    # its text is made once and put where its placeholders stand.
    ET.SubElement(robot, _FAN_SITES)
    ET.SubElement(sensors, _FAN_SENSORS)
    sites, rangefinders = _fan_xml(scenario.rays_per_sector, scenario.max_range)
    text = ET.tostring(root, encoding="unicode")
    return text.replace(f"<{_FAN_SITES} />", sites, 1).replace(f"<{_FAN_SENSORS} />",
                                                              rangefinders, 1)


@functools.lru_cache(maxsize=8)
def _fan_xml(rays_per_sector: int, max_range: float) -> tuple[str, str]:
    """The rangefinder fan's MJCF text: its sites (on the robot) and its sensors.

    Args:
        rays_per_sector: N, rays per 30-degree sector.
        max_range: the rangefinders' cutoff (m).

    Returns:
        ``(sites, rangefinders)``: the ``<site>`` elements, ray by ray, sector by
        sector, and the ``<rangefinder>`` elements in the same order.
    """
    robot, sensors = ET.Element("body"), ET.Element("sensor")
    bearings = ray_bearings(rays_per_sector)
    for k in range(N_SECTORS):
        for j, angle in enumerate(bearings[k]):
            name = f"ray_{k + 1:02d}_{j:02d}"
            _add(robot, "site", name=name, pos=[0, 0, 0], size=[0.005],
                 zaxis=[float(np.cos(angle)), float(np.sin(angle)), 0.0], group=4)
            _add(sensors, "rangefinder", name=name, site=name, cutoff=max_range)
    return ("".join(ET.tostring(e, encoding="unicode") for e in robot),
            "".join(ET.tostring(e, encoding="unicode") for e in sensors))
