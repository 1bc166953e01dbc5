"""scripts/bench_ray.py: a small sweep timed on the process backend and local Rays."""

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from bench.sweep import FIELDS, TIMING
from scripts import bench_ray

ROOT = Path(__file__).resolve().parents[1]


def _rows() -> list[dict]:
    """Two rows as a sweep gives them (the fields that matter here filled in)."""
    rows = []
    for task in bench_ray.timing_tasks(2):
        row = dict.fromkeys(FIELDS)
        row.update(task._asdict(), scenario=f"static-{task.index}", outcome="goal",
                   path_length=14.5 + task.index, wall_time=0.2, planning_time=0.05,
                   code="abc123abc123")
        rows.append(row)
    return rows


def test_rows_differing_only_in_their_timings_agree():
    reference, other = _rows(), _rows()
    for field in TIMING:
        other[1][field] = 9.9
    assert "wall_time" in TIMING
    assert bench_ray.row_mismatch(reference, other) is None


def test_a_differing_field_is_named_with_its_task():
    reference, other = _rows(), _rows()
    other[1]["wall_time"] = 9.9
    other[1]["path_length"] = 15.75
    message = bench_ray.row_mismatch(reference, other)
    assert message is not None
    assert "'path_length'" in message and "index=1" in message and "15.75" in message
    other = _rows()
    other[0]["code"] = "0" * 12
    assert "'code'" in bench_ray.row_mismatch(reference, other)
    assert "rows" in bench_ray.row_mismatch(reference, other[:1])


def test_without_ray_it_exits_3_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    out = tmp_path / "t.json"
    assert bench_ray.main(["--episodes", "1", "--out", str(out)]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: Ray cannot be imported")
    assert not out.exists()


@pytest.mark.parametrize("flags", [["--episodes", "0"], ["--episodes", "100001"],
                                   ["--ray-workers", "1,x"], ["--ray-workers", "2,2"]])
def test_bad_options_are_argparse_errors(flags, capsys):
    with pytest.raises(SystemExit) as exc:
        bench_ray.main(flags)
    assert exc.value.code == 2
    assert [line for line in capsys.readouterr().err.splitlines()
            if "error:" in line][0].startswith("bench_ray.py: error: argument")


@pytest.mark.slow
def test_a_small_sweep_is_timed_on_each_backend(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "t.json"
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench_ray.py"), "--episodes", "4",
         "--ray-workers", "1,2", "--out", str(out)],
        env=dict(os.environ, RERUN_ANALYTICS="0", MUJOCO_GL="disable",
                 RAY_USAGE_STATS_ENABLED="0"),
        capture_output=True, text=True, timeout=240)
    if run.returncode == 3:  # as tests/test_ray_cluster.py: where Ray cannot be had, say why
        pytest.skip(f"Ray cannot start here: {run.stderr.strip().splitlines()[-1:]}")
    assert run.returncode == 0, run.stderr[-3000:]
    data = json.loads(out.read_text())
    assert data["episodes"] == 4 and data["rows_equal"] is True
    assert data["tasks"]["planner"] == "pso-mfb" and data["tasks"]["suite"] == "static"
    assert {"cpu", "cores"} <= data["machine"].keys() and data["commit"] and data["date"]
    configurations = data["configurations"]
    assert [(c["backend"], c["workers"]) for c in configurations] == [
        ("process", os.cpu_count() or 1), ("ray", 1), ("ray", 2)]
    for c in configurations:
        assert set(c) == {"backend", "workers", "seconds", "episodes_per_second", "ratio"}
        assert c["seconds"] > 0 and c["episodes_per_second"] > 0 and c["ratio"] > 0
        assert c["episodes_per_second"] == pytest.approx(4 / c["seconds"], rel=1e-2)
        assert c["ratio"] == pytest.approx(c["seconds"] / configurations[0]["seconds"],
                                           rel=1e-2)
    assert configurations[0]["ratio"] == 1.0
    assert "written" in run.stdout and "ray" in run.stdout


def test_only_rays_errors_are_taken_for_ray_failing(tmp_path):
    package = tmp_path / "ray"
    package.mkdir()
    ray = SimpleNamespace(__file__=str(package / "__init__.py"))
    try:
        exec(compile("raise FileNotFoundError('/proc/nope')", str(package / "node.py"), "exec"))
    except FileNotFoundError as exc:
        assert bench_ray._from_ray(exc, ray)  # raised in Ray's code: Ray cannot start
    try:
        raise NameError("facts_payload")
    except NameError as exc:
        assert not bench_ray._from_ray(exc, ray)  # the project's bug: its traceback stands
