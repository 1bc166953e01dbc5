"""Difficulty-ranked suites: seeded worlds in easy, medium and hard bins (issue 40).

Three families of random worlds, each ranked by the one difficulty its generator
varies most, each cut into three bins of :data:`WORLDS_PER_BIN` worlds:

- ``ranked-static``: static worlds of 4 to 14 obstacles (radius 0.3-1.0 m, the count
  drawn from the seed), ranked by BARN's ``closest_obstacle``
  (:func:`bench.difficulty.difficulty`): the mean distance from the optimal path to the
  nearest obstacle or edge. Smaller is harder (the way runs nearer the obstacles).
- ``ranked-dynamic``: the stress suite's family (4-10 obstacles, 50-100 % of them
  moving at 0.05-0.3 m/s, 60 s; :func:`bench.worlds.stress_world`), ranked by
  ``crossing_density`` (:func:`bench.world_facts.crossings`; :func:`crossing_density`):
  how often the movers come onto the static optimal path, per metre of it. Larger is
  harder.
- ``ranked-crowd``: CrowdNav's circle or square crossing (:func:`world.generators.crowd_world`)
  with 5 to 20 pedestrians, ranked by the head count (``pedestrians``), the one
  difficulty the crowd generator controls. The clairvoyant bound and the crossing
  density do not apply to people who react to the robot (their future is no function of
  time), and the static metrics see only where they stand at t = 0.

The suites are a generator and a fixed seed list, never hand-picked files. A family's
candidates are the seeds of its own block (:data:`RANKED_OFFSETS`: 7000, 8000 and 9000
on; no other suite draws a world from 7000-9999), its world family drawn from the seed
(:func:`candidate_world`). A candidate whose static obstacles leave no path, or that
the clairvoyant planner finds no way through (``solvable`` False; not asked where
there are pedestrians), is skipped: the ranked suites measure planners on worlds that
can be done. A bin's worlds are the first :data:`WORLDS_PER_BIN` candidates, in seed
order, whose metric falls in the bin (:data:`THRESHOLDS`); :data:`RANKED_SEEDS` ships
those seeds, and :func:`regenerate` (``python -m bench.ranked``) computes them again.
The thresholds are fixed constants, chosen once from the family's first
:data:`THRESHOLD_CANDIDATES` (60) candidates by :func:`choose_thresholds`: the
metric's tertiles, each moved into the nearest gap between values (no tie or cluster
straddles a threshold) and rounded to 0.01. ``closest_obstacle``: tertiles 0.793 and
1.011 m, thresholds 0.79 and 1.01 m (easy above 1.01, hard at most 0.79). Crossing
densities are a whole count over a path of 11.3 m or a little more, so they cluster at
k / L; their tertiles 0.177 and 0.265 lie inside the clusters of 2 and 3 crossings,
and the thresholds are 0.22 and 0.31 per m (easy: at most two crossings of the
diagonal, medium three, hard four or more). Head counts: tertiles 10 and 15.3,
thresholds 9.5 and 15.5 (easy 5-9 pedestrians, medium 10-15, hard 16-20). No
candidate of the shipped prefixes was skipped; recomputing the lists takes about 20 s
(the clairvoyant planner on each world a bin takes, about 0.5 s a dynamic world).
A ranked suite's world k (0-23) is the ``k % 8``-th world of bin ``BINS[k // 8]``
(easy, medium, hard), named ``<suite>-<bin>-<k % 8>``, e.g. ``ranked-dynamic-hard-3``
(:func:`ranked_world`).

The metrics are :func:`bench.world_facts.world_facts`'s fields, computed here as there
(the crossings and the clairvoyant's view of the world written out again, since
:mod:`bench.world_facts` imports :mod:`bench.suites`, which may import this module;
``tests/test_ranked.py`` holds the two to the same numbers).
"""

from __future__ import annotations

import argparse
import functools
import math
import time
from typing import Any

import numpy as np

from bench.difficulty import difficulty
from bench.world_facts import CLEARANCE, crossing_density
from bench.world_facts import solvable as world_solvable
from world.generators import (
    CROWD_GENERATORS,
    CrowdSpec,
    WorldSpec,
    crowd_world,
    random_world,
    world_scenario,
)

#: The ranked suites (families), in order.
FAMILIES = ("ranked-static", "ranked-dynamic", "ranked-crowd")
#: The bins, easiest first.
BINS = ("easy", "medium", "hard")
#: Worlds in each bin of each family.
WORLDS_PER_BIN = 8
#: Worlds in a ranked suite.
RANKED_WORLDS = WORLDS_PER_BIN * len(BINS)
#: A family's candidate seeds: ``RANKED_OFFSETS[family] + i`` for i in 0 .. 999.
RANKED_OFFSETS = {"ranked-static": 7000, "ranked-dynamic": 8000, "ranked-crowd": 9000}
#: Candidates per family (the size of its seed block).
CANDIDATES = 1000
#: The metric (a :data:`bench.world_facts.FACT_FIELDS` name) each family is ranked by.
METRICS = {"ranked-static": "closest_obstacle", "ranked-dynamic": "crossing_density",
           "ranked-crowd": "pedestrians"}
#: Whether a larger metric makes a harder world.
HARDER_WHEN_LARGER = {"ranked-static": False, "ranked-dynamic": True, "ranked-crowd": True}
#: The thresholds were taken over this many first candidates of each family.
THRESHOLD_CANDIDATES = 60
#: Sorted metric values further apart than this (strictly) have a gap between them where
#: a threshold may go (:func:`choose_thresholds`): any two distinct distances; crossing
#: densities of different counts (k / L, L 11.3-14 m); head counts.
CLUSTER_GAP = {"ranked-static": 0.0, "ranked-dynamic": 0.05, "ranked-crowd": 0.5}
#: ``(low, high)`` per family, ascending. Larger is harder: easy ``< low``, medium
#: ``[low, high)``, hard ``>= high``. Smaller is harder: easy ``> high``, medium
#: ``(low, high]``, hard ``<= low``.
THRESHOLDS: dict[str, tuple[float, float]] = {
    "ranked-static": (0.79, 1.01),
    "ranked-dynamic": (0.22, 0.31),
    "ranked-crowd": (9.5, 15.5),
}
#: Tags the families' own streams (the family of a candidate, not its world).
RANKED_STREAM = 0x4A_4B_40

#: family -> bin -> the seeds of its worlds: the first :data:`WORLDS_PER_BIN` solvable
#: candidates, in seed order, whose metric falls in the bin (:func:`regenerate`).
RANKED_SEEDS: dict[str, dict[str, tuple[int, ...]]] = {
    "ranked-static": {  # closest_obstacle (m)
        "easy": (7003, 7004, 7005, 7012, 7013, 7014, 7017, 7021),  # 1.051 to 1.453
        "medium": (7001, 7002, 7007, 7010, 7015, 7016, 7020, 7023),  # 0.8155 to 1.005
        "hard": (7000, 7006, 7008, 7009, 7011, 7018, 7019, 7026),  # 0.5772 to 0.755
    },
    "ranked-dynamic": {  # crossing_density (1/m)
        "easy": (8002, 8004, 8007, 8014, 8018, 8019, 8020, 8023),  # 0 to 0.1768
        "medium": (8001, 8003, 8006, 8009, 8012, 8013, 8016, 8017),  # 0.2616 to 0.2652
        "hard": (8000, 8005, 8008, 8010, 8011, 8015, 8022, 8032),  # 0.3473 to 0.5303
    },
    "ranked-crowd": {  # pedestrians
        "easy": (9001, 9004, 9005, 9009, 9010, 9013, 9024, 9025),  # 5 to 9
        "medium": (9000, 9003, 9007, 9008, 9011, 9016, 9017, 9018),  # 10 to 14
        "hard": (9002, 9006, 9012, 9014, 9015, 9020, 9022, 9023),  # 16 to 19
    },
}


def _check_family(family: str) -> None:
    if family not in FAMILIES:
        raise ValueError(f"unknown ranked suite {family!r} (choose from {', '.join(FAMILIES)})")


def candidate_spec(family: str, seed: int) -> WorldSpec | CrowdSpec:
    """The world family of a candidate seed, drawn from the seed's own stream.

    ``ranked-static``: ``WorldSpec(obstacles=n)``, n uniform in 4..14 (radius 0.3-1.0 m).
    ``ranked-dynamic``: as :func:`bench.worlds.stress_world`: 4-10 obstacles, a fraction
    uniform in [0.5, 1) of them moving at 0.05-0.3 m/s, 60 s. ``ranked-crowd``: a
    generator of :data:`world.generators.CROWD_GENERATORS` and 5-20 pedestrians, uniform.

    Args:
        family: a ranked suite (:data:`FAMILIES`).
        seed: the candidate's seed.

    Returns:
        The :class:`~world.generators.WorldSpec` (or :class:`~world.generators.CrowdSpec`).

    Raises:
        ValueError: an unknown family.
    """
    _check_family(family)
    rng = np.random.default_rng(np.random.SeedSequence([RANKED_STREAM, seed]))
    if family == "ranked-static":
        return WorldSpec(obstacles=int(rng.integers(4, 15)))
    if family == "ranked-dynamic":
        return WorldSpec(obstacles=int(rng.integers(4, 11)),
                         dynamic=float(rng.uniform(0.5, 1.0)), speed=(0.05, 0.3),
                         time_limit=60.0)
    return CrowdSpec(CROWD_GENERATORS[int(rng.integers(len(CROWD_GENERATORS)))],
                     int(rng.integers(5, 21)))


def candidate_world(family: str, seed: int, name: str | None = None) -> dict[str, Any]:
    """A family's candidate world of a seed, as a scenario document.

    Args:
        family: a ranked suite (:data:`FAMILIES`).
        seed: the candidate's seed (the world's seed too).
        name: scenario name (default ``<family>-seed-<seed>``).

    Returns:
        The document (:func:`world.generators.random_world` or
        :func:`world.generators.crowd_world` of :func:`candidate_spec`).
    """
    spec = candidate_spec(family, seed)
    name = name or f"{family}-seed-{seed}"
    if isinstance(spec, CrowdSpec):
        return crowd_world(spec, seed, name=name)
    return random_world(spec, seed, name=name)


def world_metric(family: str, world: dict[str, Any]) -> float | None:
    """The metric a family ranks a world by (:data:`METRICS`).

    ``closest_obstacle`` as :func:`bench.world_facts.world_facts` takes it
    (:func:`bench.difficulty.difficulty` at the sweeps' clearance); ``crossing_density``
    (:func:`bench.world_facts.crossing_density`); ``pedestrians``, the head count.

    Args:
        family: a ranked suite.
        world: a scenario document.

    Returns:
        The metric, or None where the obstacles that never move leave no path.
    """
    _check_family(family)
    scenario = world_scenario(world)
    if family == "ranked-static":
        d = difficulty(scenario, clearance=CLEARANCE)
        return float(d.closest_obstacle) if d.solvable else None
    density = crossing_density(scenario)
    if density is None or family == "ranked-dynamic":
        return density
    return float(scenario.motion.pedestrian.sum())


def solvable(world: dict[str, Any]) -> bool:
    """Whether the clairvoyant planner finds a way (:func:`bench.world_facts.solvable`).

    Args:
        world: a scenario document.

    Returns:
        True where it finds one, or where there are pedestrians (no bound applies).
    """
    return world_solvable(world_scenario(world)) is not False


def metric_bin(family: str, value: float) -> str:
    """The bin a metric value falls in (:data:`THRESHOLDS`).

    Args:
        family: a ranked suite.
        value: its metric.

    Returns:
        ``easy``, ``medium`` or ``hard``.

    Raises:
        ValueError: an unknown family or a NaN value.
    """
    _check_family(family)
    if math.isnan(value):
        raise ValueError(f"no bin for a NaN {METRICS[family]}")
    low, high = THRESHOLDS[family]
    if HARDER_WHEN_LARGER[family]:
        return "easy" if value < low else "medium" if value < high else "hard"
    return "easy" if value > high else "medium" if value > low else "hard"


@functools.cache
def candidate_metric(family: str, seed: int) -> float | None:
    """The metric of a family's candidate world (:func:`world_metric`), kept once computed.

    Args:
        family: a ranked suite.
        seed: the candidate's seed.

    Returns:
        The metric, or None where the static obstacles leave no path.
    """
    return world_metric(family, candidate_world(family, seed))


def scan(family: str, candidates: int = CANDIDATES
         ) -> tuple[dict[str, tuple[int, ...]], tuple[int, ...]]:
    """A family's seed lists from its first candidates, and the seeds skipped on the way.

    Candidates are taken in seed order; one without a static path is skipped, one whose
    bin is full is passed over, and one the clairvoyant planner finds no way through
    (asked only of a candidate its bin still takes) is skipped. Stops when every bin
    holds :data:`WORLDS_PER_BIN` seeds.

    Args:
        family: a ranked suite.
        candidates: how many of its seeds to look at (from its offset on).

    Returns:
        ``({bin: seeds}, skipped)``: every bin of :data:`BINS`, each with at most
        :data:`WORLDS_PER_BIN` seeds (fewer where the candidates ran out), and the
        unsolvable candidates met before the bins were full, in seed order.
    """
    _check_family(family)
    lists: dict[str, list[int]] = {b: [] for b in BINS}
    skipped: list[int] = []
    for seed in range(RANKED_OFFSETS[family], RANKED_OFFSETS[family] + candidates):
        if all(len(seeds) == WORLDS_PER_BIN for seeds in lists.values()):
            break
        value = candidate_metric(family, seed)
        if value is None:
            skipped.append(seed)
            continue
        seeds = lists[metric_bin(family, value)]
        if len(seeds) < WORLDS_PER_BIN:
            if solvable(candidate_world(family, seed)):
                seeds.append(seed)
            else:
                skipped.append(seed)
    return {b: tuple(seeds) for b, seeds in lists.items()}, tuple(skipped)


def regenerate(family: str, candidates: int = CANDIDATES) -> dict[str, tuple[int, ...]]:
    """A family's seed lists, computed from its first candidates (:func:`scan`).

    Args:
        family: a ranked suite.
        candidates: how many of its seeds to look at (from its offset on).

    Returns:
        ``{bin: seeds}``, as :data:`RANKED_SEEDS` ships them where ``candidates`` reaches
        the last shipped seed.
    """
    return scan(family, candidates)[0]


def choose_thresholds(values: list[float], gap: float = 0.0) -> tuple[float, float]:
    """Thresholds at the tertiles of some metric values, moved into gaps between them.

    The values are sorted; a split is a place between two neighbours more than ``gap``
    apart. For each tertile (1/3, 2/3) the split is taken that leaves the number of
    values below it nearest that fraction of them (the lower of two as near), and the
    threshold is the middle of its gap, rounded to 0.01. So no tie (or cluster)
    straddles a threshold, and a continuous metric's thresholds are its tertiles to
    within half a gap and the rounding.

    Args:
        values: the metric values (at least two distinct ones).
        gap: the least distance between neighbours a split may lie between.

    Returns:
        ``(low, high)``, ascending.

    Raises:
        ValueError: no split.
    """
    v = np.sort(np.asarray(values, dtype=float))
    splits = np.flatnonzero(np.diff(v) > gap) + 1  # the counts below each split
    if not len(splits):
        raise ValueError(f"no gap wider than {gap} among {len(v)} values")
    out = []
    for q in (1 / 3, 2 / 3):
        at = splits[np.argmin(np.abs(splits - q * len(v)))]
        out.append(round(float(v[at - 1] + v[at]) / 2, 2))
    return out[0], out[1]


def family_values(family: str, candidates: int = THRESHOLD_CANDIDATES) -> list[float]:
    """A family's metric over its first candidates, those with a static path.

    Args:
        family: a ranked suite.
        candidates: how many of its seeds.

    Returns:
        The metric values, in seed order.
    """
    values = (candidate_metric(family, seed)
              for seed in range(RANKED_OFFSETS[family], RANKED_OFFSETS[family] + candidates))
    return [v for v in values if v is not None]


def ranked_bin(suite: str, k: int) -> str:
    """The bin of a ranked suite's k-th world.

    Args:
        suite: a ranked suite (:data:`FAMILIES`).
        k: the world's index, 0 .. :data:`RANKED_WORLDS` - 1.

    Returns:
        ``BINS[k // WORLDS_PER_BIN]``.

    Raises:
        ValueError: an unknown suite or an index out of range.
    """
    _check_family(suite)
    if not 0 <= k < RANKED_WORLDS:
        raise ValueError(f"{suite} has worlds 0..{RANKED_WORLDS - 1}, not {k}")
    return BINS[k // WORLDS_PER_BIN]


def ranked_world(suite: str, k: int) -> dict[str, Any]:
    """The k-th world of a ranked suite, built from its shipped seed.

    Args:
        suite: a ranked suite (:data:`FAMILIES`).
        k: the world's index, 0 .. :data:`RANKED_WORLDS` - 1: bin ``k // 8`` (easy,
            medium, hard), its ``k % 8``-th seed of :data:`RANKED_SEEDS`.

    Returns:
        A scenario document named ``<suite>-<bin>-<k % 8>``.

    Raises:
        ValueError: an unknown suite or an index out of range.
    """
    bin_ = ranked_bin(suite, k)
    seed = RANKED_SEEDS[suite][bin_][k % WORLDS_PER_BIN]
    world = candidate_world(suite, seed, name=f"{suite}-{bin_}-{k % WORLDS_PER_BIN}")
    world["description"] = (f"{suite}, {bin_} bin ({METRICS[suite]}), seed {seed}: "
                            f"{world['description']}")
    return world


def main(argv: list[str] | None = None) -> int:
    """Recompute the thresholds and the seed lists; print them as the module's constants.

    Args:
        argv: command-line arguments (default ``sys.argv[1:]``): families (default all),
            ``--candidates``.

    Returns:
        0 where both are the shipped ones, else 1.
    """
    parser = argparse.ArgumentParser(prog="python -m bench.ranked",
                                     description="Recompute the ranked suites' constants.")
    parser.add_argument("families", nargs="*", default=list(FAMILIES))
    parser.add_argument("--candidates", type=int, default=CANDIDATES)
    args = parser.parse_args(argv)
    same = True
    thresholds, seeds = [], []
    for family in args.families:
        _check_family(family)
        values = family_values(family)
        low, high = np.quantile(values, [1 / 3, 2 / 3])
        chosen = choose_thresholds(values, CLUSTER_GAP[family])
        t0 = time.perf_counter()
        lists, skipped = scan(family, args.candidates)
        took = time.perf_counter() - t0
        same &= chosen == THRESHOLDS[family] and lists == RANKED_SEEDS[family]
        thresholds.append(f"    {family!r}: {chosen!r},  # {METRICS[family]}: tertiles "
                          f"{low:.4g}, {high:.4g} of {len(values)}")
        seeds.append(f"    {family!r}: {{  # {took:.1f} s, skipped {list(skipped)}")
        for b, found in lists.items():
            v = [candidate_metric(family, s) for s in found]
            span = f"{min(v):.4g} to {max(v):.4g}" if v else "none"
            seeds.append(f"        {b!r}: {found!r},  # {span}")
        seeds.append("    },")
    print("THRESHOLDS = {", *thresholds, "}", sep="\n")
    print("RANKED_SEEDS = {", *seeds, "}", sep="\n")
    print("same as shipped" if same else "DIFFERS from the shipped constants")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
