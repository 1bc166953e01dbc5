"""Gymnasium environments over the same MuJoCo loop (CONTRACT.md sections 8 and 9).

``import sim`` registers three ids:

- ``psomfb/Navigation-v0`` (:class:`NavigationEnv`): one scenario;
  ``gymnasium.make("psomfb/Navigation-v0")`` with no arguments is the paper's dynamic
  scene (``models/scenarios/paper_dynamic.toml``), ``scenario=PATH`` any other.
- ``psomfb/Navigation-Random-v0`` (:class:`RandomNavigationEnv`): every ``reset`` draws
  a new world of static, bouncing and orbiting cylinders.
- ``psomfb/Navigation-Crowd-v0`` (:class:`CrowdNavigationEnv`): every ``reset`` draws a
  new crowd of pedestrians (CrowdNav's circle or square crossing).

The action is the planar velocity command (vx, vy) in m/s: a vector longer than the
scenario's ``max_speed`` is scaled down to it (the box of the action space is the disc's
bounding square), and a non-finite action is an error. The observation holds only what
the perception mode lets the robot know (see ``[perception] prior``): its own position,
velocity and clock, the goal, the rangefinder readings (-1: no hit), the sectors'
nearest ranges (``max_range`` where nothing is sensed) and Vs, and the prior map when
there is one. Every field has finite bounds (:func:`observation_space`) and is clipped
to them. Reward: 1 on the step the goal is reached, 0 otherwise. ``terminated`` on goal,
collision or stuck; ``truncated`` at the time limit. ``info`` holds ``outcome``,
``reason``, ``cost`` (Safety-Gymnasium's: 1.0 on a step with a MuJoCo robot-obstacle
contact or with ``swept_min_clearance < 0``, else 0.0), and the step's
``min_clearance`` and ``swept_min_clearance``. A step before the first ``reset`` or
after ``terminated``/``truncated`` raises ``gymnasium.error.ResetNeeded`` (the dm_env
below would silently start a new episode).

``render_mode="rgb_array"``: :meth:`NavigationEnv.render` returns the MuJoCo scene from
the ``top`` camera as an (H, W, 3) uint8 frame; it needs an OpenGL backend chosen before
MuJoCo is imported (``MUJOCO_GL=egl``: Mesa works headless). The random worlds are drawn
here from :mod:`world.scenario`'s primitives (the benchmark's generators live in
``bench/``, a layer above ``sim/``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from sim.episode import NavigationEnvironment, make_environment
from sim.task import NavigationTask
from world.assets import scenarios_dir
from world.generators import CrowdSpec, crowd_world, oracle_length
from world.scenario import MAX_SEED, Scenario, load_scenario, parse_scenario

#: The scene ``gymnasium.make("psomfb/Navigation-v0")`` builds without arguments.
PAPER_DYNAMIC = scenarios_dir() / "paper_dynamic.toml"
#: The render modes offered.
RENDER_MODES = ["rgb_array"]
#: The scene's cameras (``sim.scene``): above the arena, behind the robot.
CAMERAS = ("top", "follow")
#: A margin (m) added to the robot's reach in the position bounds: pose error, pushes.
POSITION_SLACK = 1.0
#: The largest radius a scenario file allows (``world.scenario``): the prior radii's bound.
MAX_RADIUS = 50.0


def observation_space(scenario: Scenario, fastest: float) -> spaces.Dict:
    """The observation space of an environment on this scenario (or family of worlds).

    The bounds, which :func:`clip_observation` enforces:

    - ``time``: [0, time_limit + control_period] (the last step ends at most one
      control period past the limit);
    - ``position``, ``goal``, ``prior_centers``: the scenario's bounds (``[arena]``, or
      the box around start, goal and obstacles) grown on each side by
      ``max_speed * time_limit + 1`` m: as far as the robot's own drive takes it in the
      episode, 1 m more for the pose estimate's error and pushes;
    - ``velocity``: +-2 (max_speed + fastest) per axis, ``fastest`` the fastest obstacle;
    - ``ray_ranges``: [-1, max_range]; ``sector_ranges``: [0, max_range];
    - ``prior_radii``: [0, 50] (the scenario format's largest radius).

    Args:
        scenario: the world.
        fastest: the fastest speed any obstacle of the worlds may have (m/s).

    Returns:
        The ``Dict`` space.
    """
    s = scenario
    n = s.rays_per_sector
    k = int(s.prior_obstacles().sum())
    reach = s.max_speed * s.time_limit + POSITION_SLACK
    lo = np.asarray(s.bounds[:2], dtype=np.float64) - reach
    hi = np.asarray(s.bounds[2:], dtype=np.float64) + reach
    speed = 2.0 * (s.max_speed + fastest)
    fields: dict[str, spaces.Space] = {
        "time": spaces.Box(0.0, s.time_limit + s.control_period, (1,), np.float64),
        "position": spaces.Box(lo, hi, (2,), np.float64),
        "velocity": spaces.Box(-speed, speed, (2,), np.float64),
        "goal": spaces.Box(lo, hi, (2,), np.float64),
        "ray_ranges": spaces.Box(-1.0, s.max_range, (12, n), np.float64),
        "sector_ranges": spaces.Box(0.0, s.max_range, (12,), np.float64),
        "sector_occupied": spaces.MultiBinary(12),
    }
    if k:
        fields["prior_centers"] = spaces.Box(np.tile(lo, (k, 1)), np.tile(hi, (k, 1)),
                                             (k, 2), np.float64)
        fields["prior_radii"] = spaces.Box(0.0, MAX_RADIUS, (k,), np.float64)
    return spaces.Dict(fields)


def clip_observation(obs: dict[str, Any], space: spaces.Dict) -> dict[str, np.ndarray]:
    """The dm_env observation as the Gymnasium one: the space's fields, new arrays, clipped.

    Args:
        obs: the task's observation dict.
        space: from :func:`observation_space`.

    Returns:
        One array per field of ``space``, inside it (``inf`` ranges become the bound).
    """
    out: dict[str, np.ndarray] = {}
    for key, box in space.spaces.items():
        if key == "sector_occupied":
            out[key] = np.array(obs[key], dtype=np.int8)
            continue
        value = np.array(obs[key], dtype=np.float64).reshape(box.shape)
        out[key] = np.clip(np.where(np.isnan(value), box.low, value), box.low, box.high)
    return out


def step_cost(contact: bool, swept_min_clearance: float) -> float:
    """Safety-Gymnasium's cost of one step: 1.0 on a violation of the collision rule.

    Args:
        contact: MuJoCo reported a robot-obstacle contact during the step.
        swept_min_clearance: the continuous collision rule's minimum over the step (m).

    Returns:
        1.0 when ``contact`` or ``swept_min_clearance < 0``, else 0.0.
    """
    return 1.0 if contact or swept_min_clearance < 0.0 else 0.0


def _fastest(scenario: Scenario) -> float:
    """The fastest obstacle's speed (m/s; 0 without obstacles)."""
    return max((float(o.speed) for o in scenario.obstacles), default=0.0)


class NavigationEnv(gym.Env):
    """The navigation task as a Gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": RENDER_MODES, "render_fps": 20}

    def __init__(self, scenario: str | Path | Scenario | None = None,
                 perception: str | None = None, profile: str | None = None,
                 render_mode: str | None = None, width: int = 480, height: int = 480,
                 camera: str = "top") -> None:
        """Build the environment.

        Args:
            scenario: a scenario file or a loaded scenario (default: the paper's dynamic
                scene, :data:`PAPER_DYNAMIC`).
            perception: overrides ``[perception] prior``.
            profile: overrides ``profile``.
            render_mode: None or ``"rgb_array"``.
            width: rendered frames' width (pixels).
            height: rendered frames' height (pixels).
            camera: the scene's camera to render (``top`` or ``follow``).

        Raises:
            ValueError: an unknown render mode, camera, perception or profile.
            RuntimeError: ``rgb_array`` asked for with no OpenGL backend (``MUJOCO_GL``).
        """
        self._check_render_mode(render_mode)
        if camera not in CAMERAS:
            raise ValueError(f"camera: unknown camera {camera!r} (choose from "
                             f"{', '.join(CAMERAS)})")
        self.render_mode = render_mode
        self._size = (int(height), int(width))
        self._camera = camera
        self._renderer: mujoco.Renderer | None = None
        self._perception, self._profile = perception, profile
        if scenario is None:
            scenario = PAPER_DYNAMIC
        base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self._use(base.with_planner(perception=perception, profile=profile))
        self.observation_space = observation_space(self.scenario, self._top_speed())
        self.action_space = spaces.Box(-self.scenario.max_speed, self.scenario.max_speed,
                                       (2,), np.float64)
        self.metadata = {**type(self).metadata,
                         "render_fps": 1.0 / self.scenario.control_period}
        #: Whether an episode is running (reset done, not yet terminated/truncated).
        self._running = False

    # ------------------------------------------------------------------ the world

    @staticmethod
    def _check_render_mode(render_mode: str | None) -> None:
        """Refuse a render mode not offered, and ``rgb_array`` without OpenGL."""
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode: unknown mode {render_mode!r} "
                             f"(choose from None, {', '.join(RENDER_MODES)})")
        if render_mode == "rgb_array" and not hasattr(mujoco, "GLContext"):
            raise RuntimeError("render_mode='rgb_array' needs an OpenGL backend: set "
                               "MUJOCO_GL=egl (or glfw, osmesa) before importing sim or "
                               "mujoco")

    def _top_speed(self) -> float:
        """The fastest obstacle speed the observation's velocity bound allows for.

        Returns:
            The scenario's fastest obstacle (the variants: their family's).
        """
        return _fastest(self.scenario)

    def _use(self, scenario: Scenario) -> None:
        """Build the MuJoCo environment of a scenario (a new model: the renderer too)."""
        self.scenario = scenario
        env, task = make_environment(scenario)
        self._env: NavigationEnvironment = env
        self._task: NavigationTask = task
        self._close_renderer()

    def _draw_world(self, rng: np.random.Generator) -> Scenario | None:
        """A new world for the next episode, from ``rng``; None: the same world.

        Args:
            rng: the environment's ``np_random``.

        Returns:
            The scenario, or None (this class: always the same scene).
        """
        return None

    # ------------------------------------------------------------------ Gymnasium API

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode.

        ``seed`` seeds ``np_random`` (Gymnasium's rule: without it, the generator goes
        on). The episode's noise seed (the sensors' and the pose's streams) is ``seed``
        when given, else drawn from ``np_random``; the variants draw their world from
        ``np_random`` first.

        Args:
            seed: the episode's seed.
            options: unused.

        Returns:
            ``(observation, info)``; ``info`` as a step's, for the state at t = 0.
        """
        super().reset(seed=seed)
        world = self._draw_world(self.np_random)
        noise = seed if seed is not None else int(self.np_random.integers(0, MAX_SEED))
        if world is not None:
            self._use(world.with_planner(seed=noise))
        elif noise != self.scenario.seed:
            # the same model: the task reads the seed at the episode's start
            self.scenario = self.scenario.with_planner(seed=noise)
            self._task.scenario = self.scenario
        ts = self._env.reset()
        self._running = True
        figures = self._task.log.figures
        gap = float(figures["min_clearance"][0])
        info = {"outcome": None, "reason": "", "cost": 0.0, "contact": False,
                "min_clearance": gap, "swept_min_clearance": gap}
        return clip_observation(ts.observation, self.observation_space), info

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool,
                                                dict[str, Any]]:
        """Apply the velocity command for one control period.

        Args:
            action: (vx, vy) in m/s; scaled down to ``max_speed``.

        Returns:
            ``(observation, reward, terminated, truncated, info)``. ``info``:
            ``outcome`` (the episode's, once it has one; ``"timeout"`` when truncated),
            ``reason``, ``cost`` (:func:`step_cost`: 1.0 if MuJoCo reported a
            robot-obstacle contact during the step or the step's
            ``swept_min_clearance`` is negative, else 0.0), ``contact`` (that
            contact), ``min_clearance`` (the smallest robot-obstacle surface distance at the
            step's physics steps, m; ``inf`` without obstacles) and
            ``swept_min_clearance`` (the continuous collision rule's minimum over the
            step, m).

        Raises:
            ResetNeeded: no episode is running (``reset`` not called yet, or the last
                step returned ``terminated`` or ``truncated``).
            ValueError: the action is not two finite numbers.
        """
        if not self._running:
            raise ResetNeeded("step() called with no episode running: call reset() first"
                              " (before the first step and after terminated or truncated)")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be two finite numbers (vx, vy), got {action!r}")
        log = self._task.log
        figures = log.figures  # the monitor's running record (a view: updated in place)
        kept = {name: float(figures[name][0]) for name in ("min_clearance", "swept_min")}
        contact_time, onsets = float(figures["contact_time"][0]), len(log.contact_onsets)
        # The step's own minima: the record starts the step at +inf and is given back
        # its episode minimum after (the minimum of the two), so the summary is unchanged.
        for name in kept:
            figures[name][0] = math.inf
        try:
            ts = self._env.step(a)
        finally:
            step_min = {name: float(figures[name][0]) for name in kept}
            for name, value in kept.items():
                figures[name][0] = min(value, step_min[name])
        touched = (float(figures["contact_time"][0]) > contact_time
                   or len(log.contact_onsets) > onsets)
        outcome = self._task.outcome
        terminated = outcome is not None
        truncated = ts.last() and not terminated
        self._running = not (terminated or truncated)
        info = {"outcome": outcome or ("timeout" if truncated else None),
                "reason": self._task.reason,
                "cost": step_cost(touched, step_min["swept_min"]),
                "contact": touched,
                "min_clearance": step_min["min_clearance"],
                "swept_min_clearance": step_min["swept_min"]}
        return clip_observation(ts.observation, self.observation_space), \
            float(ts.reward or 0.0), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The scene now, from the environment's camera.

        Returns:
            ``rgb_array``: an (H, W, 3) uint8 frame (rangefinder rays drawn); without a
            render mode: None (with Gymnasium's warning).
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without a render mode: make the environment "
                            "with render_mode='rgb_array'")
            return None
        physics = self._env.physics
        if self._renderer is None:
            model = physics.model.ptr
            height, width = self._size
            model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
            model.vis.global_.offheight = max(model.vis.global_.offheight, height)
            self._renderer = mujoco.Renderer(model, height, width)
            self._scene_option = mujoco.MjvOption()
            self._scene_option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = True
        self._renderer.update_scene(physics.data.ptr, camera=self._camera,
                                    scene_option=self._scene_option)
        return np.array(self._renderer.render(), dtype=np.uint8)

    def _close_renderer(self) -> None:
        """Free the renderer, if any (it is made again on the next render)."""
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
        self._renderer = None

    def close(self) -> None:
        """Free the renderer (calling it again does nothing)."""
        self._close_renderer()


# ---------------------------------------------------------------- random worlds


class FamilyNavigationEnv(NavigationEnv):
    """An environment whose every reset draws a new world of a family (:meth:`_draw`)."""

    def _draw(self, rng: np.random.Generator) -> Scenario:
        """A world of the family, from ``rng`` (the file's perception and profile).

        Args:
            rng: the generator drawn from.

        Returns:
            The scenario.
        """
        raise NotImplementedError

    def _draw_world(self, rng: np.random.Generator) -> Scenario:
        """One world of the family, from ``rng``.

        Args:
            rng: the environment's ``np_random``.

        Returns:
            The scenario, with this environment's perception and profile.
        """
        return self._draw(rng).with_planner(perception=self._perception,
                                            profile=self._profile)


class RandomNavigationEnv(FamilyNavigationEnv):
    """``psomfb/Navigation-Random-v0``: a new world of moving and static cylinders a reset.

    The arena is ``[0, size]^2``; the robot (r = 0.3 m) goes between opposite corners
    (0.1 and 0.9 of the side, either diagonal, either way). ``static`` cylinders of
    radius 0.3-0.8 m stand in ``[0.15, 0.85] * size``; ``moving`` ones of radius
    0.2-0.5 m, in turn ``bounce`` (off the arena's walls) and ``circular`` (orbit radius
    0.5-2 m), move at 0.05-0.3 m/s. No cylinder touches the start or the goal at t = 0
    (moving ones keep 0.5 m more), and a world with no path at t = 0 (the cylinders
    inflated by the robot's radius and 5 cm, :func:`world.generators.oracle_length`)
    is drawn again, from the same generator.
    """

    #: The movers' speeds (m/s).
    SPEEDS = (0.05, 0.3)

    def __init__(self, static: int = 4, moving: int = 4, size: float = 10.0,
                 time_limit: float = 60.0, perception: str | None = None,
                 profile: str | None = None, render_mode: str | None = None,
                 width: int = 480, height: int = 480, camera: str = "top") -> None:
        """Build the environment (on a placeholder world until the first ``reset``).

        Args:
            static: number of static cylinders.
            moving: number of moving cylinders.
            size: the arena's side (m).
            time_limit: seconds before ``truncated``.
            perception: ``[perception] prior`` (default ``static``: the static
                cylinders are the map).
            profile: ``profile`` (default ``ideal``).
            render_mode: None or ``"rgb_array"``.
            width: rendered frames' width (pixels).
            height: rendered frames' height (pixels).
            camera: the scene's camera to render.
        """
        self._family = (int(static), int(moving), float(size), float(time_limit))
        first = self._draw(np.random.default_rng(0))
        super().__init__(first, perception, profile, render_mode, width, height, camera)

    def _top_speed(self) -> float:
        """The movers' top speed: the velocity bound holds for every world of the family.

        Returns:
            m/s.
        """
        return self.SPEEDS[1]

    def _draw(self, rng: np.random.Generator, max_draws: int = 100) -> Scenario:
        """A solvable world of the family (the file's perception and profile).

        Args:
            rng: the generator drawn from.
            max_draws: worlds drawn before giving up.

        Returns:
            The scenario.

        Raises:
            RuntimeError: no solvable world in ``max_draws`` draws.
        """
        static, moving, size, time_limit = self._family
        for _ in range(max_draws):
            doc = random_document(rng, static, moving, size, time_limit, self.SPEEDS)
            if oracle_length(doc) is not None:  # a path at t = 0
                return parse_scenario(doc, "<psomfb/Navigation-Random-v0>")
        raise RuntimeError(f"no solvable world in {max_draws} draws "
                           f"({static} static, {moving} moving, size {size:g})")


def random_document(rng: np.random.Generator, static: int, moving: int, size: float,
                    time_limit: float, speeds: tuple[float, float]) -> dict[str, Any]:
    """One world of :class:`RandomNavigationEnv`'s family as a scenario document.

    Args:
        rng: the generator drawn from.
        static: number of static cylinders.
        moving: number of moving cylinders (first in the list).
        size: the arena's side (m).
        time_limit: the episode's time limit (s).
        speeds: (min, max) of the movers' speeds (m/s).

    Returns:
        A document for :func:`world.scenario.parse_scenario`.

    Raises:
        RuntimeError: the cylinders could not be placed in 10 000 tries.
    """
    robot_radius = 0.3
    corners = np.array([[0.1, 0.1], [0.9, 0.9], [0.1, 0.9], [0.9, 0.1]]) * size
    pair = [(0, 1), (1, 0), (2, 3), (3, 2)][int(rng.integers(4))]
    start, goal = corners[pair[0]], corners[pair[1]]
    obstacles: list[dict[str, Any]] = []
    for _ in range(10_000):
        if len(obstacles) == static + moving:
            break
        mover = len(obstacles) < moving
        r = float(rng.uniform(0.2, 0.5) if mover else rng.uniform(0.3, 0.8))
        c = rng.uniform(0.15 * size, 0.85 * size, size=2)
        keep_out = robot_radius + r + (0.5 if mover else 0.05)
        if min(np.hypot(*(c - start)), np.hypot(*(c - goal))) <= keep_out:
            continue
        ob: dict[str, Any] = {"center": [round(float(v), 4) for v in c], "radius": round(r, 4)}
        if mover:
            speed = round(float(rng.uniform(*speeds)), 4)
            if len(obstacles) % 2 == 0:
                ob.update(motion="bounce", speed=speed,
                          heading_deg=round(float(rng.uniform(0.0, 360.0)), 2))
            else:
                orbit = float(rng.uniform(0.5, 2.0))
                a = float(rng.uniform(0.0, 2.0 * math.pi))
                oc = c - orbit * np.array([math.cos(a), math.sin(a)])
                ob.update(motion="circular", speed=speed,
                          orbit_center=[round(float(v), 4) for v in oc],
                          clockwise=bool(rng.uniform() < 0.5))
        obstacles.append(ob)
    if len(obstacles) < static + moving:
        raise RuntimeError(f"placed {len(obstacles)} of {static + moving} cylinders")
    return {
        "name": "navigation-random",
        "description": f"random world: {static} static, {moving} moving cylinders",
        "robot": {"start": start.tolist(), "goal": goal.tolist(), "radius": robot_radius},
        "sim": {"time_limit": time_limit, "world_seed": int(rng.integers(0, MAX_SEED))},
        "arena": {"bounds": [0.0, 0.0, size, size]},
        "obstacles": obstacles,
    }


# ---------------------------------------------------------------- crowds


class CrowdNavigationEnv(FamilyNavigationEnv):
    """``psomfb/Navigation-Crowd-v0``: a new crowd of pedestrians at each reset.

    CrowdNav's setting (Chen et al., ICRA 2019; ``crowd_sim.py``), drawn by
    :func:`world.generators.crowd_world` (the benchmark's crowd suite's generator) from a
    seed taken from ``np_random``: the robot (r = 0.3 m)
    crosses from ``centre - (0, 4)`` to ``centre + (0, 4)`` while ``people`` pedestrians
    (r = 0.3 m, preferred speed 1 m/s, 70 kg, ``motion = "pedestrian"``: the social
    force) walk between a start and a goal, drawn as CrowdNav's humans: ``circle``
    crossing (on the circle of radius 4 m plus a noise, the goal opposite) or ``square``
    crossing (start and goal in opposite halves of a 10 m square). No pedestrian starts
    within 1 m of the robot's start or goal or of another's start (square crossing: nor
    its goal of theirs). The arena is 14 m square around the centre (7, 7).
    """

    #: The pedestrians' preferred speed (m/s).
    SPEED = 1.0

    def __init__(self, people: int = 10, generator: str = "circle",
                 time_limit: float = 60.0, perception: str | None = None,
                 profile: str | None = None, render_mode: str | None = None,
                 width: int = 480, height: int = 480, camera: str = "top") -> None:
        """Build the environment (on a placeholder crowd until the first ``reset``).

        Args:
            people: number of pedestrians.
            generator: ``"circle"`` or ``"square"`` crossing.
            time_limit: seconds before ``truncated``.
            perception: ``[perception] prior`` (default ``static``: no map, all move).
            profile: ``profile`` (default ``ideal``).
            render_mode: None or ``"rgb_array"``.
            width: rendered frames' width (pixels).
            height: rendered frames' height (pixels).
            camera: the scene's camera to render.

        Raises:
            ValueError: an unknown generator.
        """
        if generator not in ("circle", "square"):
            raise ValueError(f"generator: unknown generator {generator!r} "
                             "(choose from circle, square)")
        self._family = (int(people), generator, float(time_limit))
        first = self._draw(np.random.default_rng(0))
        super().__init__(first, perception, profile, render_mode, width, height, camera)

    def _top_speed(self) -> float:
        """The pedestrians' preferred speed (the velocity bound's obstacle speed).

        Returns:
            m/s.
        """
        return self.SPEED

    def _draw(self, rng: np.random.Generator) -> Scenario:
        """A crowd of the family (the file's perception and profile).

        Args:
            rng: the generator drawn from.

        Returns:
            The scenario.
        """
        people, generator, time_limit = self._family
        spec = CrowdSpec(generator, people, speed=self.SPEED, time_limit=time_limit)
        doc = crowd_world(spec, int(rng.integers(0, MAX_SEED)), name="navigation-crowd")
        return parse_scenario(doc, "<psomfb/Navigation-Crowd-v0>")
