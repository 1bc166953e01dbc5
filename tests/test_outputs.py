"""Outputs that survive: atomic files, signals, bounded memory, hostile files and values.

Each case: the input, the exit code, the one ``error:`` line, and what is on disk after
(earlier files byte-identical where they must survive).
"""

import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from scripts.run_dynamic import StopAtTick, Stopped
from sim.episode import run_episode
from sim.reading import RecordingError, read_recording
from tests.conftest import ROOT, SCENARIOS
from tests.helpers import scenario_text
from world.scenario import ScenarioError, load_scenario

SCRIPT = ROOT / "scripts" / "run_dynamic.py"
INSPECT = ROOT / "scripts" / "inspect_rrd.py"
PLOT = ROOT / "scripts" / "plot_run.py"
RERUN = os.path.join(os.path.dirname(sys.executable), "rerun")
ENV = {**os.environ, "RERUN_ANALYTICS": "0", "MUJOCO_GL": "disable"}


def run(*args, script=SCRIPT, env=None, **kw):
    return subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True,
                          text=True, timeout=300, env=env or ENV, **kw)


def one_error_line(proc):
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def small(d, name="ok.toml", **kw):
    path = d / name
    path.write_text(scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=10.0, **kw))
    return path


def long_run(d):
    """A scenario whose episode lasts long enough to be stopped mid-run."""
    path = d / "long.toml"
    path.write_text(scenario_text(name="long", start=(1.0, 1.0), goal=(2000.0, 2000.0),
                                  time_limit=10000.0))
    return path


# --------------------------------------------------------------------------- bad paths

def _fifo(d):
    path = d / "pipe"
    os.mkfifo(path)
    return path


PATH_CASES = [
    ("rrd and summary the same file", lambda d: ["--scenario", small(d), "--rrd", d / "x",
                                                 "--summary", d / "x"], "same file"),
    ("rrd is the scenario", lambda d: ["--scenario", small(d), "--rrd", d / "ok.toml"],
     "is the scenario file"),
    ("summary is the scenario", lambda d: ["--scenario", small(d), "--summary", d / "ok.toml",
                                           "--no-rrd"], "is the scenario file"),
    ("scenario is a FIFO", lambda d: ["--scenario", _fifo(d)], "not a regular file"),
    ("scenario is /dev/zero", lambda d: ["--scenario", "/dev/zero"], "not a regular file"),
    ("rrd is a FIFO", lambda d: ["--scenario", small(d), "--rrd", _fifo(d)],
     "not a regular file"),
    ("rrd name too long", lambda d: ["--scenario", small(d), "--rrd", d / ("r" * 300)],
     "longer than 255"),
    # issue 38: each of these was a traceback (RuntimeError, OSError) or exit 1
    ("rrd is a symlink loop", lambda d: ["--scenario", small(d), "--rrd", _loop(d)],
     "symlink loop"),
    ("rrd is /dev/stdout", lambda d: ["--scenario", small(d), "--rrd", "/dev/stdout"],
     "not a regular file"),
    ("summary is /dev/stdout", lambda d: ["--scenario", small(d), "--no-rrd", "--summary",
                                          "/dev/stdout"], "not a regular file"),
    ("folder name too long", lambda d: ["--scenario", small(d), "--rrd",
                                        d / ("f" * 300) / "r.rrd"], "longer than 255"),
    ("path over PATH_MAX", lambda d: ["--scenario", small(d), "--rrd",
                                      d.joinpath(*["abcdefghij"] * 450, "r.rrd")],
     "path longer than 4095"),
    ("rrd name not UTF-8", lambda d: ["--scenario", small(d), "--rrd",
                                      str(d) + "/r\udcff.rrd"], "not valid UTF-8"),
    ("summary name not UTF-8", lambda d: ["--scenario", small(d), "--no-rrd", "--summary",
                                          str(d) + "/s\udcff.json"], "not valid UTF-8"),
    # found by the hostile catalogue: os.access says yes to root in /proc and /sys (the
    # summary was lost after the whole episode)
    ("rrd in /proc", lambda d: ["--scenario", small(d), "--rrd", "/proc/r.rrd"],
     "is not writable"),
    ("summary in /sys", lambda d: ["--scenario", small(d), "--no-rrd", "--summary",
                                   "/sys/s.json"], "is not writable"),
]


def _loop(d):
    (d / "loop-a").symlink_to(d / "loop-b")
    (d / "loop-b").symlink_to(d / "loop-a")
    return d / "loop-a"


@pytest.mark.parametrize("label, make_args, message", PATH_CASES, ids=[c[0] for c in PATH_CASES])
def test_bad_paths_exit_2_and_leave_everything_as_it_was(tmp_path, label, make_args, message):
    args = make_args(tmp_path)
    before = {p: (p.read_bytes() if p.is_file() else None) for p in tmp_path.rglob("*")}
    proc = run(*args)
    assert proc.returncode == 2
    assert message in one_error_line(proc)
    after = {p: (p.read_bytes() if p.is_file() else None) for p in tmp_path.rglob("*")}
    assert after == before


def test_default_recording_path_that_is_a_folder(tmp_path):
    name = "clash-with-folder"
    folder = ROOT / "logs" / f"{name}.rrd"
    folder.mkdir(parents=True, exist_ok=True)
    try:
        proc = run("--scenario", _named(tmp_path, name))
        assert proc.returncode == 2 and "is a directory" in one_error_line(proc)
    finally:
        folder.rmdir()


def _named(d, name):
    path = d / f"{name}.toml"
    path.write_text(scenario_text(name=name, start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=5.0))
    return path


def test_summary_symlink_is_written_through(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    proc = run("--scenario", small(tmp_path), "--no-rrd", "--summary", link, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and json.loads(target.read_text())["outcome"] == "goal"


# --------------------------------------------------------------------------- bad values

VALUE_CASES = [
    ("iterations = 1000000", "[planner]\niterations = 1000000\n", "planner.iterations"),
    ("particles = 100000000", "[planner]\nparticles = 100000000\n", "planner.particles"),
    ("timestep = 5e-324", "timestep = 5e-324\n", "sim.timestep"),
    ("control not a multiple", "timestep = 0.004\ncontrol_period = 0.05\n",
     "sim.control_period"),
    ("time_limit below a tick", "time_limit = 0.01\n", "sim.time_limit"),
    ("largest seed accepted", "[planner]\nseed = 9223372036854775807\nmfb_iterations = 5\n"
                       "[perception]\nprior = \"static\"\n", None),
]


@pytest.mark.parametrize("label, extra, key", VALUE_CASES, ids=[c[0] for c in VALUE_CASES])
def test_values_the_testbed_cannot_honour_are_bad_input(tmp_path, label, extra, key):
    text = scenario_text(start=(1.0, 1.0), goal=(2.0, 1.0), time_limit=10.0)
    if "time_limit" in extra:
        text = text.replace("time_limit = 10.0", "")
    path = tmp_path / "v.toml"
    path.write_text(text + extra if extra.startswith("[") else
                    text.replace("[sim]\n", "[sim]\n" + extra))
    if key is None:  # the largest seed is fine
        load_scenario(path)
        return
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario(path)
    proc = run("--scenario", path, "--no-rrd")
    assert proc.returncode == 2 and key in one_error_line(proc)


def test_tiny_radius_and_too_many_obstacles_are_rejected(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text(scenario_text(radius=1e-7))
    with pytest.raises(ScenarioError, match=r"robot\.radius: must be >= 0\.01"):
        load_scenario(path)
    many = [{"center": (20.0 + i % 50, 20.0 + i // 50), "radius": 0.1} for i in range(2000)]
    path.write_text(scenario_text(obstacles=many))
    with pytest.raises(ScenarioError, match="obstacles: at most 200"):
        load_scenario(path)


def test_the_largest_allowed_world_runs(tmp_path):
    many = [{"center": (20.0 + 0.5 * (i % 20), 20.0 + 0.5 * (i // 20)), "radius": 0.1}
            for i in range(200)]
    path = tmp_path / "m.toml"
    path.write_text(scenario_text(obstacles=many, time_limit=1.0))
    assert run_episode(load_scenario(path)).outcome == "timeout"


def test_newline_in_a_key_keeps_the_error_on_one_line(tmp_path):
    path = tmp_path / "n.toml"
    path.write_text('"bad\\nkey" = 1\n' + scenario_text())
    proc = run("--scenario", path, "--no-rrd")
    assert proc.returncode == 2
    assert "\\n" in one_error_line(proc)


def test_byte_order_mark_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + scenario_text().encode())
    assert load_scenario(path).name == "t"


def test_quiet_prints_nothing(tmp_path):
    proc = run("--scenario", small(tmp_path), "--no-rrd", "--quiet")
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""


# --------------------------------------------------------------------------- signals

def _partial(rrd):
    return list(rrd.parent.glob(f".{rrd.name}.*.tmp"))


def _start_long(tmp_path, rrd):
    proc = subprocess.Popen([sys.executable, str(SCRIPT), "--scenario", str(long_run(tmp_path)),
                             "--rrd", str(rrd)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        parts = _partial(rrd)
        if parts and parts[0].stat().st_size > 100_000:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be stopped"
    return proc


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_mid_run_ends_with_exit_1_and_a_valid_recording(tmp_path, sig):
    rrd = tmp_path / "long.rrd"
    proc = _start_long(tmp_path, rrd)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    line = err.strip()
    assert "\n" not in line and line.startswith(f"error: stopped by {sig.name}")
    verify = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
    back = read_recording(rrd)
    assert back["outcome"] == "incomplete" and len(back["trajectory"]) > 100
    assert back["trajectory"][0][1:] == [1.0, 1.0]
    assert not _partial(rrd)


def test_a_stop_signal_is_noted_and_the_run_stops_at_the_next_tick():
    # The handler must not raise: raised inside a compiled kernel's return, the stop
    # became "internal fault: SystemError(... returned a result with an exception set)".
    stop = StopAtTick()
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        stop.tick()  # nothing yet
        stop.handler(signal.SIGTERM, None)  # returns
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        with pytest.raises(Stopped, match="SIGTERM"):
            stop.tick()
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def test_sigint_during_start_up_prints_one_line(tmp_path):
    proc = subprocess.Popen([sys.executable, str(SCRIPT), "--scenario", str(small(tmp_path)),
                             "--rrd", str(tmp_path / "s.rrd")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV)
    time.sleep(0.3)  # importing MuJoCo and dm_control
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("this machine started up and finished within 0.3 s")
    assert proc.returncode == 1
    assert err.strip().startswith("error: stopped by SIGINT") and "\n" not in err.strip()
    assert not (tmp_path / "s.rrd").exists()


def test_sigkill_leaves_the_earlier_recording_intact(tmp_path):
    rrd = tmp_path / "long.rrd"
    first = run("--scenario", small(tmp_path), "--rrd", rrd, "--quiet")
    assert first.returncode == 0
    earlier = rrd.read_bytes()
    proc = _start_long(tmp_path, rrd)
    proc.kill()
    proc.communicate(timeout=60)
    assert rrd.read_bytes() == earlier
    assert read_recording(rrd)["outcome"] == "goal"


@pytest.mark.parametrize("size", [100_000])
def test_a_failed_recording_write_keeps_the_earlier_file(tmp_path, size):
    rrd = tmp_path / "r.rrd"
    assert run("--scenario", small(tmp_path), "--rrd", rrd, "--quiet").returncode == 0
    earlier = rrd.read_bytes()

    def limit():  # a file-size limit stands in for a disk that fills up (past the
        # recording's first write: a limit below it can still hang Rerun's file writer,
        # now and then, even without the layout's own file)
        resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

    proc = subprocess.run([sys.executable, str(SCRIPT), "--scenario",
                           str(SCENARIOS / "paper_dynamic.toml"), "--rrd", str(rrd)],
                          capture_output=True, text=True, env=ENV, preexec_fn=limit, timeout=120)
    assert proc.returncode == 1
    assert re.search("could not be written|File too large", one_error_line(proc))
    assert rrd.read_bytes() == earlier and not _partial(rrd)


def _can_mount() -> bool:
    return os.geteuid() == 0 and shutil.which("mount") is not None


@pytest.mark.skipif(not _can_mount(), reason="needs root to mount a small tmpfs")
def test_a_disk_that_fills_up_mid_recording_keeps_the_earlier_file(tmp_path):
    # Rerun's file writer drops its errors: on a full disk the file was cut short, moved
    # into place over the earlier recording, and the run said nothing (exit 0)
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=150k", "tmpfs", str(disk)],
                      capture_output=True).returncode != 0:
        pytest.skip("mount refused")
    try:
        rrd = disk / "r.rrd"
        rrd.write_bytes(b"earlier recording")
        proc = run("--scenario", SCENARIOS / "paper_dynamic.toml", "--rrd", rrd)
        assert proc.returncode == 1
        assert "could not be written" in one_error_line(proc)
        assert rrd.read_bytes() == b"earlier recording"
        assert sorted(p.name for p in disk.iterdir()) == ["r.rrd"]
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# --------------------------------------------------------------------------- memory

def _peak_kib(time_limit):
    code = ("import resource, sys; sys.path.insert(0, {!r})\n"
            "from world.scenario import load_scenario\n"
            "from sim.episode import run_episode\n"
            "import dataclasses\n"
            "s = load_scenario({!r})\n"
            "s = dataclasses.replace(s, time_limit={!r})\n"
            "e = run_episode(s, seed=0)\n"
            "assert e.outcome == 'goal', e.outcome\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n".format(str(ROOT), str(SCENARIOS / "paper_dynamic.toml"), time_limit))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=ENV, timeout=300)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.strip())


def test_memory_follows_the_episode_not_the_time_limit():
    default, day = _peak_kib(120.0), _peak_kib(86400.0)
    assert day <= 1.10 * default, (default, day)


# --------------------------------------------------------------------------- inspect_rrd

@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    rrd = d / "r.rrd"
    assert run("--scenario", small(d), "--rrd", rrd, "--quiet").returncode == 0
    return rrd


def _foreign(d):
    path = d / "foreign.rrd"
    code = (f"import rerun as rr; r = rr.RecordingStream('other_app'); r.save({str(path)!r}); "
            "r.log('/meta', rr.AnyValues(scenario='x', planner='y', seed=1), static=True); "
            "r.flush(); r.disconnect()")
    subprocess.run([sys.executable, "-c", code], check=True, env=ENV)
    return path


# A cut or a join is caught by Rerun's reader (a broken frame or footer) or by the identity
# check (no whole /meta, or two of them), depending on where the chunks fall in the file.
INSPECT_CASES = [
    ("missing", lambda d, r: d / "nope.rrd", "no such file"),
    ("a directory", lambda d, r: d, "is a directory"),
    ("a FIFO", lambda d, r: _fifo(d), "not a regular file"),
    ("truncated", lambda d, r: (d / "t.rrd").write_bytes(r.read_bytes()[:len(r.read_bytes()) // 2])
     and d / "t.rrd", "not a readable recording"),
    ("another program's", lambda d, r: _foreign(d), "not a recording of this testbed"),
    ("two joined", lambda d, r: (d / "j.rrd").write_bytes(r.read_bytes() * 2) and d / "j.rrd",
     "holds 2 recordings|not a readable recording"),
    # issue 38: Rerun's reader took this one as good, with different data
    ("a byte flipped a quarter in", lambda d, r: _flipped(d, r, 0.25), "damaged|not a readable"),
]


def _flipped(d, recording, where, mask=0xFF):
    data = bytearray(recording.read_bytes())
    data[int(len(data) * where)] ^= mask
    path = d / f"flipped-{where}.rrd"
    path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize("label, make, message", INSPECT_CASES, ids=[c[0] for c in INSPECT_CASES])
def test_inspect_rejects_what_is_not_one_of_our_recordings(tmp_path, recording, label, make,
                                                           message):
    path = make(tmp_path, recording)
    with pytest.raises(RecordingError, match=message):
        read_recording(path)
    proc = run(path, script=INSPECT)
    assert proc.returncode == 2 and re.search(message, one_error_line(proc))
    assert proc.stdout == ""


def test_inspect_json_is_one_line_unless_indented(recording):
    compact = run(recording, "--json", script=INSPECT)
    assert compact.returncode == 0 and compact.stdout.count("\n") == 1
    pretty = run(recording, "--json", "--indent", "1", script=INSPECT)
    assert json.loads(pretty.stdout) == json.loads(compact.stdout)
    assert pretty.stdout.count("\n") > 100
    for wide in ("17", "100000000", "-1"):  # 10^8 spaces a line wrote without end
        proc = run(recording, "--json", "--indent", wide, script=INSPECT)
        assert proc.returncode == 2 and proc.stdout == "" and "--indent" in proc.stderr


# --------------------------------------------------------------------------- issue 38

def test_plot_never_overwrites_its_recording(tmp_path, recording):
    rec = tmp_path / "r.rrd"
    rec.write_bytes(recording.read_bytes())
    (tmp_path / "link.png").symlink_to(rec)
    os.link(rec, tmp_path / "hard.png")
    plot = ROOT / "scripts" / "plot_run.py"
    for out in (rec, tmp_path / "link.png", tmp_path / "hard.png"):
        proc = run(rec, out, script=plot)
        assert proc.returncode == 2 and "is the recording" in one_error_line(proc)
        assert rec.read_bytes() == recording.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.png", "link.png", "r.rrd"]


def test_default_recording_folder_that_is_a_file(tmp_path, monkeypatch):
    import scripts.run_dynamic as rd

    (tmp_path / "logs").write_text("a file, not a folder")
    monkeypatch.setattr(rd, "default_logs_dir", lambda: tmp_path / "logs")
    args = rd.parse_args(["--scenario", str(small(tmp_path))])
    with pytest.raises(rd.OutputPathError, match="is not a folder"):
        rd.outputs(args, "ok")
    assert (tmp_path / "logs").read_text() == "a file, not a folder"


def _closed_pipe():
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader has gone (| head -1 after its line)
    return write_end


STDOUT_CASES = [  # (label, env, stdout maker, exit code, stderr must contain)
    ("closed pipe", {}, _closed_pipe, 0, None),
    ("/dev/full", {}, lambda: os.open("/dev/full", os.O_WRONLY), 1, "No space left"),
    ("ascii stdout", {"PYTHONIOENCODING": "ascii", "LC_ALL": "C"}, None, 0, None),
]


@pytest.mark.parametrize("label, env, make_out, code, message", STDOUT_CASES,
                         ids=[c[0] for c in STDOUT_CASES])
def test_a_failing_stdout_keeps_the_outputs_and_says_so(tmp_path, label, env, make_out, code,
                                                          message):
    rrd, summary = tmp_path / "r\u00fc.rrd", tmp_path / "s.json"
    out = make_out() if make_out else subprocess.PIPE
    try:
        proc = subprocess.run([sys.executable, str(SCRIPT), "--scenario", str(small(tmp_path)),
                               "--rrd", str(rrd), "--summary", str(summary)], stdout=out,
                              stderr=subprocess.PIPE, text=True, env={**ENV, **env},
                              timeout=300)
    finally:
        if make_out:
            os.close(out)
    assert proc.returncode == code, proc.stderr
    if message:
        assert message in one_error_line(proc)
    else:
        assert proc.stderr == ""
    if label == "ascii stdout":
        assert "r\\xfc.rrd" in proc.stdout
    assert read_recording(rrd)["outcome"] == "goal"
    assert json.loads(summary.read_text())["outcome"] == "goal"
    assert not list(tmp_path.glob(".*.tmp"))
    # psomfb-inspect: the same answers
    out = make_out() if make_out else subprocess.PIPE
    try:
        proc = subprocess.run([sys.executable, str(INSPECT), str(rrd)], stdout=out,
                              stderr=subprocess.PIPE, text=True, env={**ENV, **env},
                              timeout=300)
    finally:
        if make_out:
            os.close(out)
    assert proc.returncode == code, proc.stderr
    if message:
        assert message in one_error_line(proc)
    else:
        assert proc.stderr == ""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_once_the_temporary_files_exist_leaves_only_the_earlier_files(tmp_path, sig):
    rrd, summary = tmp_path / "s.rrd", tmp_path / "s.json"
    rrd.write_bytes(b"earlier recording")
    summary.write_text("earlier summary")
    proc = subprocess.Popen([sys.executable, str(SCRIPT), "--scenario", str(small(tmp_path)),
                             "--rrd", str(rrd), "--summary", str(summary)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    deadline = time.time() + 120
    while not _partial(rrd) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.002)
    assert proc.poll() is None, "the run ended before its temporary file was seen"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the episode began before the signal arrived")
    assert proc.returncode == 1
    assert err.strip().startswith(f"error: stopped by {sig.name}") and "\n" not in err.strip()
    names = sorted(p.name for p in tmp_path.iterdir())
    if "during start-up" in err:
        assert rrd.read_bytes() == b"earlier recording"
    assert names == ["ok.toml", "s.json", "s.rrd"]


def test_a_file_size_limit_of_zero_leaves_no_temporary_file(tmp_path):
    rrd, summary = tmp_path / "z.rrd", tmp_path / "z.json"
    rrd.write_bytes(b"earlier recording")
    summary.write_text("earlier summary")

    def nothing_may_be_written():  # a disk full from the first byte
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))

    proc = subprocess.run([sys.executable, str(SCRIPT), "--scenario", str(small(tmp_path)),
                           "--rrd", str(rrd), "--summary", str(summary)], capture_output=True,
                          text=True, env=ENV, preexec_fn=nothing_may_be_written, timeout=300)
    assert proc.returncode == 1
    one_error_line(proc)
    assert rrd.read_bytes() == b"earlier recording"
    assert summary.read_text() == "earlier summary"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml", "z.json", "z.rrd"]


def test_a_damaged_recording_is_never_read_as_good(tmp_path, recording):
    # Rerun 0.47 keeps no checksum of a chunk's data (`rerun rrd verify` passes such a
    # file); the recording's last entity holds a SHA-256 of its chunks (sim.reading)
    good = json.dumps(read_recording(recording))
    refused = []
    for k in range(1, 20):
        path = _flipped(tmp_path, recording, k / 20, mask=0x01)
        try:
            back = json.dumps(read_recording(path))
        except RecordingError as error:
            assert re.search("damaged|not a readable", str(error)), (k, error)
            refused.append(path)
        else:  # a byte no data depend on (padding): the same data
            assert back == good, k
    assert refused
    proc = run(refused[0], "--json", script=INSPECT)  # and the command says so in one line
    assert proc.returncode == 2 and proc.stdout == ""
    assert re.search("damaged|not a readable", one_error_line(proc))


def test_inspect_refuses_recordings_merged_by_rerun(tmp_path, recording):
    # a second run of the same scene and seed has the same recording id: Rerun merges the
    # two into one store (with two blueprints); another seed stays a second store
    again, other = tmp_path / "again.rrd", tmp_path / "seed1.rrd"
    for path, seed in ((again, []), (other, ["--seed", "1"])):
        assert run("--scenario", small(tmp_path), *seed, "--rrd", path,
                   "--quiet").returncode == 0
    for label, parts in (("same id", [recording, again]), ("another", [recording, other])):
        merged = tmp_path / f"merged-{label}.rrd"
        with merged.open("wb") as f:
            subprocess.run([RERUN, "rrd", "merge", *map(str, parts)], stdout=f,
                           stderr=subprocess.DEVNULL, check=True)
        with pytest.raises(RecordingError, match="holds 2 recordings"):
            read_recording(merged)
        proc = run(merged, script=INSPECT)
        assert proc.returncode == 2 and "holds 2 recordings" in one_error_line(proc)
        assert proc.stdout == ""


# --------------------------------------------------------------------------- OMPL

@pytest.mark.parametrize("planner", ["ompl-rrtstar", "ompl-bitstar", "ompl-prmstar"])
def test_ompl_baselines_repeat_bit_for_bit(static_scenario, planner):
    a = run_episode(static_scenario, seed=2, planner=planner).trajectory()
    b = run_episode(static_scenario, seed=2, planner=planner).trajectory()
    assert np.array_equal(a, b)


def test_a_summary_name_of_255_bytes_is_written(tmp_path):
    # its temporary name was longer than 255 bytes: the summary was lost after the run
    summary = tmp_path / ("s" * 250 + ".json")
    proc = run("--scenario", small(tmp_path), "--no-rrd", "--summary", summary, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(summary.read_text())["outcome"] == "goal"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml", summary.name]


def test_a_scenario_file_name_that_is_not_utf8_runs_and_records(tmp_path):
    scenario = small(tmp_path)
    odd = os.fsdecode(os.fsencode(str(tmp_path)) + b"/\xff.toml")
    os.rename(scenario, odd)
    rrd = tmp_path / "r.rrd"
    proc = run("--scenario", odd, "--rrd", rrd, "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert read_recording(rrd)["outcome"] == "goal"


def test_plot_ignores_a_bogus_mplbackend_and_reports_a_full_disk(tmp_path, recording):
    png = tmp_path / "p.png"
    proc = run(recording, png, script=PLOT, env={**ENV, "MPLBACKEND": "bogus"})
    assert proc.returncode == 0 and png.read_bytes().startswith(b"\x89PNG"), proc.stderr
    umask = os.umask(0)
    os.umask(umask)
    assert png.stat().st_mode & 0o777 == 0o666 & ~umask  # not the temporary file's 0600
    earlier = png.read_bytes()

    def limit():  # a file-size limit stands in for a full disk
        resource.setrlimit(resource.RLIMIT_FSIZE, (5_000, 5_000))

    proc = run(recording, png, script=PLOT, preexec_fn=limit)
    assert proc.returncode == 1 and "cannot write" in one_error_line(proc)
    assert png.read_bytes() == earlier and sorted(p.name for p in tmp_path.iterdir()) == ["p.png"]


def test_an_output_folder_replaced_by_a_file_mid_run_is_one_error_line(tmp_path):
    # the clean-up of the temporary file met NotADirectoryError: three chained tracebacks
    out = tmp_path / "out"
    out.mkdir()
    rrd = out / "long.rrd"
    proc = _start_long(tmp_path, rrd)
    shutil.rmtree(out)
    out.write_text("a file now")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("error: ") and out.read_text() == "a file now"


def test_a_run_that_replaces_an_earlier_runs_files_says_so(tmp_path):
    # a second `make run ARGS=...` writes the same default recording: the printout says so
    # on stdout (the summary the user reads), never on stderr, and the exit code is 0
    scenario, rrd, summary = small(tmp_path), tmp_path / "r.rrd", tmp_path / "s.json"
    first = run("--scenario", scenario, "--rrd", rrd, "--summary", summary)
    assert first.returncode == 0 and first.stderr == "", first.stderr
    assert "earlier run" not in first.stdout
    assert f"recording    {rrd}\n" in first.stdout and f"summary      {summary}\n" in first.stdout
    second = run("--scenario", scenario, "--rrd", rrd, "--summary", summary)
    assert second.returncode == 0 and second.stderr == "", second.stderr
    assert f"recording    {rrd} (replaced the recording an earlier run wrote there)" \
        in second.stdout.splitlines()
    assert f"summary      {summary} (replaced the summary an earlier run wrote there)" \
        in second.stdout.splitlines()
    assert read_recording(rrd)["outcome"] == "goal"
    quiet = run("--scenario", scenario, "--rrd", rrd, "--summary", summary, "--quiet")
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == ""
