"""Everything that touches MuJoCo: scene building, physics, the task, episodes, recording.

Rendering is never needed; MUJOCO_GL defaults to "disable" so that importing dm_control
on a machine without a display neither warns nor tries to open one.
"""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
