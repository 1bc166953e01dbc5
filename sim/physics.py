"""A dm_control Physics for the testbed: named accessors, and MuJoCo's steps through its API.

Everything here goes through MuJoCo's Python bindings (``mujoco.mj_step1``/``mj_step2``,
``mujoco.rollout``, ``mj_getState``/``mj_setState``, ``model.opt.disableflags``) and
dm_control's public ``Physics``; no struct is read by address.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import mujoco
import numba
import numpy as np
from dm_control.mujoco import Physics
from mujoco import rollout

from psomfb.sectors import N_SECTORS

_NO_CONTACT = np.zeros(0, dtype=int)
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_NO_CONTACTS = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
#: The state a rollout returns per step, and what it sets per step (the velocity
#: command).
FULL_STATE = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
ROLLOUT_CONTROL = int(mujoco.mjtState.mjSTATE_CTRL)


def nearest_per_sector(rays: np.ndarray, limit: float) -> np.ndarray:
    """(12,) nearest hit per sector closer than ``limit``, else ``inf``.

    Args:
        rays: (12, N) readings (-1: no hit).
        limit: detection distance from the robot centre, ``r_MR + SR``.

    Returns:
        The nearest range of each sector.
    """
    return _nearest_per_sector(np.ascontiguousarray(rays, dtype=float), float(limit))


@numba.njit(cache=True)
def _nearest_per_sector(rays: np.ndarray, limit: float) -> np.ndarray:
    """:func:`nearest_per_sector` compiled (it runs every control tick)."""
    out = np.full(len(rays), np.inf)
    for k in range(len(rays)):
        for r in rays[k]:
            if 0.0 <= r < limit and r < out[k]:
                out[k] = r
    return out


@numba.njit(cache=True)
def _cut_rays(sensordata: np.ndarray, rays_per_sector: int, max_range: float) -> np.ndarray:
    """(12, N) readings: MuJoCo's rangefinder values, -1 (no hit) at or beyond the cutoff."""
    rays = np.empty((N_SECTORS, rays_per_sector))
    for k in range(N_SECTORS):
        for j in range(rays_per_sector):
            r = sensordata[k * rays_per_sector + j]
            rays[k, j] = -1.0 if max_range > 0.0 and r >= max_range else r
    return rays


@numba.njit(cache=True)
def _read_rays(sensordata: np.ndarray, rays_per_sector: int, max_range: float,
               limit: float) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`NavigationPhysics.ray_ranges` and :func:`nearest_per_sector` in one call."""
    rays = _cut_rays(sensordata, rays_per_sector, max_range)
    return rays, _nearest_per_sector(rays, limit)


class NavigationPhysics(Physics):
    """Physics of one scene: a disc robot among cylinder bodies, read as named quantities.

    ``step(n)`` advances n physics steps: by ``stepper(self, n)`` where the task set one
    (it moves the obstacles and monitors every step), else by MuJoCo's ``mj_step``. The
    primitives a stepper uses are here: :meth:`roll_out` (steps with the obstacles
    placed per step, their states returned), :meth:`set_state`, :meth:`integrate` and
    :meth:`settle` (a step in two halves), :meth:`cast_rays`.
    """

    #: Takes ``n`` physics steps for the task (set by it); None: plain ``mj_step``.
    stepper: Callable[[NavigationPhysics, int], None] | None = None

    def after_reset(self) -> None:
        """dm_control's hook after a (re)load or reset: also looks the scene's names up."""
        super().after_reset()
        self._cache_ids()

    def _cache_ids(self) -> None:
        model = self.model
        self._mj_model = model.ptr
        self._mj_data = data = self.data.ptr
        self._robot_body = model.name2id("robot", "body")
        self._robot_geom = model.name2id("body", "geom")
        joint_x = int(model.jnt_qposadr[model.name2id("slide_x", "joint")])
        joint_y = int(model.jnt_qposadr[model.name2id("slide_y", "joint")])
        self._dof_x = model.jnt_dofadr[model.name2id("slide_x", "joint")]
        self._dof_y = model.jnt_dofadr[model.name2id("slide_y", "joint")]
        n_obs = sum(1 for i in range(model.nbody) if model.id2name(i, "body").startswith(
            "obstacle_"))
        self._obstacle_geoms = np.array(
            [model.name2id(f"obstacle_{i}", "geom") for i in range(n_obs)], dtype=int)
        bodies = [model.name2id(f"obstacle_{i}", "body") for i in range(n_obs)]
        # A static obstacle is welded to the world (its body's position is its centre);
        # a moving one hangs on two slide joints whose coordinates are its centre.
        jointed = np.array([model.body_jntnum[b] == 2 for b in bodies], dtype=bool).reshape(n_obs)
        self._movers = np.flatnonzero(jointed)
        first = [int(model.body_jntadr[bodies[i]]) for i in self._movers]
        self._mover_qpos = np.array([[model.jnt_qposadr[j], model.jnt_qposadr[j + 1]]
                                     for j in first], dtype=int).reshape(-1, 2)
        self._mover_dofs = np.array([[model.jnt_dofadr[j], model.jnt_dofadr[j + 1]]
                                     for j in first], dtype=int).reshape(-1, 2)
        self._fixed_xy = model.body_pos[bodies, :2].copy().reshape(n_obs, 2)
        self._fixed_xy[jointed] = 0.0
        geom_to_obstacle = np.full(model.ngeom, -1, dtype=int)
        geom_to_obstacle[self._obstacle_geoms] = np.arange(n_obs)
        self._geom_to_obstacle = geom_to_obstacle
        self.obstacle_radii = model.geom_size[self._obstacle_geoms, 0].copy()
        self.robot_radius = float(model.geom_size[self._robot_geom, 0])
        self._clear_offset = self.obstacle_radii + self.robot_radius
        self._robot_xpos = data.xpos[self._robot_body]
        state_qpos = 1  # mjSTATE_FULLPHYSICS: time, then qpos
        self._state_columns = np.array([0, state_qpos + joint_x, state_qpos + joint_y])
        self._origin_xy = model.body_pos[self._robot_body, :2].copy()
        self._qvel = data.qvel
        self._qpos = data.qpos
        self._qfrc = data.qfrc_applied
        self._velocity_dofs = (slice(self._dof_x, self._dof_x + 2)
                               if self._dof_y == self._dof_x + 1
                               else np.array([self._dof_x, self._dof_y]))
        self._command = data.ctrl[:2]
        self.rays_per_sector = model.nsensordata // N_SECTORS
        # MuJoCo clamps a rangefinder's reading to its cutoff: that reading means no hit.
        self.max_range = float(model.sensor_cutoff[0]) if model.nsensor else 0.0
        self._state_size = mujoco.mj_stateSize(self._mj_model, FULL_STATE)
        self._control_size = mujoco.mj_stateSize(self._mj_model, ROLLOUT_CONTROL)
        self._rollout: rollout.Rollout | None = None
        self._options = self._mj_model.opt
        self._warning_counts = self.data.warning.number
        self._flags = self._options.disableflags

    # ------------------------------------------------------------------ accessors

    def now(self) -> float:
        """Simulated time (s), read straight from MjData."""
        return float(self._mj_data.time)

    def clearance_offsets(self) -> np.ndarray:
        """(M,) robot radius + each obstacle's radius, as compiled into the model (m)."""
        return self._clear_offset

    def robot_position(self) -> np.ndarray:
        """The robot centre's (x, y) in the world (m)."""
        return self._robot_xpos[:2].copy()

    def state_columns(self) -> tuple[np.ndarray, np.ndarray]:
        """Where a ``mjSTATE_FULLPHYSICS`` state holds the time and the robot's x, y.

        The robot body hangs from the world on its two slide joints: its centre is the
        body's position plus the joints' coordinates, as MuJoCo's kinematics add them.

        Returns:
            ``(columns (3,), origin (2,))``: the time's and the joints' entries of the
            state, and the body's position.
        """
        return self._state_columns, self._origin_xy

    def robot_velocity(self) -> np.ndarray:
        """The robot's planar velocity (m/s)."""
        return self._qvel[self._velocity_dofs].copy()

    def obstacle_positions(self) -> np.ndarray:
        """(M, 2) obstacle centres as the bodies stand now (a new array)."""
        out = self._fixed_xy.copy()
        out[self._movers] = self._qpos[self._mover_qpos]
        return out

    def obstacle_velocities(self) -> np.ndarray:
        """(M, 2) obstacle velocities as MuJoCo holds them now (0 for the static ones)."""
        out = np.zeros_like(self._fixed_xy)
        out[self._movers] = self._qvel[self._mover_dofs]
        return out

    def obstacle_slots(self, which: np.ndarray) -> tuple[slice | np.ndarray,
                                                         slice | np.ndarray]:
        """Where moving obstacles ``which`` sit in qpos and qvel (x, y each).

        Args:
            which: (K,) indices of moving obstacles.

        Returns:
            ``(qpos entries, dof entries)`` for :meth:`place_obstacles` and
            :meth:`push_obstacles`, each a slice where they are one block (the usual
            case: the movers' joints follow one another), else an index array.
        """
        rows = np.searchsorted(self._movers, np.asarray(which, dtype=np.int64))

        def compact(entries: np.ndarray) -> slice | np.ndarray:
            flat = entries.reshape(-1)
            if not len(flat):
                return slice(0, 0)
            if np.array_equal(flat, np.arange(flat[0], flat[0] + len(flat))):
                return slice(int(flat[0]), int(flat[0]) + len(flat))
            return flat

        return compact(self._mover_qpos[rows]), compact(self._mover_dofs[rows])

    def place_obstacles(self, slots: tuple[slice | np.ndarray, slice | np.ndarray],
                        positions: np.ndarray, velocities: np.ndarray) -> None:
        """Set moving obstacles' centres and velocities (their joints' qpos and qvel).

        The task places the kinematic movers on their laws this way: the contact solver
        of the next step sees these velocities (a contact is damped on the relative
        velocity), and whatever the step does to them, the next call puts them back on
        their paths.

        Args:
            slots: :meth:`obstacle_slots` of the K obstacles.
            positions: (K, 2) their centres.
            velocities: (K, 2) their velocities (m/s).
        """
        qpos, dofs = slots
        self._qpos[qpos] = np.reshape(positions, -1)
        self._qvel[dofs] = np.reshape(velocities, -1)

    def push_obstacles(self, slots: tuple[slice | np.ndarray, slice | np.ndarray],
                       forces: np.ndarray) -> None:
        """Apply planar forces to moving obstacles for the next step (``qfrc_applied``).

        Args:
            slots: :meth:`obstacle_slots` of the P obstacles.
            forces: (P, 2) the forces (N).
        """
        self._qfrc[slots[1]] = np.reshape(forces, -1)

    def ray_ranges(self) -> np.ndarray:
        """(12, N) rangefinder readings: centre-to-surface distance, -1 for no hit.

        A ray reports no hit beyond the model's cutoff (``[sensing] max_range``).
        """
        return _cut_rays(self._mj_data.sensordata, self.rays_per_sector, self.max_range)

    def rays_and_nearest(self, limit: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ray_ranges` and, of them, the nearest hit per sector (one compiled call).

        Args:
            limit: detection distance from the robot centre, ``r_MR + SR``.

        Returns:
            ``(readings (12, N), nearest (12,))`` as :meth:`ray_ranges` and
            :meth:`sector_ranges` give them.
        """
        return _read_rays(self._mj_data.sensordata, self.rays_per_sector, self.max_range,
                          float(limit))

    def sector_ranges(self, limit: float) -> np.ndarray:
        """(12,) nearest rangefinder hit per sector closer than ``limit``, else ``inf``.

        Args:
            limit: detection distance from the robot centre, ``r_MR + SR``.
        """
        return self.rays_and_nearest(limit)[1]

    def constrained(self) -> bool:
        """Whether MuJoCo's last position stage found any constraint (``data.nefc``)."""
        return self._mj_data.nefc > 0

    def robot_obstacle_contacts(self) -> np.ndarray:
        """Indices of the obstacles MuJoCo reports in contact with the robot now."""
        data = self._mj_data
        ncon = data.ncon
        if ncon == 0:
            return _NO_CONTACT
        g1 = data.contact.geom1[:ncon]
        g2 = data.contact.geom2[:ncon]
        robot = self._robot_geom
        other = np.where(g1 == robot, g2, np.where(g2 == robot, g1, -1))
        other = other[other >= 0]
        hit = self._geom_to_obstacle[other]
        return np.unique(hit[hit >= 0])

    def robot_contact_depth(self) -> float:
        """Deepest penetration of the robot's contacts now (m; 0 without contact)."""
        data = self._mj_data
        ncon = data.ncon
        if ncon == 0:
            return 0.0
        g1 = data.contact.geom1[:ncon]
        g2 = data.contact.geom2[:ncon]
        mine = (g1 == self._robot_geom) | (g2 == self._robot_geom)
        return float(max(0.0, -data.contact.dist[:ncon][mine].min(initial=0.0)))

    def robot_contact_force(self) -> float:
        """Largest normal force (N) MuJoCo's solver gave the robot's contacts.

        Valid after ``mj_step2`` and before the next ``mj_step1``: the solver runs in
        ``mj_step2`` on the contacts ``mj_step1`` found, so right after ``mj_step1`` the
        new contacts have no force yet (their slots hold whatever was there before).

        Returns:
            The force, 0 without contact.
        """
        data = self._mj_data
        ncon = data.ncon
        if ncon == 0:
            return 0.0
        robot = self._robot_geom
        force = 0.0
        wrench = np.zeros(6)
        for i in range(ncon):
            c = data.contact[i]
            if robot not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(self._mj_model, data, i, wrench)
            force = max(force, abs(float(wrench[0])))
        return force

    def set_command(self, velocity: np.ndarray) -> None:
        """Set the velocity actuators' targets (vx, vy) in m/s."""
        self._command[:] = velocity

    # ------------------------------------------------------------------ stepping

    def steps_begin(self) -> None:
        """Before a control period's steps: MuJoCo's sensors off (``mjDSBL_SENSOR``).

        The rays are read once a period: :meth:`cast_rays` after the steps, once
        :meth:`steps_end` has put the model's flags back.
        """
        self._flags = flags = self._options.disableflags
        self._options.disableflags = flags | _NO_SENSORS

    def steps_end(self) -> None:
        """After a control period's steps: the model's flags as they were (idempotent)."""
        self._options.disableflags = self._flags

    def settle(self) -> None:
        """Recompute positions, contacts and sensors (if on) for the state (``mj_step1``)."""
        mujoco.mj_step1(self._mj_model, self._mj_data)

    def integrate(self) -> None:
        """The second half of a physics step (``mj_step2``): forces, solver, integration.

        With :meth:`settle` after it (the obstacles moved in between), one step as
        ``mj_step`` takes it; the contacts' forces can be read in between.
        """
        mujoco.mj_step2(self._mj_model, self._mj_data)

    def cast_rays(self) -> None:
        """Cast the rangefinders for the current positions (``mj_sensorPos``)."""
        mujoco.mj_sensorPos(self._mj_model, self._mj_data)

    def rollout_controls(self, n: int) -> np.ndarray:
        """Rows of what :meth:`roll_out` sets before each step: the velocity command.

        Args:
            n: steps.

        Returns:
            (n, nu) rows (their command columns are set by :meth:`roll_out`).
        """
        return np.zeros((n, self._control_size))

    def roll_out(self, controls: np.ndarray, states: np.ndarray) -> None:
        """The state now to ``states[0]``, then ``len(controls)`` steps by ``mujoco.rollout``.

        Each step is MuJoCo's own ``mj_step`` with the velocity command as set, the same
        step as :meth:`settle` then :meth:`integrate` take. MuJoCo's contact detection is
        off for these steps (``mjDSBL_CONTACT``): the caller keeps only the steps that
        start where MuJoCo finds no contact (the robot clear of every obstacle by more
        than the contact margin), for which the detection changes nothing. Nothing then
        couples the robot to the obstacles, which coast on their joints (the sensors are
        off too); the caller puts the kinematic movers back on their laws
        (:meth:`place_obstacles`) before anything reads them. The data is left at the
        last state, its position stage not yet run for it.

        Args:
            controls: (n, control size) C-contiguous rows of :meth:`rollout_controls`
                (their command columns are overwritten).
            states: (n + 1, state size) C-contiguous: the state now, then the state
                after each step (``mjSTATE_FULLPHYSICS``: time, qpos, qvel, ...).
        """
        model, data = self._mj_model, self._mj_data
        mujoco.mj_getState(model, data, states[0], FULL_STATE)
        if not len(controls):
            return
        if self._rollout is None:
            self._rollout = rollout.Rollout(nthread=0)
            self._one_model, self._one_data = [model], [data]
        controls[:, :model.nu] = data.ctrl
        options = self._options
        flags = options.disableflags
        options.disableflags = flags | _NO_CONTACTS
        try:  # (the Python wrapper's checks skipped: the arrays are made to fit)
            self._rollout.rollout(self._one_model, self._one_data, states[:1], controls[None],
                                  control_spec=ROLLOUT_CONTROL, skip_checks=True,
                                  nstep=len(controls), state=states[None, 1:], sensordata=None)
        finally:
            options.disableflags = flags

    def get_state(self, out: np.ndarray) -> np.ndarray:
        """The time, positions and velocities now (``mj_getState``, FULLPHYSICS).

        Args:
            out: (state size,) written.

        Returns:
            ``out``.
        """
        mujoco.mj_getState(self._mj_model, self._mj_data, out, FULL_STATE)
        return out

    def set_state(self, state: np.ndarray) -> None:
        """Set the time, positions and velocities (``mj_setState``, FULLPHYSICS).

        Args:
            state: (state size,) as :meth:`roll_out` returns them.
        """
        mujoco.mj_setState(self._mj_model, self._mj_data, state, FULL_STATE)

    def state_size(self) -> int:
        """Numbers in a ``mjSTATE_FULLPHYSICS`` state of this model."""
        return self._state_size

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps (the task's stepper, or plain ``mj_step``).

        dm_control's check of the state: a MuJoCo warning raised on the way becomes its
        ``PhysicsError`` (or a log line under ``suppress_physics_errors``).

        Args:
            nstep: number of physics steps.
        """
        counts = self._warning_counts
        before = counts.tobytes()
        if self.stepper is not None:
            self.stepper(self, nstep)
        else:
            mujoco.mj_step(self._mj_model, self._mj_data, nstep=nstep)
        if counts.tobytes() != before:
            # A warning was raised: dm_control's own check names it, raising or logging
            # as its suppress_physics_errors says (it sees the counters grow in it).
            after = counts.copy()
            counts[:] = np.frombuffer(before, dtype=counts.dtype)
            with self.check_invalid_state():
                counts[:] = after


def bare_step_rate(physics: NavigationPhysics, steps: int = 20000) -> float:
    """Steps per second of MuJoCo's own ``mj_step`` on a copy of this physics' state.

    The reference of the loop benchmark: the compiled model with its rangefinders,
    nothing of Python around it (no obstacle motion, no checks, no planner).

    Args:
        physics: a physics whose model is timed (its own state is left untouched).
        steps: steps timed.

    Returns:
        Steps per second.
    """
    model = physics.model.ptr
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, physics.data.ptr)
    mujoco.mj_step(model, data)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return steps / (time.perf_counter() - t0)
