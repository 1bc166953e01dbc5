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
#: The ids whose every reset draws a new world (``sim.gym_env``): cylinders, a crowd.
GYM_RANDOM_ID = "psomfb/Navigation-Random-v0"
GYM_CROWD_ID = "psomfb/Navigation-Crowd-v0"
for _id, _entry in ((GYM_ID, "NavigationEnv"), (GYM_RANDOM_ID, "RandomNavigationEnv"),
                    (GYM_CROWD_ID, "CrowdNavigationEnv")):
    if _id not in gymnasium.registry:
        gymnasium.register(id=_id, entry_point=f"sim.gym_env:{_entry}")
