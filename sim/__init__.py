"""Everything that touches MuJoCo: scene building, physics, the task, episodes, recording.

Rendering is never needed; MUJOCO_GL defaults to "disable" so that importing dm_control
on a machine without a display neither warns nor tries to open one.
"""

import os

import psomfb.kernel_cache  # noqa: F401  (first: the kernel cache is set up before numba)

os.environ.setdefault("MUJOCO_GL", "disable")

import gymnasium  # noqa: E402

#: The Gymnasium id of the navigation environment (``sim.gym_env.NavigationEnv``).
GYM_ID = "psomfb/Navigation-v0"
if GYM_ID not in gymnasium.registry:
    gymnasium.register(id=GYM_ID, entry_point="sim.gym_env:NavigationEnv")
