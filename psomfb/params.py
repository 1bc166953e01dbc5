"""Planner parameters: the paper's Table 2 plus the choices the paper leaves open."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

#: The paper's planners: Algorithm 3 with PSO-MFB, and with MFB alone (Table 4). The
#: other names are the planners package's (``planners.registry``).
PAPER_PLANNERS = ("pso-mfb", "mfb")


@dataclass(frozen=True)
class PlannerParams:
    """Parameters of PSO-MFB (Table 2) and of the parts the paper leaves open.

    Every field can be set from a scenario's ``[planner]`` table under the same name.
    """

    algorithm: str = "pso-mfb"
    #: PSO iterations (Table 2: "No. of iteration" = 5).
    iterations: int = 5
    #: Number of PSO particles, each an (alpha, gamma) pair (Table 2: 5).
    particles: int = 5
    #: Bats in each MFB run (Table 2: 5).
    bats: int = 5
    #: Iterations of each MFB run; the paper's single "No. of iteration" (5) is used.
    mfb_iterations: int = 5
    #: PSO acceleration constants c1, c2 (eq. 11; Table 2: [2, 2]).
    c1: float = 2.0
    c2: float = 2.0
    #: Bat frequency range (eq. 13; Table 2: [0, 10]).
    f_min: float = 0.0
    f_max: float = 10.0
    #: Random-walk scale sigma (eq. 16; Table 2: 0.3).
    sigma: float = 0.3
    #: rho of beta_i = t exp(-rho r) (eq. 13; the paper: 0.01).
    rho: float = 0.01
    #: Initial loudness A_i(0) and pulse rate r_i(0) (eq. 17-18; not given, Yang's usual).
    loudness0: float = 1.0
    pulse_rate0: float = 0.5
    #: MFB's (alpha, gamma) for the ``mfb`` planner (MFB alone, Table 4; Yang's 0.9, 0.9).
    alpha: float = 0.9
    gamma: float = 0.9
    #: Objective weights, eq. 4-5 (w1 + w2 = 1; not given by the paper).
    w1: float = 0.8
    w2: float = 0.2
    #: eps of eq. 6.
    eps: float = 0.001
    #: ds of eq. 20-21: a point inside an inflated obstacle is pushed to r + ds (m).
    safety_distance: float = 0.05
    #: delta of eq. 25-26 (the paper: 0.6).
    delta: float = 0.6
    #: Extra margin (m) added to every inflated radius when testing segments and points.
    margin: float = 0.02
    #: Half-width (m) of the square around the current point the bats fly in.
    search_radius: float = 2.0
    #: Seconds between re-plans while a waypoint is followed (0: only when it is reached
    #: or its segment is blocked). Algorithm 3 runs Algorithm 1 on every pass of its
    #: loop; re-planning every half second keeps that closed loop at a bounded cost.
    replan_period: float = 0.5
    #: Local-search passes before an infeasible candidate is discarded.
    max_repairs: int = 3
    #: Clearance (m) a free gap must leave around the robot's body (0 = the paper's point).
    oda_margin: float = 0.05
    #: Seconds without progress before the robot's spot becomes a virtual obstacle
    #: (0: never, the paper's planner as is).
    escape_after: float = 2.0
    #: Radius (m) of those virtual obstacles.
    escape_radius: float = 0.8
    #: Optional wall-clock limit (s) on each call of an OMPL baseline (0: none, so runs
    #: repeat; > 0 makes them depend on the machine).
    budget: float = 0.0
    #: Iterations of each call of an OMPL baseline (its reproducible budget).
    ompl_iterations: int = 2000
    #: ODA also reacts to static obstacles (the paper's static results show it did not).
    oda_static: bool = False
    #: Ablations (not the paper's method; defaults leave it as published):
    #: keep the particles' first (alpha, gamma), skipping eq. 11-12;
    freeze_pso: bool = False
    #: cap eq. 14's velocity at this many search radii (0: no cap, the paper's rule);
    velocity_clamp: float = 0.0
    #: independent MFB runs per choice for ``mfb`` (1: the paper's MFB alone);
    restarts: int = 1
    #: candidates per choice for the ``random-ls`` ablation (uniform in the window + LS).
    samples: int = 750

    def __post_init__(self) -> None:
        """Reject values outside the ranges the method is defined on (NaN included)."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f"{f.name}: must be finite")
        positive_ints = ("iterations", "particles", "bats", "mfb_iterations", "max_repairs",
                         "ompl_iterations", "restarts", "samples")
        for name in positive_ints:
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: must be >= 1")
        if not self.algorithm:
            raise ValueError("algorithm: must name a planner")
        if not 0.0 < self.alpha < 1.0:
            raise ValueError("alpha: must be in (0, 1)")
        if self.gamma <= 0.0:
            raise ValueError("gamma: must be > 0")
        if self.w1 < 0 or self.w2 < 0 or abs(self.w1 + self.w2 - 1.0) > 1e-9:
            raise ValueError("w1, w2: must be >= 0 and sum to 1 (eq. 5)")
        if self.f_max < self.f_min:
            raise ValueError("f_max: must be >= f_min")
        for name in ("sigma", "eps", "safety_distance", "delta", "loudness0", "search_radius",
                     "escape_radius"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}: must be > 0")
        for name in ("margin", "rho", "c1", "c2", "replan_period", "oda_margin", "escape_after",
                     "budget", "velocity_clamp"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0")
        if not 0.0 <= self.pulse_rate0 <= 1.0:
            raise ValueError("pulse_rate0: must be in [0, 1]")

    @classmethod
    def field_types(cls) -> dict[str, type]:
        """Map each field name to its Python type (for validating scenario files).

        Returns:
            ``{name: type}`` for every field.
        """
        kinds = {"int": int, "float": float, "bool": bool, "str": str}
        return {f.name: kinds[str(f.type)] for f in fields(cls)}
