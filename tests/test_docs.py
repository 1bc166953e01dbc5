"""The repository explains itself: every key, field, flag and planner, no pointer outside it."""

import dataclasses
import re

from bench.ladder import RUNGS
from bench.suites import SUITES, SWEEPS, VARIANTS
from bench.sweep import FIELDS
from planners.registry import PLANNERS, is_oracle
from psomfb.params import PlannerParams
from scripts import benchmark
from sim.episode import run_episode
from tests.conftest import ROOT
from world import scenario as scenario_module

DOCS = ROOT / "docs"
README = ROOT / "README.md"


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


def _options(parser):
    return {o for a in parser._actions for o in a.option_strings if o.startswith("--")} - {"--help"}


def test_every_planner_is_documented_and_oracles_are_declared():
    text = (DOCS / "planners.md").read_text()
    documented = set(re.findall(r"^\| `([a-z0-9-]+)` \|", _section(text, "## The registry"),
                                re.M))
    assert documented == set(PLANNERS), set(PLANNERS) ^ documented
    readme = _section(README.read_text(), "## Planners")
    for name in PLANNERS:
        assert f"`{name}`" in readme, name
        line = next(row for row in text.splitlines() if row.startswith(f"| `{name}` |"))
        assert ("oracle" in line.split("|")[2]) == is_oracle(name), name


def test_every_run_flag_is_documented():
    source = (ROOT / "scripts" / "run_dynamic.py").read_text()
    flags = set(re.findall(r'add_argument\(\s*"(--[a-z-]+)"', source))
    assert {"--scenario", "--seed", "--planner", "--summary"} <= flags
    documented = set(re.findall(r"^\| `(--[a-z-]+)", (DOCS / "outputs.md").read_text(), re.M))
    assert flags <= documented, flags - documented
    codes = _section((DOCS / "outputs.md").read_text(), "## Exit codes")
    assert set(re.findall(r"^\| ([0-9]) \|", codes, re.M)) == {"0", "1", "2"}


def test_the_benchmarks_page_documents_every_flag_row_field_and_sweep():
    text = (DOCS / "benchmarks.md").read_text()
    flags = set(re.findall(r"`(--[a-z-]+)", _section(text, "## `psomfb-bench`")))
    assert _options(benchmark.parser()) <= flags, _options(benchmark.parser()) - flags
    rows = _keys_in(_section(text, "## The results file"))
    assert rows == set(FIELDS), rows ^ set(FIELDS)
    sweeps = _section(text, "## The sweeps")
    for name in [*SWEEPS, *SUITES, *RUNGS, *VARIANTS]:
        assert f"`{name}`" in sweeps, name


def test_the_readme_is_a_product_page():
    text = README.read_text()
    assert len(text.splitlines()) <= 250
    assert "Hybrid PSO-MFB Optimization Algorithm" in text and "10.1016/j.asoc.2020.106076" in text
    for command in ("make run", "make test", "psomfb-inspect", "psomfb-plot", "make bench",
                    "gymnasium.make", "make_environment", "class Beeline(Navigator)"):
        assert command in text, command
    assert text.count("<!-- results:begin") == 1 and text.count("<!-- results:end -->") == 1
    # every page of docs/ is linked from the README
    for page in DOCS.glob("*.md"):
        assert f"(docs/{page.name})" in text, page.name
    # the architecture diagram names every package of the layout
    diagram = _section(text, "## Architecture")
    for package in ("psomfb/", "perception/", "planners/", "world/", "sim/", "bench/", "scripts/"):
        assert package in diagram, package


def _inspect_keys_section():
    text = (DOCS / "summary.md").read_text()
    return text, text[text.index("`inspect_rrd.py --json`"):]


def test_every_key_psomfb_inspect_prints_is_documented(tmp_path):
    # the JSON of psomfb-inspect: summary fields (marked R) and the keys for drawing the run
    import json
    import subprocess
    import sys

    from tests.helpers import write_scenario

    scenario = write_scenario(tmp_path, obstacles=[{"center": (5.0, 5.0), "radius": 0.3}])
    rrd = tmp_path / "r.rrd"
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "run_dynamic.py"), "--scenario",
                           str(scenario), "--rrd", str(rrd), "--rrd-decimate", "2", "--quiet"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    shown = subprocess.run([sys.executable, str(ROOT / "scripts" / "inspect_rrd.py"), str(rrd),
                            "--json"], capture_output=True, text=True, timeout=300)
    keys = set(json.loads(shown.stdout))
    text, extra = _inspect_keys_section()
    fields = {k for k in _keys_in(text)
              if re.search(rf"^\| `{k}` \|[^\n]*\(R[;:,)]", text, re.M)}
    drawing = set(re.findall(r"`([a-z_]+)`", "\n".join(
        ln.split("|")[1] for ln in extra.splitlines() if ln.startswith("| `"))))
    assert {"perception", "profile", "decimate", "start", "arena"} <= keys
    assert keys <= fields | drawing, keys - fields - drawing


def test_the_summary_page_says_what_physics_steps_and_near_misses_hold():
    text = (DOCS / "summary.md").read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| `physics_steps` |"))
    assert "plus one" in row and "`physics_steps - 1`" in row
    row = next(ln for ln in text.splitlines() if ln.startswith("| `near_misses` |"))
    assert "onset" in row and "`min_clearance` the closest approach" in row


def test_the_recording_page_names_the_rerun_version_that_installs_and_the_range():
    from importlib.metadata import version

    text = (DOCS / "recording.md").read_text()
    installed = version("rerun-sdk")
    major_minor = ".".join(installed.split(".")[:2])
    assert f"rerun-sdk {installed}" in text and f"{major_minor} is the one supported" in text
    pin = re.search(r'"rerun-sdk(?:\[[a-z]+\])?([<>=!~][^"]*)"',
                    (ROOT / "pyproject.toml").read_text()).group(1)
    assert f"`rerun-sdk {pin.replace('>=', '>= ')}`" in text, pin
    other = re.findall(r"rerun-sdk (\d+\.\d+)", text)  # no other version named as installed
    assert set(other) <= {major_minor}, other
