"""The repository explains itself: every key, every field, no pointer outside it."""

import dataclasses
import re

from psomfb.params import PlannerParams
from sim.episode import run_episode
from tests.conftest import ROOT
from world import scenario as scenario_module

DOCS = ROOT / "docs"


def _section(text, heading):
    """The lines of a markdown section, up to the next heading of the same level."""
    start = text.index(heading)
    rest = text[start + len(heading):]
    nxt = re.search(r"\n## ", rest)
    return rest if nxt is None else rest[:nxt.start()]


def _keys_in(section):
    return set(re.findall(r"^\| `([a-z0-9_]+)` \|", section, flags=re.M))


def test_every_scenario_key_the_loader_accepts_is_documented():
    text = (DOCS / "scenario.md").read_text()
    tables = {
        "## Top level": scenario_module._TOP - {"robot", "sensing", "planner", "sim",
                                                "obstacles", "arena", "perception",
                                                "dynamics"},
        "## `[robot]`": scenario_module._ROBOT,
        "## `[sensing]`": scenario_module._SENSING,
        "## `[perception]`": scenario_module._PERCEPTION,
        "## `[planner]`": {f.name for f in dataclasses.fields(PlannerParams)}
        | {"seed", "latency"},
        "## `[sim]`": scenario_module._SIM,
        "## `[dynamics]`": scenario_module._DYNAMICS,
        "## `[arena]`": {"bounds"},
        "## `[[obstacles]]`": set().union(*scenario_module._OBSTACLE_KEYS.values()),
    }
    for heading, keys in tables.items():
        documented = _keys_in(_section(text, heading))
        assert keys <= documented, (heading, keys - documented)
        assert documented <= keys, (heading, "documented but not accepted",
                                    documented - keys)


def test_every_summary_field_is_documented(dynamic_scenario):
    text = (DOCS / "summary.md").read_text()
    documented = _keys_in(text)
    summary = run_episode(dynamic_scenario.with_planner(profile="realistic"), seed=0).summary()
    assert set(summary) <= documented, set(summary) - documented
    for key in summary["tracking"]:
        assert f"`{key}`" in text
    for key in summary["realism"]:
        assert f"`{key}`" in text


def test_no_markdown_file_points_outside_the_repository():
    for path in ROOT.rglob("*.md"):
        if any(part in (".venv", "mutants", "logs") for part in path.parts):
            continue
        text = path.read_text()
        assert "../" not in text, path
        for link in re.findall(r"\]\(([^)#]+)", text):
            if "://" in link:
                continue
            assert (path.parent / link).resolve().is_relative_to(ROOT), (path, link)
            assert (path.parent / link).exists(), (path, link)
