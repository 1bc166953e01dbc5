"""A dm_control Physics for the testbed, with named accessors and per-step hooks."""

from __future__ import annotations

import ctypes
import logging
import math
import time
from collections.abc import Callable

import mujoco
import numba
import numpy as np
from dm_control.mujoco import Physics, index, wrapper
from dm_control.mujoco.engine import NamedIndexStructs
from dm_control.rl.control import PhysicsError

from psomfb.sectors import N_SECTORS

_NO_CONTACT = np.zeros(0, dtype=int)
_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
#: Bytes at the start of ``mjModel`` searched for ``opt.disableflags`` (the sizes, then
#: ``mjOption``, come first; the struct is several times longer).
_OPTION_SEARCH_BYTES = 2048


def option_flags_view(model: mujoco.MjModel) -> np.ndarray | None:
    """A one-element int32 array that is ``model.opt.disableflags`` in the model's memory.

    The bindings give the field only as a property; compiled code that switches a
    flag for one call needs its address. It is found by toggling the field through the
    property and seeing which word of the struct follows, twice with different bits.

    Args:
        model: the compiled model (the view lives as long as it does).

    Returns:
        The view, or None if the field was not found exactly once.
    """
    words = np.ctypeslib.as_array(
        (ctypes.c_int32 * (_OPTION_SEARCH_BYTES // 4)).from_address(model._address))
    flags = model.opt.disableflags
    found = None
    try:
        for bit in (int(mujoco.mjtDisableBit.mjDSBL_WARMSTART),
                    int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)):
            before = words.copy()
            model.opt.disableflags = flags ^ bit
            changed = np.flatnonzero(words != before)
            model.opt.disableflags = flags
            if (len(changed) != 1 or (found is not None and changed[0] != found)
                    or before[changed[0]] != flags or words[changed[0]] != flags):
                return None
            found = int(changed[0])
    finally:
        model.opt.disableflags = flags
    return words[found:found + 1]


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


@numba.njit(cache=True)
def _surface_gaps(centres: np.ndarray, robot: np.ndarray, offset: np.ndarray,
                  out: np.ndarray) -> float:
    """Fill ``out`` with centre distances minus ``offset``; return the smallest (inf if none).

    Compiled: it runs after every physics step, where NumPy's per-call cost would exceed
    the arithmetic many times over.
    """
    lowest = math.inf
    for i in range(centres.shape[0]):
        dx = centres[i, 0] - robot[0]
        dy = centres[i, 1] - robot[1]
        out[i] = math.sqrt(dx * dx + dy * dy) - offset[i]
        if out[i] < lowest:
            lowest = out[i]
    return lowest


class NavigationPhysics(Physics):
    """Physics of one scene: a disc robot among mocap cylinders, read as named quantities.

    ``step(n)`` advances n physics steps; after every single step it calls
    ``substep_after(self)`` (the task sets it) with the state consistent: positions and
    contacts belong to ``data.time``, and the obstacles stand where the ``substep_before``
    callback put them for that time. The rangefinders are cast once, after the last step.
    """

    substep_before: Callable[[NavigationPhysics, float], None] | None = None
    substep_after: Callable[[NavigationPhysics], None] | None = None
    #: Takes up to n steps at once where nothing happens (``sim.stepping``); returns the
    #: steps taken and whether the last is left to ``substep_after`` (0 steps: take one
    #: step the plain way).
    substep_batch: Callable[[NavigationPhysics, int], tuple[int, bool]] | None = None
    #: Set by ``substep_after`` to stop the current ``step`` early (goal or collision).
    halt: bool = False

    def _cache_ids(self) -> None:
        model = self.model
        self._robot_body = model.name2id("robot", "body")
        self._robot_geom = model.name2id("body", "geom")
        self._joint_x = model.jnt_qposadr[model.name2id("slide_x", "joint")]
        self._joint_y = model.jnt_qposadr[model.name2id("slide_y", "joint")]
        self._dof_x = model.jnt_dofadr[model.name2id("slide_x", "joint")]
        self._dof_y = model.jnt_dofadr[model.name2id("slide_y", "joint")]
        n_obs = sum(1 for i in range(model.nbody) if model.id2name(i, "body").startswith(
            "obstacle_"))
        self._obstacle_geoms = np.array(
            [model.name2id(f"obstacle_{i}", "geom") for i in range(n_obs)], dtype=int)
        self._obstacle_mocap = np.array(
            [model.body_mocapid[model.name2id(f"obstacle_{i}", "body")] for i in range(n_obs)],
            dtype=int)
        geom_to_obstacle = np.full(model.ngeom, -1, dtype=int)
        geom_to_obstacle[self._obstacle_geoms] = np.arange(n_obs)
        self._geom_to_obstacle = geom_to_obstacle
        self.obstacle_radii = model.geom_size[self._obstacle_geoms, 0].copy()
        self.robot_radius = float(model.geom_size[self._robot_geom, 0])
        self._clear_offset = self.obstacle_radii + self.robot_radius
        # Views onto MjData's buffers (they live as long as the data): cheap access on
        # every physics step, bypassing the wrapper's attribute lookups.
        raw = self.data.ptr
        self._raw = raw
        self._addresses = (np.uint64(model.ptr._address), np.uint64(raw._address))
        self._model_ptr = model.ptr
        self._opt = model.ptr.opt  # MjOption, a view into the model
        flags = option_flags_view(model.ptr)
        origin = model.body_pos[self._robot_body]
        self._stepping_robot = (raw.qpos, int(self._joint_x), int(self._joint_y),
                                float(origin[0]), float(origin[1]),
                                np.zeros(0, np.int32) if flags is None else flags)
        self._warned = self._warnings.tobytes()
        self._mocap_pos = raw.mocap_pos
        self._robot_xpos = raw.xpos[self._robot_body]
        self._qvel = raw.qvel
        # x and y are one slice of qvel when their dofs are neighbours (the robot's own)
        self._velocity_dofs = (slice(self._dof_x, self._dof_x + 2)
                               if self._dof_y == self._dof_x + 1
                               else np.array([self._dof_x, self._dof_y]))
        self._command = raw.ctrl[:2]
        m = len(self._obstacle_mocap)
        if np.array_equal(self._obstacle_mocap, np.arange(m)):
            self._obstacle_xy = raw.mocap_pos[:m, :2]  # a view: no copy per step
        else:
            self._obstacle_xy = None
        self.rays_per_sector = model.nsensordata // N_SECTORS
        # MuJoCo clamps a rangefinder's reading to its cutoff: that reading means no hit.
        self.max_range = float(model.sensor_cutoff[0]) if model.nsensor else 0.0

    def _reload_from_data(self, data: object) -> None:
        # dm_control builds (and rebuilds) the model and data here: the name lookups and
        # buffer views are taken once for them, not on every access. This is dm_control's
        # own reload (the warning buffers, the rendering contexts freed, the kinematics
        # updated) but for the named indexers: building them takes longer than
        # compiling the scene, and an episode never uses them, so ``named`` builds
        # them on first use.
        if not isinstance(data, wrapper.MjData):
            raise TypeError(f"expected wrapper.MjData, got {type(data)}")
        self._data = data
        self._warnings = data.warning.number
        self._warnings_before = np.empty_like(self._warnings)
        self._new_warnings = np.empty(len(self._warnings), dtype=bool)
        with self._contexts_lock:
            if self._contexts:
                self._free_rendering_contexts()
        try:
            self.after_reset()
        except PhysicsError as e:
            logging.warning(e)
        self._named = None
        self._cache_ids()

    @property
    def named(self) -> NamedIndexStructs:
        """dm_control's named views of the model and data (``physics.named.data.qpos``).

        Returns:
            ``(model, data)`` indexers, built on the first call after a (re)load.
        """
        if self._named is None:
            axes = index.make_axis_indexers(self.model)
            self._named = NamedIndexStructs(
                model=index.struct_indexer(self.model, "mjmodel", axes),
                data=index.struct_indexer(self.data, "mjdata", axes))
        return self._named

    # ------------------------------------------------------------------ accessors

    def now(self) -> float:
        """Simulated time (s), read straight from MjData."""
        return float(self._raw.time)

    def obstacle_xy_view(self) -> np.ndarray | None:
        """(M, 2) view of the mocap obstacles' x, y in MjData (None if not one block)."""
        return self._obstacle_xy

    def clearance_offsets(self) -> np.ndarray:
        """(M,) robot radius + each obstacle's radius, as compiled into the model (m)."""
        return self._clear_offset

    def robot_xpos_view(self) -> np.ndarray:
        """(3,) view of the robot body's world position in MjData."""
        return self._robot_xpos

    def robot_position(self) -> np.ndarray:
        """The robot centre's (x, y) in the world (m)."""
        return self._robot_xpos[:2].copy()

    def robot_velocity(self) -> np.ndarray:
        """The robot's planar velocity (m/s)."""
        return self._qvel[self._velocity_dofs].copy()

    def obstacle_positions(self) -> np.ndarray:
        """(M, 2) obstacle centres as the mocap bodies stand now (a copy)."""
        if self._obstacle_xy is not None:
            return self._obstacle_xy.copy()
        return self._mocap_pos[self._obstacle_mocap, :2]

    def set_obstacle_positions(self, positions: np.ndarray) -> None:
        """Move the mocap obstacles to (M, 2) centres (kinematically, no dynamics)."""
        if self._obstacle_xy is not None:
            self._obstacle_xy[:] = positions
        elif len(self._obstacle_mocap):
            self._mocap_pos[self._obstacle_mocap, :2] = positions

    def ray_ranges(self) -> np.ndarray:
        """(12, N) rangefinder readings: centre-to-surface distance, -1 for no hit.

        A ray reports no hit beyond the model's cutoff (``[sensing] max_range``).
        """
        return _cut_rays(self._raw.sensordata, self.rays_per_sector, self.max_range)

    def rays_and_nearest(self, limit: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`ray_ranges` and, of them, the nearest hit per sector (one compiled call).

        Args:
            limit: detection distance from the robot centre, ``r_MR + SR``.

        Returns:
            ``(readings (12, N), nearest (12,))`` as :meth:`ray_ranges` and
            :meth:`sector_ranges` give them.
        """
        return _read_rays(self._raw.sensordata, self.rays_per_sector, self.max_range,
                          float(limit))

    def sector_ranges(self, limit: float) -> np.ndarray:
        """(12,) nearest rangefinder hit per sector closer than ``limit``, else ``inf``.

        Args:
            limit: detection distance from the robot centre, ``r_MR + SR``.
        """
        return self.rays_and_nearest(limit)[1]

    def robot_obstacle_contacts(self) -> np.ndarray:
        """Indices of the obstacles MuJoCo reports in contact with the robot now."""
        ncon = self._raw.ncon
        if ncon == 0:
            return _NO_CONTACT
        g1 = self._raw.contact.geom1[:ncon]
        g2 = self._raw.contact.geom2[:ncon]
        robot = self._robot_geom
        other = np.where(g1 == robot, g2, np.where(g2 == robot, g1, -1))
        other = other[other >= 0]
        hit = self._geom_to_obstacle[other]
        return np.unique(hit[hit >= 0])

    def robot_contact_depth(self) -> float:
        """Deepest penetration of the robot's contacts now (m; 0 without contact)."""
        ncon = self._raw.ncon
        if ncon == 0:
            return 0.0
        g1 = self._raw.contact.geom1[:ncon]
        g2 = self._raw.contact.geom2[:ncon]
        mine = (g1 == self._robot_geom) | (g2 == self._robot_geom)
        return float(max(0.0, -self._raw.contact.dist[:ncon][mine].min(initial=0.0)))

    def robot_contact_force(self) -> float:
        """Largest normal force (N) MuJoCo's solver gave the robot's contacts.

        Valid after ``mj_step2`` and before the next ``mj_step1``: the solver runs in
        ``mj_step2`` on the contacts ``mj_step1`` found, so right after ``mj_step1`` the
        new contacts have no force yet (their slots hold whatever was there before).

        Returns:
            The force, 0 without contact.
        """
        ncon = self._raw.ncon
        if ncon == 0:
            return 0.0
        robot = self._robot_geom
        force = 0.0
        wrench = np.zeros(6)
        for i in range(ncon):
            c = self._raw.contact[i]
            if robot not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(self.model.ptr, self._raw, i, wrench)
            force = max(force, abs(float(wrench[0])))
        return force

    def clearances(self) -> np.ndarray:
        """(M,) surface-to-surface distances from the robot to each obstacle (m)."""
        return self.clearances_and_lowest()[0]

    def clearances_and_lowest(self) -> tuple[np.ndarray, float]:
        """The clearances of :meth:`clearances` and the smallest of them.

        Returns:
            ``(clearances (M,), smallest)``; the smallest is ``inf`` without obstacles.
        """
        xy = self._obstacle_xy
        if xy is None:
            xy = self._mocap_pos[self._obstacle_mocap, :2]
        out = np.empty(len(self._clear_offset))
        return out, _surface_gaps(xy, self._robot_xpos, self._clear_offset, out)

    def set_command(self, velocity: np.ndarray) -> None:
        """Set the velocity actuators' targets (vx, vy) in m/s."""
        self._command[:] = velocity

    # ------------------------------------------------------------------ stepping

    def settle(self) -> None:
        """Recompute positions, contacts and sensors for the current state and time."""
        if self.substep_before is not None:
            self.substep_before(self, float(self.data.time))
        mujoco.mj_step1(self.model.ptr, self.data.ptr)

    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps, keeping the state consistent after each.

        Each step integrates (``mj_step2``), moves the obstacles to where they are at the
        new time, then recomputes positions and contacts (``mj_step1``) and calls
        ``substep_after``. Where ``substep_batch`` is set, runs of steps on which nothing
        happens are taken by it in one compiled call instead, with the same effect. The
        rangefinders are cast once, for the state after the last step, since they are
        read once per call; a step halted early leaves them stale.

        Args:
            nstep: number of physics steps.
        """
        model, data = self._model_ptr, self._raw
        before, after, batch = self.substep_before, self.substep_after, self.substep_batch
        opt = self._opt
        flags = opt.disableflags
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        # dm_control's check_invalid_state, without its context manager: within a step
        # MuJoCo's warning counters only grow, so their bytes stay the same unless a
        # warning was raised (check_warnings then names it).
        self._warned = self._warnings.tobytes()
        i = 0
        try:
            # Rangefinders are read once per control period: the steps cast no rays,
            # and the rays are cast once for the state the last step left.
            opt.disableflags = flags | _NO_SENSORS
            while i < nstep:
                taken, pending = (0, False) if batch is None else batch(self, nstep - i)
                if taken:
                    i += taken
                    if pending and after is not None:
                        after(self)
                else:
                    step2(model, data)
                    if before is not None:
                        before(self, data.time)
                    step1(model, data)
                    if after is not None:
                        after(self)
                    i += 1
                if self.halt:
                    break
        finally:
            opt.disableflags = flags
        if i == nstep:
            mujoco.mj_sensorPos(model, data)
        self.check_warnings()

    def check_warnings(self) -> None:
        """Raise (or log) dm_control's ``PhysicsError`` naming the warnings of this ``step``.

        Nothing when MuJoCo raised no warning since the current (or last) ``step`` began.
        """
        counts = self._warnings
        if counts.tobytes() == self._warned:
            return
        new = counts > np.frombuffer(self._warned, dtype=counts.dtype)
        if not np.count_nonzero(new):  # changed, none grew: a reset cleared them
            return
        names = ", ".join(np.compress(new, list(mujoco.mjtWarning.__members__)))
        message = f"Physics state is invalid. Warning(s) raised: {names}"
        if getattr(self, "_warnings_cause_exception", True):
            raise PhysicsError(message)
        logging.warning(message)

    def stepping_robot(self) -> tuple[np.ndarray, int, int, float, float, np.ndarray]:
        """What compiled steps need to place the robot before MuJoCo does, and the flags.

        Returns:
            ``(qpos view, the x and y slide joints' qpos entries, the robot body's x and
            y, opt.disableflags as a one-element view or empty)``.
        """
        return self._stepping_robot

    def stepping_addresses(self) -> tuple[int, int]:
        """The ``mjModel`` and ``mjData`` addresses, for compiled code calling MuJoCo.

        Returns:
            ``(model, data)`` as unsigned 64-bit integers.
        """
        return self._addresses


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
