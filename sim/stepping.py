"""Compiled stepping: MuJoCo's step, the obstacles' placement and the monitor in one loop.

Between two control ticks the testbed takes ``n_sub_steps`` physics steps, and after
each it must move the mocap obstacles by their motion laws and check the step (the
continuous collision rule, progress toward the goal). In Python that bookkeeping costs
more than MuJoCo's step itself. :func:`advance` runs the common case of those steps in
one numba call: ``mj_step2``, the obstacles to their precomputed centres, ``mj_step1``,
then the clearances, the continuous minimum over the step and the goal distance. It
calls MuJoCo's C functions by address (the same ``libmujoco`` the Python bindings
loaded), so the compiled loop and the bindings share one model and one data.

The kernel handles the steps on which nothing happens but near misses: the robot
farther than the task's contact threshold from every obstacle, at the ends and over the
step, not at the goal, not stuck. Where the robot, as its joints put it before
``mj_step1``, is that far from every obstacle, MuJoCo's contact detection is switched
off for that call (``mjDSBL_CONTACT``, back on after it): it could find nothing there
(the threshold is MuJoCo's contact margin plus a centimetre), and the step is the same
to the bit. It notes near misses as the monitor does (an approach
opens when a clearance falls under the near-miss distance, and closes when it is back
over it). At the first step where anything else could happen it stops and leaves that
step to the task's Python monitor (the step is taken, not recorded), which decides
contacts, tunnelling, collisions and the outcome exactly as it does for every step when
this module is unavailable. (A MuJoCo error inside the kernel would not become a
Python exception as it does through the bindings; the steps it takes have no contacts
and the smallest memory needs of any.)
"""

from __future__ import annotations

import ctypes
import math
import os
from pathlib import Path

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

#: :func:`advance`'s slots of the monitor's scalar state (a float64 array, read and written);
#: ANY_CLOSE is 1 while an approach is open (a clearance under the near-miss distance).
T_PREV, LOW_PREV, MIN_CLEAR, SWEPT_MIN, BEST_DIST, BEST_TIME, HAS_PREV, ANY_CLOSE = range(8)
STATE_SIZE = 8


def _load_entry_points() -> tuple[int, int] | None:
    """Addresses of ``mj_step1`` and ``mj_step2`` in the library the bindings use.

    Returns:
        ``(mj_step1, mj_step2)`` or None where the library the bindings loaded is not
        found beside them (the task then monitors every step in Python).
    """
    here = Path(mujoco.__file__).resolve().parent
    found = sorted(here.glob("libmujoco.so*")) + sorted(here.glob("libmujoco*.dylib"))
    if not found:
        return None
    try:
        # Only the copy already loaded (RTLD_NOLOAD): a second copy would have its own
        # globals (error handlers, plugins), not the bindings'.
        lib = ctypes.CDLL(str(found[0]), mode=getattr(os, "RTLD_NOLOAD", 0) | ctypes.RTLD_LOCAL)
        return (ctypes.cast(lib.mj_step1, ctypes.c_void_p).value,
                ctypes.cast(lib.mj_step2, ctypes.c_void_p).value)
    except (OSError, AttributeError):
        return None


ENTRY_POINTS = _load_entry_points()


@intrinsic
def _call_mujoco(typingctx, function, model, data):  # noqa: ARG001 - numba's signature
    """Call ``void f(const mjModel*, mjData*)`` at the address ``function``."""
    signature = types.void(types.uint64, types.uint64, types.uint64)

    def codegen(context, builder, sig, args):  # noqa: ARG001
        kind = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
        builder.call(builder.inttoptr(args[0], kind.as_pointer()), [args[1], args[2]])
        return context.get_dummy_value()

    return signature, codegen


@numba.njit(cache=True)
def advance(step1: np.uint64, step2: np.uint64, model: np.uint64, data: np.uint64,
            n: int, time: float, timestep: float, placed: np.ndarray, row: int,
            obstacle_xy: np.ndarray, robot_xpos: np.ndarray, offset: np.ndarray,
            reach: np.ndarray, obstacle_step: float, threshold: float, tolerance: float,
            goal_x: float, goal_y: float, goal_tolerance: float, progress_eps: float,
            stuck_window: float, prev_p: np.ndarray, prev_c: np.ndarray,
            state: np.ndarray, times: np.ndarray, positions: np.ndarray,
            clearances: np.ndarray, near_miss: float, was_close: np.ndarray,
            near_times: np.ndarray, near_index: np.ndarray, near_clear: np.ndarray,
            qpos: np.ndarray, joint_x: int, joint_y: int, origin_x: float, origin_y: float,
            option_flags: np.ndarray, no_contact: int) -> tuple[int, bool, float, int]:
    """Take up to ``n`` physics steps; record those on which nothing but near misses happen.

    Each step: ``mj_step2`` (time advances by ``timestep``, as MuJoCo's own clock),
    the obstacles to ``placed[row + j]`` (when ``placed`` has rows), ``mj_step1``, then
    the step's check. A recorded step appends its time, robot centre and smallest
    clearance to ``times``, ``positions``, ``clearances`` and updates ``state``,
    ``prev_p`` and ``prev_c`` as the task's monitor would.

    Args:
        step1, step2, model, data: MuJoCo's ``mj_step1`` / ``mj_step2`` and the
            ``mjModel`` / ``mjData`` addresses.
        n: most steps to take.
        time: ``data.time`` now.
        timestep: the model's timestep.
        placed: (T, M, 2) obstacle centres of the coming steps (T = 0: leave them).
        row: the row of ``placed`` for the first step.
        obstacle_xy: (M, 2) view of the mocap obstacles' x, y.
        robot_xpos: view of the robot body's world position.
        offset: (M,) robot radius + obstacle radius.
        reach: (M,) the radii sum plus each obstacle's chord error (the swept rule).
        obstacle_step: farthest any obstacle moves in one step (m).
        threshold: a clearance at or under which the step is left to the monitor.
        tolerance: the monitor's ``CONTACT_TOLERANCE``: the continuous minimum is solved
            in closed form where its bound could fall under it or a new minimum.
        goal_x, goal_y, goal_tolerance: the goal and its tolerance.
        progress_eps, stuck_window: the task's stuck rule.
        prev_p, prev_c: (2,), (M, 2) the robot and the obstacles at the last record.
        state: (STATE_SIZE,) the monitor's scalars (see the module's slots).
        times, positions, clearances: (n,), (n, 2), (n,) the records written.
        near_miss: the near-miss distance (m).
        was_close: (M,) bool, each obstacle's approach is open.
        near_times, near_index, near_clear: (n * M,) the near misses written.
        qpos, joint_x, joint_y, origin_x, origin_y: MjData's qpos, the robot's slide
            joints' entries and its body's position: the robot centre before
            ``mj_step1`` computes it.
        option_flags: ``mjModel.opt.disableflags`` as a one-element view (empty:
            MuJoCo's contact detection is never switched off).
        no_contact: the ``mjDSBL_CONTACT`` bit.

    Returns:
        ``(steps taken, the last one left to the monitor, data.time now, near misses
        written)``.
    """
    m = offset.shape[0]
    clear = np.empty(m)
    near = 0
    flags = option_flags[0] if option_flags.shape[0] > 0 else 0
    for j in range(n):
        _call_mujoco(step2, model, data)
        time += timestep
        if placed.shape[0] > 0:
            obstacle_xy[:, :] = placed[row + j]
        # Where the robot stands (its joints, integrated) clearer than the threshold of
        # every obstacle, MuJoCo can find no contact: its detection is skipped.
        far = option_flags.shape[0] > 0
        if far:
            rx = origin_x + qpos[joint_x]
            ry = origin_y + qpos[joint_y]
            for i in range(m):
                dx = obstacle_xy[i, 0] - rx
                dy = obstacle_xy[i, 1] - ry
                if math.sqrt(dx * dx + dy * dy) - offset[i] <= threshold:
                    far = False
                    break
        if far:
            option_flags[0] = flags | no_contact
        _call_mujoco(step1, model, data)
        if far:
            option_flags[0] = flags
        px = robot_xpos[0]
        py = robot_xpos[1]
        lowest = math.inf
        for i in range(m):
            dx = obstacle_xy[i, 0] - px
            dy = obstacle_xy[i, 1] - py
            clear[i] = math.sqrt(dx * dx + dy * dy) - offset[i]
            if clear[i] < lowest:
                lowest = clear[i]
        if lowest <= threshold:
            return j + 1, True, time, near
        swept_low = lowest
        if m > 0 and state[HAS_PREV] > 0.0:
            moved = math.hypot(px - prev_p[0], py - prev_p[1]) + obstacle_step
            if 0.5 * (state[LOW_PREV] + lowest - moved) < min(state[SWEPT_MIN], tolerance):
                for i in range(m):
                    rx = prev_c[i, 0] - prev_p[0]
                    ry = prev_c[i, 1] - prev_p[1]
                    fx = (obstacle_xy[i, 0] - prev_c[i, 0]) - (px - prev_p[0])
                    fy = (obstacle_xy[i, 1] - prev_c[i, 1]) - (py - prev_p[1])
                    dd = fx * fx + fy * fy
                    s = 0.0
                    if dd > 0.0:
                        s = min(max(-(rx * fx + ry * fy) / dd, 0.0), 1.0)
                    cx = rx + s * fx
                    cy = ry + s * fy
                    gap = min(math.sqrt(cx * cx + cy * cy) - reach[i], clear[i])
                    if gap < swept_low:
                        swept_low = gap
                if swept_low <= threshold:
                    return j + 1, True, time, near
        dist = math.hypot(goal_x - px, goal_y - py)
        if dist <= goal_tolerance:
            return j + 1, True, time, near
        progress = dist < state[BEST_DIST] - progress_eps
        if not progress and time - state[BEST_TIME] > stuck_window:
            return j + 1, True, time, near
        # Nothing happened: record the step as the monitor would.
        times[j] = time
        positions[j, 0] = px
        positions[j, 1] = py
        clearances[j] = lowest
        if m > 0:
            prev_p[0] = px
            prev_p[1] = py
            prev_c[:, :] = obstacle_xy
            state[T_PREV] = time
            state[LOW_PREV] = lowest
            state[HAS_PREV] = 1.0
        if lowest < state[MIN_CLEAR]:
            state[MIN_CLEAR] = lowest
        if swept_low < state[SWEPT_MIN]:
            state[SWEPT_MIN] = swept_low
        if progress:
            state[BEST_DIST] = dist
            state[BEST_TIME] = time
        if lowest < near_miss or state[ANY_CLOSE] > 0.0:
            state[ANY_CLOSE] = 0.0
            for i in range(m):
                close = clear[i] < near_miss
                if close and not was_close[i] and clear[i] >= 0.0:
                    near_times[near] = time
                    near_index[near] = i
                    near_clear[near] = clear[i]
                    near += 1
                was_close[i] = close
                if close:
                    state[ANY_CLOSE] = 1.0
    return n, False, time, near
