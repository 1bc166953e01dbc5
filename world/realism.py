"""How real the robot, its sensors and its contacts are: the profiles and their keys.

``profile = "ideal"`` (the default) is the testbed as the paper imagines it, bar the
robot's own dynamics: a stiff velocity servo, perfect instant rays, the episode ending
at the first contact. ``profile = "realistic"`` is a small indoor base with a velocity
smoother, sonar/lidar-grade ranging, 20 Hz compute and an AMCL-grade position estimate
(a few centimetres of error, correlated over seconds). Any key a scenario sets
explicitly overrides its profile's value.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

PROFILES = ("ideal", "realistic")
CONTACT_RULES = ("end", "continue")


@dataclass(frozen=True)
class Realism:
    """The realism keys of a scenario, resolved.

    Attributes:
        mass: the robot's mass (kg), ``[dynamics] mass``.
        max_accel: per-axis acceleration limit (m/s^2): each actuator's force limit is
            ``mass * max_accel``, ``[dynamics] max_accel``.
        lag: time constant (s) of the velocity actuators, ``[dynamics] lag``.
        noise_std: Gaussian noise (m) on each ray's reading, ``[sensing] noise_std``.
        dropout: probability that a ray reports no hit on a tick, ``[sensing] dropout``.
        sensing_latency: the planner gets the readings taken this long ago (s),
            ``[sensing] latency``.
        planner_latency: a command decided at t acts from t + this (s),
            ``[planner] latency``.
        on_contact: ``"end"`` (the episode ends at the first contact) or ``"continue"``
            (the contact plays out in MuJoCo), ``[sim] on_contact``.
        pose_noise: standard deviation (m) of the error of the robot's position estimate
            on each axis, an Ornstein-Uhlenbeck process (the planner receives the
            estimate; the rays are cast from the truth), ``[sensing] pose_noise``.
        pose_noise_time: that error's correlation time (s), ``[sensing] pose_noise_time``.
    """

    mass: float = 5.0
    max_accel: float = 8.0
    lag: float = 0.05
    noise_std: float = 0.0
    dropout: float = 0.0
    sensing_latency: float = 0.0
    planner_latency: float = 0.0
    on_contact: str = "end"
    pose_noise: float = 0.0
    pose_noise_time: float = 2.0


#: Each profile's values; keys a scenario sets explicitly override them.
PRESETS: dict[str, Realism] = {
    "ideal": Realism(),
    "realistic": Realism(max_accel=1.0, lag=0.1, noise_std=0.01, dropout=0.01,
                         sensing_latency=0.05, planner_latency=0.05, pose_noise=0.02,
                         pose_noise_time=2.0),
}


def resolve(profile: str, explicit: dict[str, Any]) -> Realism:
    """A profile's values with the explicitly set keys on top.

    Args:
        profile: one of :data:`PROFILES`.
        explicit: ``{field: value}`` the scenario set.

    Returns:
        The resolved realism.
    """
    return replace(PRESETS[profile], **explicit)
