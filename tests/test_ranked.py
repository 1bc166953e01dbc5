"""The ranked suites: shipped seeds in their bins, the first in seed order, deterministic."""

import math

import numpy as np
import pytest

from bench import suites, world_facts
from bench.ranked import (
    BINS,
    CANDIDATES,
    CLUSTER_GAP,
    FAMILIES,
    HARDER_WHEN_LARGER,
    METRICS,
    RANKED_OFFSETS,
    RANKED_SEEDS,
    RANKED_WORLDS,
    THRESHOLD_CANDIDATES,
    THRESHOLDS,
    WORLDS_PER_BIN,
    candidate_world,
    choose_thresholds,
    family_values,
    metric_bin,
    ranked_bin,
    ranked_world,
    regenerate,
    solvable,
    world_metric,
)
from bench.worlds import ABLATION_OFFSET, SUITE_OFFSETS
from world.generators import world_scenario


def _side(family, value, thresholds):
    """The bin a value belongs in, written out apart from ``metric_bin``."""
    low, high = thresholds
    if HARDER_WHEN_LARGER[family]:
        return [b for b, inside in zip(BINS, (value < low, low <= value < high, value >= high),
                                       strict=True) if inside]
    return [b for b, inside in zip(BINS, (value > high, low < value <= high, value <= low),
                                   strict=True) if inside]


@pytest.fixture(scope="module")
def metrics():
    """family -> bin -> the metrics of its shipped worlds, in order."""
    out = {}
    for family in FAMILIES:
        out[family] = {b: [world_metric(family, ranked_world(family, i * WORLDS_PER_BIN + j))
                           for j in range(WORLDS_PER_BIN)] for i, b in enumerate(BINS)}
    return out


def _misplaced(family, metrics, thresholds, seeds=RANKED_SEEDS):
    """The shipped worlds whose metric is not in their bin's thresholds alone."""
    out = []
    for b in BINS:
        values = metrics[family][b] if seeds is RANKED_SEEDS else [
            world_metric(family, candidate_world(family, s)) for s in seeds[family][b]]
        out += [(b, v) for v in values if _side(family, v, thresholds) != [b]]
    return out


def test_the_seed_blocks_are_no_other_suites():
    blocks = [range(o, o + CANDIDATES) for o in RANKED_OFFSETS.values()]
    others = [range(o, o + 1000) for o in SUITE_OFFSETS.values()]
    others += [range(ABLATION_OFFSET, ABLATION_OFFSET + 1000), range(0, 1000)]  # stress
    for i, block in enumerate(blocks):
        for other in blocks[i + 1:] + others:
            assert not set(block) & set(other), (block, other)
    assert set(RANKED_SEEDS) == set(FAMILIES) == set(THRESHOLDS) == set(METRICS)
    for family, lists in RANKED_SEEDS.items():
        assert tuple(lists) == BINS
        seeds = [s for b in BINS for s in lists[b]]
        assert len(seeds) == len(set(seeds)) == RANKED_WORLDS == len(BINS) * WORLDS_PER_BIN
        assert all(RANKED_OFFSETS[family] <= s < RANKED_OFFSETS[family] + CANDIDATES
                   for s in seeds)
        assert all(list(lists[b]) == sorted(lists[b]) for b in BINS)


@pytest.mark.parametrize("family", FAMILIES)
def test_every_shipped_world_is_in_its_bin(family, metrics):
    low, high = THRESHOLDS[family]
    assert low < high
    assert _misplaced(family, metrics, THRESHOLDS[family]) == []
    for b in BINS:
        assert all(metric_bin(family, v) == b for v in metrics[family][b])


@pytest.mark.parametrize("family", FAMILIES)
def test_swapped_thresholds_or_bins_are_caught(family, metrics):
    assert _misplaced(family, metrics, THRESHOLDS[family][::-1])
    flipped = {family: {"easy": RANKED_SEEDS[family]["hard"],
                        "medium": RANKED_SEEDS[family]["medium"],
                        "hard": RANKED_SEEDS[family]["easy"]}}
    assert _misplaced(family, metrics, THRESHOLDS[family], flipped)


@pytest.mark.parametrize("family", FAMILIES)
def test_bins_are_ordered(family, metrics):
    sign = 1.0 if HARDER_WHEN_LARGER[family] else -1.0
    hardness = {b: [sign * v for v in metrics[family][b]] for b in BINS}
    assert max(hardness["easy"]) < min(hardness["medium"])
    assert max(hardness["medium"]) < min(hardness["hard"])


@pytest.mark.slow
@pytest.mark.parametrize("family", FAMILIES)
def test_the_shipped_lists_are_the_first_candidates_in_order(family):
    last = max(s for seeds in RANKED_SEEDS[family].values() for s in seeds)
    assert regenerate(family, last - RANKED_OFFSETS[family] + 1) == RANKED_SEEDS[family]


@pytest.mark.parametrize("family", FAMILIES)
def test_the_thresholds_are_the_rule_over_the_first_candidates(family):
    values = family_values(family, THRESHOLD_CANDIDATES)
    assert len(values) == THRESHOLD_CANDIDATES  # every candidate had a static path
    assert choose_thresholds(values, CLUSTER_GAP[family]) == THRESHOLDS[family]
    low, high = np.quantile(values, [1 / 3, 2 / 3])
    # near the tertiles: no more than a fifth of the candidates between each pair
    v = np.asarray(values)
    for tertile, threshold in ((low, THRESHOLDS[family][0]), (high, THRESHOLDS[family][1])):
        between = ((v > min(tertile, threshold)) & (v < max(tertile, threshold))).sum()
        assert between <= len(v) / 5, (tertile, threshold)


def test_choose_thresholds_keeps_ties_together():
    assert choose_thresholds(list(range(60))) == (19.5, 39.5)
    clustered = [1.0] * 10 + [2.0] * 25 + [3.0] * 5 + [4.0] * 20
    low, high = choose_thresholds(clustered)
    assert (low, high) == (1.5, 3.5)  # 10 / 60 below 1.5 is nearer 1/3 than 35 / 60
    with pytest.raises(ValueError):
        choose_thresholds([2.0, 2.0, 2.0])


@pytest.mark.parametrize("family", FAMILIES)
def test_the_metric_is_the_world_facts_field(family):
    world = ranked_world(family, RANKED_WORLDS - 1)
    facts = world_facts.world_facts(world_scenario(world))
    assert facts["solvable"] is not False and solvable(world)
    assert math.isclose(facts[METRICS[family]], world_metric(family, world), abs_tol=1e-12)


def test_the_facts_keep_the_sweeps_clearance():
    # the optimum of the sweeps' tables and the facts' paths inflate by the same 5 cm
    assert world_facts.CLEARANCE == suites.CLEARANCE


def test_ranked_worlds_are_deterministic_named_and_distinct():
    names = set()
    for family in FAMILIES:
        layouts = set()
        for k in range(RANKED_WORLDS):
            world = ranked_world(family, k)
            assert world == ranked_world(family, k)
            b = ranked_bin(family, k)
            assert b == BINS[k // WORLDS_PER_BIN]
            assert world["name"] == f"{family}-{b}-{k % WORLDS_PER_BIN}"
            names.add(world["name"])
            seed = RANKED_SEEDS[family][b][k % WORLDS_PER_BIN]
            same = candidate_world(family, seed)
            assert {**world, "name": 0, "description": 0} == {**same, "name": 0,
                                                              "description": 0}
            layouts.add(repr(world["obstacles"]))
        assert len(layouts) == RANKED_WORLDS
    assert len(names) == len(FAMILIES) * RANKED_WORLDS


def test_out_of_range_and_unknown_suites_are_refused():
    for bad in (-1, RANKED_WORLDS):
        with pytest.raises(ValueError):
            ranked_bin("ranked-static", bad)
        with pytest.raises(ValueError):
            ranked_world("ranked-static", bad)
    with pytest.raises(ValueError):
        ranked_world("static", 0)
    with pytest.raises(ValueError):
        metric_bin("ranked-dynamic", math.nan)
