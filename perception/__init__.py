"""What the robot makes of its rangefinder readings: clusters, circle fits, tracks.

Below the planners and above the paper's method; its per-tick work is compiled with
numba (and runs as plain Python under ``NUMBA_DISABLE_JIT=1``). Nothing here reads the
simulator's state.
"""

import psomfb.kernel_cache  # noqa: F401  (first: the kernel cache is set up before numba)
