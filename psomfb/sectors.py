"""The robot's sensor layout: the paper's twelve sectors and the rays that sample them.

Eq. 27-29 divide the robot's surroundings into twelve 30-degree sectors, fixed in the
world frame (the robot never turns, Assumption 4): sector ``S_i = [30 (i - 1), 30 i)``
degrees, i = 1..12; arrays are 0-based, so index k holds ``S_{k+1}``. The testbed's
rangefinders sample each sector with N rays at evenly spaced bearings. This module is
the one definition of that layout: the MuJoCo scene builder places its ray sites by it,
the paper's geometric sensors use its sectors, and the belief map reads rays by it.
"""

from __future__ import annotations

import numpy as np

#: Number of sectors (eq. 27-29).
N_SECTORS = 12
#: Width of a sector (rad): 30 degrees.
SECTOR_WIDTH = 2.0 * np.pi / N_SECTORS


def ray_bearings(rays_per_sector: int) -> np.ndarray:
    """Bearings of the rays, sector by sector: ``30 k + 30 (j + 1/2) / N`` degrees.

    Args:
        rays_per_sector: N.

    Returns:
        (12, N) bearings in radians, in the order of the rangefinder readings.
    """
    k = np.arange(N_SECTORS)[:, None]
    j = np.arange(rays_per_sector)[None, :]
    return k * SECTOR_WIDTH + (j + 0.5) * SECTOR_WIDTH / rays_per_sector
