"""The compiled-kernel cache: a damaged entry is rebuilt, a read-only install runs.

Every case runs ``scripts/run_dynamic.py`` on the paper's dynamic scene in a copy of the
package in a temporary folder (never on the checkout's own cache) and compares the
summary's trajectory with a run on a good cache: with a good cache, a damaged one, a
read-only package and ``NUMBA_DISABLE_JIT=1`` the trajectory is the same. The copy's cache is seeded from the checkout's compiled files (read, never
written) so that only what is stale compiles; the read-only case compiles from nothing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from psomfb import kernel_cache

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ("psomfb", "perception", "planners", "world", "sim", "models", "scripts")
SCENE = "models/scenarios/paper_dynamic.toml"
ENV = dict(os.environ, RERUN_ANALYTICS="0", MUJOCO_GL="disable")
for _name in ("NUMBA_CACHE_DIR", "NUMBA_DISABLE_JIT", "XDG_CACHE_HOME"):
    ENV.pop(_name, None)


def copy_package(dest: Path, seed: bool) -> Path:
    """The package's sources in ``dest`` (and the checkout's compiled kernels if ``seed``)."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in PACKAGE:
        shutil.copytree(ROOT / name, dest / name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    if seed:
        for name in kernel_cache.KERNEL_PACKAGES:
            (dest / name / "__pycache__").mkdir(exist_ok=True)
            for file in (ROOT / name / "__pycache__").glob("*.nb[ic]"):
                shutil.copy2(file, dest / name / "__pycache__" / file.name)
    return dest


def run(tree: Path, summary: Path, env: dict | None = None,
        prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """One episode of the paper's dynamic scene in ``tree``, its summary written to ``summary``."""
    command = [*prefix, sys.executable, str(tree / "scripts" / "run_dynamic.py"),
               "--scenario", str(tree / SCENE), "--no-rrd", "--summary", str(summary), "--quiet"]
    return subprocess.run(command, cwd=tree, env=dict(env or ENV, PYTHONPATH=str(tree)),
                          capture_output=True, text=True, timeout=600, check=False)


def trajectory(summary: Path) -> list:
    """The summary's ``[t, x, y]`` samples."""
    return json.loads(summary.read_text())["trajectory"]


def warnings_of(done: subprocess.CompletedProcess) -> list[str]:
    """The stderr lines of a run, which must be at most one ``warning:`` line."""
    return [line for line in done.stderr.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A copy with a good (compiled, recorded) cache, and its run's trajectory."""
    base = tmp_path_factory.mktemp("kernels")
    tree = copy_package(base / "tree", seed=True)
    done = run(tree, base / "good.json")
    assert done.returncode == 0, done.stderr
    return tree, trajectory(base / "good.json")


def test_good_cache_run_records_its_files(good, tmp_path):
    tree, expected = good
    done = run(tree, tmp_path / "s.json")
    assert done.returncode == 0, done.stderr
    assert warnings_of(done) == []
    assert trajectory(tmp_path / "s.json") == expected
    manifest = json.loads((tree / "psomfb" / "__pycache__" / kernel_cache.MANIFEST).read_text())
    cached = {p.name for p in (tree / "psomfb" / "__pycache__").glob("*.nb[ic]")}
    assert cached and set(manifest["files"]) == cached


def one(folder: Path, pattern: str) -> Path:
    """The one cache file of ``folder`` matching ``pattern``."""
    found = sorted(folder.glob(pattern))
    assert found, f"no {pattern} in {folder}"
    return found[0]


@pytest.mark.slow
def test_damaged_entries_are_rebuilt_with_one_warning(good, tmp_path):
    tree = tmp_path / "tree"
    shutil.copytree(good[0], tree, symlinks=True)
    psomfb_cache = tree / "psomfb" / "__pycache__"
    perception_cache = tree / "perception" / "__pycache__"
    truncated = one(psomfb_cache, "hybrid.algorithm_1-*.1.nbc")
    truncated.write_bytes(truncated.read_bytes()[: truncated.stat().st_size // 2])
    one(perception_cache, "belief.belief_tick-*.1.nbc").write_bytes(b"")
    flipped = one(perception_cache, "scan.scan_fits-*.1.nbc")
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0x10
    flipped.write_bytes(bytes(data))
    first = one(perception_cache, "tracking.table_tick-*.1.nbc")
    second = one(perception_cache, "tracking.believed_map-*.1.nbc")
    swap = first.with_suffix(".swap")
    first.rename(swap)
    second.rename(first)
    swap.rename(second)

    done = run(tree, tmp_path / "s.json")
    assert done.returncode == 0, done.stderr
    lines = warnings_of(done)
    assert len(lines) == 1 and lines[0].startswith("warning: kernel cache: 5 damaged"), lines
    assert trajectory(tmp_path / "s.json") == good[1]
    again = run(tree, tmp_path / "t.json")  # rebuilt and recorded: no warning the next time
    assert again.returncode == 0 and warnings_of(again) == [], again.stderr


def test_jit_disabled_gives_the_same_trajectory(good, tmp_path):
    tree, expected = good
    done = run(tree, tmp_path / "s.json", env=dict(ENV, NUMBA_DISABLE_JIT="1"))
    assert done.returncode == 0, done.stderr
    assert trajectory(tmp_path / "s.json") == expected


def _nobody_can_run() -> str:
    """Why a read-only install cannot be tried here ("" when it can: root drops to nobody)."""
    if os.geteuid() != 0:
        return "needs root to run as nobody (a non-root user cannot drop to nobody)"
    if shutil.which("setpriv") is None:
        return "setpriv not found"
    probe = subprocess.run(["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups",
                            sys.executable, "-c", "import numba"], capture_output=True,
                           env=ENV, check=False)
    return "" if probe.returncode == 0 else f"nobody cannot run {sys.executable}"


@pytest.mark.slow
@pytest.mark.skipif(bool(_nobody_can_run()), reason=_nobody_can_run() or "runs")
def test_read_only_install_runs(good):
    base = Path(tempfile.mkdtemp(prefix="psomfb-ro-", dir="/tmp"))
    try:
        os.chmod(base, 0o755)
        tree = copy_package(base / "tree", seed=False)
        for path in [tree, *tree.rglob("*")]:
            os.chmod(path, 0o555 if path.is_dir() else 0o444)
        writable = base / "out"
        writable.mkdir()
        os.chmod(writable, 0o777)
        nobody = ("setpriv", "--reuid=65534", "--regid=65534", "--clear-groups")
        # Nothing writable but the temporary folder: no home, a read-only package.
        env = dict(ENV, HOME="/nonexistent", TMPDIR=str(writable))
        done = run(tree, writable / "s.json", env=env, prefix=nobody)
        assert done.returncode == 0, done.stderr[-2000:]
        lines = warnings_of(done)
        assert len(lines) == 1 and lines[0].startswith(
            "warning: kernel cache: no writable cache folder"), lines
        assert trajectory(writable / "s.json") == good[1]
        assert not list(tree.rglob("*.nbc"))
        assert not list(writable.glob("psomfb-kernels-*"))  # the temporary cache removed
        # With a writable cache home, the per-user folder is chosen.
        env = dict(ENV, HOME="/nonexistent", XDG_CACHE_HOME=str(writable / "cache"),
                   PYTHONPATH=str(tree))
        chosen = subprocess.run(
            [*nobody, sys.executable, "-c",
             "from psomfb import kernel_cache as k; print(k.prepare().mode)"],
            env=env, capture_output=True, text=True, check=False)
        assert chosen.stdout.split() == ["per-user"], chosen.stderr[-2000:]
        assert (writable / "cache" / "psomfb-testbed").is_dir()
    finally:
        for path in [base, *base.rglob("*")]:
            if path.is_dir() and not path.is_symlink():
                os.chmod(path, 0o755)
        shutil.rmtree(base, ignore_errors=True)


def test_plan_honours_the_environment(tmp_path):
    tree = tmp_path / "tree"
    for name in kernel_cache.KERNEL_PACKAGES:
        (tree / name).mkdir(parents=True)
    user = kernel_cache.plan({"NUMBA_CACHE_DIR": str(tmp_path / "mine")}, str(tree))
    assert user.mode == "user" and len(user.roots) == 4
    assert all(root.startswith(str(tmp_path / "mine")) for root in user.roots)
    assert kernel_cache.plan({"NUMBA_DISABLE_JIT": "1"}, str(tree)).mode == "no-jit"
    in_tree = kernel_cache.plan({}, str(tree))
    assert in_tree.mode == "in-tree" and in_tree.cache_dir == ""
    assert in_tree.roots[0] == str(tree / "psomfb" / "__pycache__")


def test_the_kernel_packages_are_the_ones_with_cached_kernels():
    with_kernels = {name for name in ("psomfb", "perception", "planners", "world", "sim", "bench")
                    for path in (ROOT / name).rglob("*.py") if "cache=True" in path.read_text()}
    assert with_kernels == set(kernel_cache.KERNEL_PACKAGES)


def test_check_keeps_good_and_unrecorded_files_and_removes_altered_ones(tmp_path):
    root = tmp_path / "cache"
    root.mkdir()
    for name in ("a.1.nbc", "b.1.nbc", "c.nbi"):
        (root / name).write_bytes(name.encode() * 100)
    found, removed = kernel_cache.check(str(root))  # no manifest yet: adopted
    assert removed == 0
    kernel_cache.record(found)
    assert set(json.loads((root / kernel_cache.MANIFEST).read_text())["files"]) == {
        "a.1.nbc", "b.1.nbc", "c.nbi"}
    (root / "b.1.nbc").write_bytes(b"b" * 99)           # altered
    (root / "d.2.nbc").write_bytes(b"new")               # not recorded yet
    shutil.copy(root / "c.nbi", root / "c.copy")
    (root / "c.copy").replace(root / "c.nbi")            # same bytes, new inode: kept
    found, removed = kernel_cache.check(str(root))
    assert removed == 1
    assert sorted(p.name for p in root.glob("*.nb[ic]")) == ["a.1.nbc", "c.nbi", "d.2.nbc"]
    kernel_cache.record(found)
    assert set(json.loads((root / kernel_cache.MANIFEST).read_text())["files"]) == {
        "a.1.nbc", "c.nbi", "d.2.nbc"}
    (root / kernel_cache.MANIFEST).write_text("{")       # an unreadable manifest
    _, removed = kernel_cache.check(str(root))
    assert removed == 3 and not list(root.glob("*.nb[ic]"))


def test_an_index_numba_rewrote_is_kept_and_a_broken_one_removed(tmp_path):
    # numba rewrites a function's index whenever it compiles a new version of it (e.g. a
    # long-lived process calling a kernel with new argument types): not damage.
    import pickle

    root = tmp_path / "cache"
    root.mkdir()
    index = root / "f-1.py311.nbi"
    index.write_bytes(pickle.dumps("0.68") + pickle.dumps((1.0, {"sig a": "f-1.py311.1.nbc"})))
    found, _ = kernel_cache.check(str(root))
    kernel_cache.record(found)
    index.write_bytes(pickle.dumps("0.68") + pickle.dumps(
        (1.0, {"sig a": "f-1.py311.1.nbc", "sig b": "f-1.py311.2.nbc"})))  # a new version
    found, removed = kernel_cache.check(str(root))
    assert removed == 0 and index.exists()
    kernel_cache.record(found)
    data = index.read_bytes()
    index.write_bytes(data[: len(data) - 5])                              # truncated
    _, removed = kernel_cache.check(str(root))
    assert removed == 1 and not index.exists()


def test_a_data_file_a_running_run_rewrote_is_kept_and_a_moved_or_cut_one_removed(tmp_path):
    # Two runs compiling the same kernel at once (a fresh install under pytest -n, a
    # bench's workers) each write its data file by atomic rename: while the later writer is
    # still going, its whole file is not damage; with no run going, it is.
    import pickle

    root = tmp_path / "cache"
    root.mkdir()
    names = ("f-1.py311.1.nbc", "g-1.py311.1.nbc", "h-1.py311.1.nbc", "k-1.py311.1.nbc")
    for name in names:
        (root / name).write_bytes(pickle.dumps((name, b"object code" * 50)))
    found, _ = kernel_cache.check(str(root))
    kernel_cache.record(found)

    def rewrite(name: str, data: bytes) -> None:
        (root / "tmp").write_bytes(data)
        (root / "tmp").replace(root / name)

    rewrite(names[0], pickle.dumps((names[0], b"other object code" * 50)))
    rewrite(names[1], (root / names[2]).read_bytes())   # another entry's bytes
    cut = pickle.dumps((names[2], b"new object code" * 50))
    rewrite(names[2], cut[: len(cut) // 2])             # a pickle cut short
    rewrite(names[3], pickle.dumps((names[3], b"rewritten by a run still going" * 50)))
    found, removed = kernel_cache.check(str(root), others_live=True)
    assert removed == 2 and sorted(p.name for p in root.glob("*.nbc")) == [names[0], names[3]]
    kernel_cache.record(found)
    assert kernel_cache.check(str(root))[1] == 0         # recorded: trusted from now on
    rewrite(names[3], pickle.dumps((names[3], b"by a run since killed" * 50)))
    assert kernel_cache.check(str(root), others_live=False)[1] == 1   # nobody running
    # a manifest that is JSON but holds a list where a digest goes is damage, not a crash
    (root / kernel_cache.MANIFEST).write_text(json.dumps(
        {"schema": 1, "files": {names[0]: [1, 2, 3, 4, [5]]}}))
    assert kernel_cache.check(str(root), others_live=False)[1] == 1


def test_start_up_keeps_a_rewrite_while_another_run_is_going_and_not_after(tmp_path):
    # end to end: importing psomfb checks the cache with mark_running's answer
    import fcntl
    import pickle

    env = dict(ENV, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    root = Path(kernel_cache.plan(env).roots[0])
    root.mkdir(parents=True)
    data = root / "f-1.py311.1.nbc"
    data.write_bytes(pickle.dumps(("f", b"object code" * 50)))
    found, _ = kernel_cache.check(str(root))
    kernel_cache.record(found)
    (root / "tmp").write_bytes(pickle.dumps(("f", b"another run's object code" * 50)))
    (root / "tmp").replace(data)
    start = [sys.executable, "-c", "import psomfb"]
    with open(root / kernel_cache.LIVE, "a") as held:   # a run that has not ended
        fcntl.flock(held.fileno(), fcntl.LOCK_SH)
        beside = subprocess.run(start, env=env, capture_output=True, text=True, check=True)
    assert beside.stderr == "" and data.exists(), beside.stderr
    (root / "tmp").write_bytes(pickle.dumps(("f", b"a killed run's object code" * 50)))
    (root / "tmp").replace(data)
    alone = subprocess.run(start, env=env, capture_output=True, text=True, check=True)
    assert alone.stderr.startswith("warning: kernel cache: 1 damaged") and not data.exists()


def test_a_run_knows_when_another_is_going(tmp_path):
    root = tmp_path / "cache"
    root.mkdir()
    probe = [sys.executable, "-c", "import sys; from psomfb import kernel_cache as k; "
             "print(k.mark_running(sys.argv[1]))", str(root)]
    alone = subprocess.run(probe, capture_output=True, text=True, env=dict(ENV, PYTHONPATH=str(ROOT)),
                           cwd=ROOT, check=True)
    assert alone.stdout.split() == ["False"], alone.stderr
    import fcntl

    with open(root / kernel_cache.LIVE, "a") as held:   # a run that has not ended
        fcntl.flock(held.fileno(), fcntl.LOCK_SH)
        beside = subprocess.run(probe, capture_output=True, text=True,
                                env=dict(ENV, PYTHONPATH=str(ROOT)), cwd=ROOT, check=True)
    assert beside.stdout.split() == ["True"], beside.stderr
