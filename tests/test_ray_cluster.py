"""Sweeps on a real Ray cluster whose worker node cannot see the checkout; Ray's temp folder."""

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import pytest

from bench import sweep as sweep_module
from bench.suites import SWEEPS, SweepSpec, sweep_tasks
from bench.sweep import (
    AF_UNIX_PATH_MAX,
    RAY_SOCKET_TAIL,
    TIMING,
    Backend,
    code_package,
    ray_socket_fits,
    ray_temp_dir,
    read_rows,
    run_sweep,
)

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
#: Both paper scenes (scenario files) and a generated world, a static and a reactive planner.
#: (the default sweep's name: the rows the CLI below gives)
SPEC = SWEEPS["default"]._replace(suites=("paper", "static"), planners=("pso-mfb", "oda-only"),
                                  perceptions=("static",), paper_seeds=1, worlds=1)


def _cells(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


# --- the temporary folder: short whatever TMPDIR is -----------------------------------------


def test_a_socket_path_fits_up_to_107_bytes_and_not_one_more():
    assert RAY_SOCKET_TAIL == 64  # "/session_<date>_<time>_<us>_<7-digit pid>" + "/sockets/plasma_store"
    assert ray_socket_fits("/" + "a" * (AF_UNIX_PATH_MAX - RAY_SOCKET_TAIL - 1))  # 43 bytes: 107
    assert not ray_socket_fits("/" + "a" * (AF_UNIX_PATH_MAX - RAY_SOCKET_TAIL))  # 44: 108


def test_the_ray_folder_is_short_under_a_long_tmpdir(tmp_path, monkeypatch):
    long_tmp = tmp_path / ("d" * 120)
    long_tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(long_tmp))
    monkeypatch.delenv("RAY_TMPDIR", raising=False)
    tempfile.tempdir = None  # tempfile caches $TMPDIR
    try:
        folder = ray_temp_dir()
    finally:
        tempfile.tempdir = None
    assert folder.startswith("/tmp/ray-") and ray_socket_fits(folder)
    assert os.path.isdir(folder)


def test_a_ray_tmpdir_is_honoured_only_where_the_sockets_fit(tmp_path, monkeypatch):
    monkeypatch.setenv("RAY_TMPDIR", "/tmp/short")
    assert ray_temp_dir() == "/tmp/short/ray"
    monkeypatch.setenv("RAY_TMPDIR", str(tmp_path / ("d" * 60)))
    folder = ray_temp_dir()
    assert folder.startswith("/tmp/ray-") and ray_socket_fits(folder)


# --- what travels with a task ---------------------------------------------------------------


def _kernels_in_tree():
    return {p.relative_to(ROOT).as_posix() for d in sweep_module.CODE_DIRS
            for p in (ROOT / d).rglob("__pycache__/*.nbi")}


def test_the_code_package_holds_sources_models_and_kernels_only(tmp_path):
    before = _kernels_in_tree()  # (a run compiling a new kernel meanwhile adds one)
    with zipfile.ZipFile(code_package(tmp_path)) as z:
        names = set(z.namelist())
        assert z.getinfo("bench/sweep.py").date_time == (1980, 1, 1, 0, 0, 0)
    assert {"bench/sweep.py", "sim/scene.py", "models/disc_robot.xml",
            "models/scenarios/paper_dynamic.toml"} <= names
    assert not {n for n in names if n.split("/")[0] in ("tests", "docs", "logs", ".git", ".venv")}
    assert not {n for n in names if n.endswith(".pyc")}
    kernels = {n for n in names if n.endswith(".nbi")}
    assert before <= kernels <= _kernels_in_tree()
    # the same code, the same bytes: Ray uploads a package once per content hash
    again = tmp_path / "again"
    again.mkdir()
    assert code_package(again).read_bytes() == (tmp_path / "psomfb-code.zip").read_bytes()


def test_a_payload_runs_without_the_scenario_files(monkeypatch):
    task = sweep_tasks(SweepSpec("p", ("paper-static",), ("oda-only",), paper_seeds=1))[0]
    payload = sweep_module.task_payload(task)
    expected = sweep_module.run_task(task)
    # the worker resolves nothing: a scenario folder that does not exist is never read
    monkeypatch.setattr("bench.suites.SCENARIOS", Path("/nonexistent"))
    assert sweep_module.run_task(task)["outcome"] == "crash"
    row = sweep_module.run_payload(payload)
    assert _cells([row]) == _cells([expected]) and row["outcome"] == "goal"


# --- a real cluster: a head, and a worker node where the checkout is hidden ------------------


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _kill(process: subprocess.Popen) -> None:
    """End a node: SIGKILL to its process group (Ray's SIGTERM drains for 30 s)."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.wait(timeout=30)


def _wait_for(log: Path, process: subprocess.Popen, what: str, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if "Ray runtime started" in log.read_text(errors="replace"):
            return
        if process.poll() is not None:
            break
        time.sleep(0.25)
    pytest.fail(f"the {what} did not start: {log.read_text(errors='replace')[-1500:]}")


def _hiding_works() -> str | None:
    """None if a mount namespace can hide a folder here, else why not."""
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return "unshare or mount is not installed"
    probe = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c",
                            "mount -t tmpfs -o size=1m tmpfs /mnt"],
                           capture_output=True, text=True, timeout=30)
    if probe.returncode:
        return f"a mount namespace is not permitted here: {probe.stderr.strip()[-200:]}"
    return None


@pytest.fixture
def cluster(tmp_path):
    """A head with no CPU and a worker node (2 CPUs) whose filesystem lacks the checkout."""
    pytest.importorskip("ray")
    why = _hiding_works()
    if why:
        pytest.skip(why)
    temp = tempfile.mkdtemp(prefix="rc-", dir="/tmp")  # short: the sockets must fit
    assert ray_socket_fits(temp)
    port = _free_port()
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RERUN_ANALYTICS="0", MUJOCO_GL="disable")
    ray = str(VENV_BIN / "ray")
    nodes = []
    try:
        head_log = tmp_path / "head.log"
        nodes.append(subprocess.Popen(
            [ray, "start", "--head", f"--port={port}", "--num-cpus=0", f"--temp-dir={temp}",
             "--include-dashboard=false", "--object-store-memory=100000000", "--block"],
            stdout=head_log.open("w"), stderr=subprocess.STDOUT, env=env,
            start_new_session=True, cwd="/"))
        _wait_for(head_log, nodes[0], "head", 60)
        # The worker node: a mount namespace with a tmpfs over the checkout, the venv
        # (interpreter, Ray, MuJoCo) bound back in, so only the project's files are gone.
        keep = tmp_path / "venv"
        keep.mkdir()
        venv = VENV_BIN.parent
        hide = (f"set -e; mount --bind {venv} {keep}; mount -t tmpfs -o size=1m tmpfs {ROOT}; "
                f"mkdir -p {venv}; mount --bind {keep} {venv}; "
                f"test ! -e {ROOT}/bench && test ! -e {ROOT}/models; "
                f"exec {ray} start --address=127.0.0.1:{port} --num-cpus=2 "
                f"--object-store-memory=100000000 --block")
        worker_log = tmp_path / "worker.log"
        nodes.append(subprocess.Popen(
            ["unshare", "-m", "--propagation", "private", "sh", "-c", hide],
            stdout=worker_log.open("w"), stderr=subprocess.STDOUT, env=env,
            start_new_session=True, cwd="/"))
        _wait_for(worker_log, nodes[1], "worker node", 60)
        yield f"127.0.0.1:{port}", temp
    finally:
        for node in reversed(nodes):
            _kill(node)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_a_worker_without_the_checkout_gives_the_process_backends_rows(cluster, tmp_path):
    address, temp = cluster
    tasks = sweep_tasks(SPEC)
    assert len(tasks) == 6
    local = run_sweep(tasks, tmp_path / "process.jsonl", Backend("process", 2), progress=False)
    out = tmp_path / "ray.jsonl"
    long_tmp = tmp_path / ("d" * 110)  # the driver's TMPDIR too long for a socket
    long_tmp.mkdir()
    run = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "benchmark.py"), "--suites", "paper,static",
         "--planners", "pso-mfb,oda-only", "--perceptions", "static", "--paper-seeds", "1",
         "--worlds", "1",
         "--backend", "ray", "--ray-address", address, "--no-progress", "--out", str(out)],
        env=dict(os.environ, TMPDIR=str(long_tmp), RAY_USAGE_STATS_ENABLED="0",
                 RERUN_ANALYTICS="0", MUJOCO_GL="disable"),
        capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-3000:]
    rows = read_rows(out)
    assert [r["outcome"] for r in rows] == [r["outcome"] for r in local]
    # ``code`` left out: the fingerprint of the checkout as each driver read it (another
    # edit in between changes it, not the episodes)
    assert [dict(r, code=None) for r in _cells(rows)] == [dict(r, code=None) for r in _cells(local)]
    # the code arrived as a package on the worker node (the head has no CPU to run a task)
    assert list(Path(temp).glob("session_*/runtime_resources/working_dir_files/_ray_pkg_*/bench"))
