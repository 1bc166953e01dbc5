"""The compiled method is the plain Python one: same seed, same choice; no JIT, same choice.

Every rule of the method is one function, compiled by numba and runnable as plain
Python with ``NUMBA_DISABLE_JIT=1`` (to step it in a debugger). Here a small problem's
choices (PSO-MFB, MFB alone, Local Search, Algorithm 2) are made in this process
(compiled) and in a subprocess without JIT, and must be the same; the same seed must
give the same choice, and a choice must use the documented number of draws.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from psomfb.bat import PlanningProblem
from psomfb.hybrid import mfb_only, pso_mfb
from psomfb.local_search import Obstacles, repair
from psomfb.oda import avoid
from psomfb.params import PlannerParams

ROOT = Path(__file__).resolve().parents[1]
SMALL = PlannerParams(iterations=2, particles=3, bats=4, mfb_iterations=3)


def small_problem():
    obstacles = Obstacles(np.array([[3.0, 3.2], [4.2, 2.4], [1.0, 3.5]]),
                          np.array([0.6, 0.5, 0.4]))
    return PlanningProblem.around(np.array([2.0, 2.0]), np.array([10.0, 10.0]), obstacles,
                                  np.array([0.0, 0.0, 11.0, 11.0]), 2.0)


def choices() -> dict:
    """A few choices of every kind, as plain lists (this function runs in both processes)."""
    out = {}
    for seed in range(3):
        for name, choose in (("pso", pso_mfb), ("mfb", mfb_only)):
            c = choose(small_problem(), SMALL, np.random.default_rng(seed))
            out[f"{name}{seed}"] = [c.point.tolist(), c.fitness, c.alpha, c.gamma,
                                    c.candidates.tolist()]
    p = small_problem()
    pts = np.random.default_rng(4).uniform(0.0, 4.0, (12, 2))
    fixed, ok = repair(p.current, pts, p.obstacles, 0.05, 0.6, 3, p.bounds)
    out["repair"] = [fixed.tolist(), ok.tolist()]
    vs = np.zeros(12, bool)
    vs[[0, 1, 6, 7]] = True
    a = avoid(np.array([3.0, 3.0]), np.array([10.0, 10.0]), vs, 0.7, 0.3, 0.3, 0.8,
              np.array([[3.71, 3.41], [2.34, 2.76]]), np.array([0.3, 0.3]), 0.05)
    out["oda"] = [a.chosen, a.target.tolist(), a.step, a.distances.tolist()]
    return out


def test_the_same_seed_gives_the_same_choice_and_seeds_differ():
    a, b = choices(), choices()
    assert a == b
    assert a["pso0"][0] != a["pso1"][0] and a["mfb0"][0] != a["mfb1"][0]


def test_a_choice_uses_the_documented_number_of_draws():
    # PSO-MFB: 2 N, then per iteration 2 P B + T (4 + 2) P B + 2 N (P = N particles);
    # MFB alone: 2 P B + T 6 P B (P = restarts).
    n, b, t, i = 3, 4, 3, 2
    for choose, count in ((pso_mfb, 2 * n + i * (2 * n * b + t * 6 * n * b + 2 * n)),
                          (mfb_only, 2 * b + t * 6 * b)):
        used, fresh = np.random.default_rng(5), np.random.default_rng(5)
        choose(small_problem(), SMALL, used)
        fresh.random(count)
        assert used.random() == fresh.random()


def test_without_jit_the_choices_are_the_compiled_ones():
    code = ("import json, sys; sys.path.insert(0, '.'); "
            "from tests.test_compiled import choices; print(json.dumps(choices()))")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=600, check=True)
    plain = json.loads(run.stdout.strip().splitlines()[-1])
    assert plain == json.loads(json.dumps(choices()))
