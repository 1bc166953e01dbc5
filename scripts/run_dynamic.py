#!/usr/bin/env python3
"""Run one closed-loop episode of the PSO-MFB planner in MuJoCo, headless.

With no options it runs the paper's dynamic scene (models/scenarios/paper_dynamic.toml),
records it to logs/<scenario name>.rrd and prints a short summary. See CONTRACT.md
section 2 for the options, section 3 for the summary and section 4 for exit codes.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING


def _stopped_during_startup(signum: int, frame: object) -> None:
    """A signal before the episode has begun: nothing written yet, one line, exit 1.

    The outputs' temporary files, if already made, are removed first (sim.outputs
    registers each one; the module is imported only once the handler is needed).
    """
    outputs_module = sys.modules.get("sim.outputs")
    if outputs_module is not None:
        outputs_module.remove_temporaries()
    os.write(2, f"error: stopped by {signal.Signals(signum).name} during start-up; "
                f"nothing written\n".encode())
    os._exit(1)


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
# Importing MuJoCo and dm_control takes a while: a signal meanwhile ends the run cleanly.
_PREVIOUS = {sig: signal.signal(sig, _stopped_during_startup) for sig in STOP_SIGNALS}

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
if os.getcwd() not in sys.path:  # a plug-in planner's module:Class from the folder run in
    sys.path.append(os.getcwd())  # (docs/custom_planner.md), after the testbed's packages
os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("RUST_LOG", "off")  # failures are reported here, in one line
# MuJoCo picks its OpenGL backend when imported: EGL renders headless (Mesa) for --video;
# without it nothing is rendered, so whatever MUJOCO_GL says (a name MuJoCo does not
# know ended the import in a traceback; glfw warned of a missing display) does not apply.
VIDEO = any(a == "--video" or a.startswith("--video=") for a in sys.argv[1:])
os.environ["MUJOCO_GL"] = "egl" if VIDEO else "disable"
THREADS = os.environ.get("NUMBA_NUM_THREADS")  # numba refuses a bad one with a traceback
if THREADS is not None and not (THREADS.strip().isdigit() and int(THREADS) >= 1):
    os.write(2, f"error: NUMBA_NUM_THREADS={THREADS!r}: must be a whole number >= 1\n"
             .encode("ascii", "backslashreplace"))
    os._exit(2)

from planners.registry import (  # noqa: E402
    PERCEPTIONS,
    PLANNER_CHOICES,
    PlannerError,
    resolve,
)
from sim.episode import run_loop, start_episode  # noqa: E402
from sim.outputs import (  # noqa: E402
    OutputPathError,
    RecordingWriteError,
    check_output_path,
    print_stdout,
    program_name,
    remove_temporaries,
    same_file,
    shown,
    write_json_atomic,
)
from sim.video import Listeners, VideoRecorder  # noqa: E402
from world.assets import default_logs_dir, scenario_path, scenarios_dir  # noqa: E402
from world.realism import PROFILES  # noqa: E402
from world.scenario import (  # noqa: E402
    MAX_SEED,
    SENSING_MODES,
    Scenario,
    ScenarioError,
    load_scenario,
)

if TYPE_CHECKING:  # imported when a recording is asked for (Rerun's import takes 0.4 s)
    from sim.recorder import RerunRecorder

DEFAULT_SCENARIO = scenarios_dir() / "paper_dynamic.toml"


def seed_type(text: str) -> int:
    """A planner seed: an integer in [0, 2**63 - 1] (``world.scenario.MAX_SEED``).

    Args:
        text: the flag's value.

    Returns:
        The seed.
    """
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid seed {text[:40]!r}: not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"invalid seed {text[:40]!r}: must be in [0, 2**63 - 1]")
    return value


def trajectory_choice(text: str) -> str:
    """The ``--summary-trajectory`` choice: ``full``, ``none`` or ``every:N`` (N >= 1).

    Args:
        text: the flag's value.

    Returns:
        ``"full"``, ``"none"`` or ``"every:N"`` (``every:1`` is ``full``).

    Raises:
        ValueError: any other value (the message says what is allowed).
    """
    if text in ("full", "none"):
        return text
    head, _, count = text.partition(":")
    if head == "every" and count.isdigit() and count.isascii() and len(count) <= 9:
        n = int(count)
        if n >= 1:
            return "full" if n == 1 else f"every:{n}"
    raise ValueError(f"invalid value {shown(text[:40])!r}: full, none or every:N with N a "
                     f"whole number from 1 to 999999999")


def summary_every(choice: str) -> int:
    """Physics steps between trajectory samples of a ``--summary-trajectory`` choice (0: none).

    Args:
        choice: a value of :func:`trajectory_choice`.

    Returns:
        1 for ``full``, N for ``every:N``, 0 for ``none``.
    """
    if choice == "none":
        return 0
    return int(choice.partition(":")[2] or 1)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line of CONTRACT.md section 2."""
    parser = argparse.ArgumentParser(prog=program_name("psomfb-run", "run_dynamic.py"),
                                     description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--scenario", type=scenario_path, default=DEFAULT_SCENARIO,
                        help="scenario file, or a shipped scenario's name (paper_dynamic, "
                             "paper_static; default: the paper's dynamic scene)")
    parser.add_argument("--seed", type=seed_type, help="planner seed (overrides the file)")
    parser.add_argument("--planner", choices=PLANNER_CHOICES,
                        help="overrides [planner].algorithm; also module:Class, a planner "
                             "of your own (docs/custom_planner.md)")
    parser.add_argument("--sensing", choices=SENSING_MODES,
                        help="Vs from MuJoCo's rangefinders (default) or the paper's "
                             "geometric virtual sensors")
    parser.add_argument("--perception", choices=PERCEPTIONS,
                        help="what the planner knows without sensing it (overrides "
                             "[perception] prior): static (default), all, none")
    parser.add_argument("--profile", choices=PROFILES,
                        help="realism preset (overrides the file's profile; keys the file "
                             "sets explicitly still win): ideal (default), realistic")
    parser.add_argument("--rrd", type=Path, help="Rerun recording (default logs/<name>.rrd)")
    parser.add_argument("--no-rrd", action="store_true", help="write no recording")
    parser.add_argument("--rrd-decimate", type=int, default=1, metavar="N",
                        help="thin the recording: the rays, the swarm's candidates and the "
                             "per-tick signals every N control ticks, the per-step entities "
                             "(/world/robot, /robot/state, /plots/clearance) every N physics "
                             "steps and the last (default 1: everything, the trajectory every "
                             "step); decisions and events stay whole")
    parser.add_argument("--summary", type=Path, help="write the run summary as JSON")
    parser.add_argument("--summary-trajectory", default="full",
                        metavar="{full,none,every:N}",
                        help="the summary's per-step trajectory: full (default: every "
                             "physics step), none (left out), every:N (every N-th physics "
                             "step and the last); a non-default choice is named in the "
                             "summary's trajectory_sampling field")
    parser.add_argument("--video", type=Path, metavar="PATH.mp4",
                        help="render the episode to an MP4 (MuJoCo's renderer, headless EGL)")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    args = parser.parse_args(argv)
    if args.rrd is not None and args.no_rrd:
        parser.error("--rrd and --no-rrd cannot be used together")
    if args.rrd_decimate < 1:
        parser.error("--rrd-decimate must be >= 1")
    return args


def fail(message: str, code: int = 2) -> int:
    """Print one error line and return the exit code."""
    print(f"error: {message}", file=sys.stderr)
    return code


def speed_text(factor: float) -> str:
    """A real-time factor as a person reads it: two significant digits, never ``0x``.

    Args:
        factor: simulated seconds per wall-clock second (> 0).

    Returns:
        ``"32x"``, ``"2.1x"``, ``"0.42x"``, ``"0.0031x"``.
    """
    if factor >= 9.95:
        return f"{factor:.0f}x"
    if factor >= 0.995:
        return f"{factor:.1f}x"
    return f"{factor:.2g}x"


#: Compiling shorter than this (s) is not worth a line of the printout.
COMPILE_NOTE = 0.05


def human_summary(summary: dict, rrd: Path | None, video_path: Path | None = None,
                  summary_path: Path | None = None, replaced: frozenset[Path] = frozenset()
                  ) -> str:
    """The lines a run prints for a person (docs/outputs.md has an example).

    Args:
        summary: the run summary (docs/summary.md).
        rrd: the recording written, or None (``--no-rrd``).
        video_path: the video written, if any.
        summary_path: the summary file written, if any.
        replaced: those of the outputs that replaced a file of an earlier run.

    Returns:
        The text, without a final newline.
    """
    rtf = summary.get("real_time_factor")
    clear = summary["min_clearance"]
    length, to_goal = summary["path_length"], summary["length_to_goal"]
    wall, sim_time = summary["wall_time"], summary["sim_time"]
    compiling = summary.get("compile_time", 0.0)

    def written(label: str, path: Path, what: str) -> str:
        return f"{label:<12} {path}" + (f" (replaced the {what} an earlier run wrote there)"
                                        if path in replaced else "")

    lines = [
        f"{summary['scenario']}  planner {summary['planner']}  seed {summary['seed']}  "
        f"sensing {summary['sensing']}  perception {summary['perception']}  "
        f"profile {summary['profile']}",
        f"outcome      {summary['outcome']}" + (f" ({summary['reason']})"
                                                 if summary["reason"] else ""),
        # path_length: driven; length_to_goal: plus the straight rest to the goal, the
        # figure of the README's and docs/results.md's tables
        f"path length  {length:.3f} m driven   length to goal {to_goal:.3f} m "
        f"(+ {to_goal - length:.3f} m left to the goal: the tables' figure)",
        (f"wall time    {wall:.3f} s for {sim_time:.2f} s simulated ({speed_text(rtf)} real "
         f"time), planning {summary['planning_time']:.3f} s") if rtf
        else f"wall time    {wall:.3f} s for {sim_time:.2f} s simulated",
        f"clearance    min {clear:.3f} m   collisions {summary['collisions']}"
        if clear is not None else f"collisions   {summary['collisions']}",
    ]
    if compiling >= COMPILE_NOTE:
        # numba compiling the kernels on their first use (a fresh install's first run)
        note = f"compiling    {compiling:.1f} s of the wall time (kernels' first use, now cached)"
        if rtf and wall - compiling > 0:
            note += f": {speed_text(sim_time / (wall - compiling))} real time without it"
        lines.insert(4, note)
    if summary.get("contact_time"):
        lines.append(f"contact      {summary['contact_time']:.3f} s in contact, max "
                     f"penetration {summary['max_penetration'] * 1000:.1f} mm, peak force "
                     f"{summary['peak_contact_force']:.1f} N")
    tracking = summary.get("tracking")
    if tracking and tracking["obstacles_in_range"]:
        delay = tracking["detection_delay_mean"]
        pos = tracking["position_error_mean"]
        lines.append(f"tracking     {tracking['detected']} of {tracking['obstacles_in_range']} "
                     f"unmapped obstacles seen"
                     + (f", delay {delay:.2f} s" if delay is not None else "")
                     + (f", position error {pos:.3f} m" if pos is not None else ""))
    lines.append(written("recording", rrd, "recording") if rrd
                 else "recording    none (--no-rrd)")
    if summary_path is not None:
        lines.append(written("summary", summary_path, "summary"))
    if video_path is not None:
        lines.append(written("video", video_path, "video"))
    return "\n".join(lines)


class Stopped(BaseException):
    """SIGINT, SIGTERM or SIGHUP arrived while the episode ran."""


class StopAtTick:
    """A stop signal's flag: the episode stops at the next control tick.

    A handler that raised would raise wherever the interpreter happens to be, also
    while a compiled kernel hands back its result (numba then reports a SystemError);
    the handler only notes the signal, and the tick listener raises :class:`Stopped`.
    """

    def __init__(self) -> None:
        self.signal: str | None = None

    def handler(self, signum: int, frame: object) -> None:
        """Note the signal; further ones are ignored while the outputs are closed."""
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        self.signal = signal.Signals(signum).name

    def tick(self, *args: object) -> None:
        """Raise :class:`Stopped` if a stop signal has arrived (a tick listener)."""
        if self.signal is not None:
            raise Stopped(self.signal)


def outputs(args: argparse.Namespace, scenario_name: str
            ) -> tuple[Path | None, Path | None, Path | None]:
    """The recording, summary and video paths, checked: writable regular files, distinct.

    Raises:
        OutputPathError: naming the option and what is wrong.
    """
    rrd: Path | None = None
    if not args.no_rrd:
        if args.rrd is None:
            logs = default_logs_dir()  # the checkout's logs/, else ./logs (installed)
            if not logs.is_dir():
                if logs.exists() or logs.is_symlink():
                    raise OutputPathError(f"--rrd (default) {shown(logs)}: exists and is not "
                                          f"a folder (give --rrd PATH or --no-rrd)")
                try:
                    logs.mkdir()
                except OSError as exc:
                    raise OutputPathError(f"--rrd (default) {shown(logs)}: cannot make the "
                                          f"folder ({exc.strerror or exc})") from None
            rrd = check_output_path(logs / f"{scenario_name}.rrd", "--rrd (default)")
        else:
            rrd = check_output_path(args.rrd, "--rrd")
    summary = None if args.summary is None else check_output_path(args.summary, "--summary")
    video = None if args.video is None else check_output_path(args.video, "--video")
    if video is not None and video.suffix.lower() != ".mp4":
        raise OutputPathError(f"--video {shown(video)}: must end in .mp4")
    named = [(p, o) for p, o in ((rrd, "--rrd"), (summary, "--summary"), (video, "--video"))
             if p is not None]
    for path, option in named:
        if same_file(path, args.scenario):
            raise OutputPathError(f"{option} {shown(path)}: is the scenario file")
    for i, (a, oa) in enumerate(named):
        for b, ob in named[i + 1:]:
            if same_file(a, b):
                raise OutputPathError(f"{oa} and {ob} name the same file {shown(a)}")
    return rrd, summary, video


def main(argv: list[str] | None = None) -> int:
    """Run the episode; return the exit code."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _stopped_during_startup)
    args = parse_args(argv)
    if args.quiet:
        warnings.simplefilter("ignore")
        np.seterr(all="ignore")
    try:  # checked here, not by argparse: one error line, as for a bad scenario
        args.summary_trajectory = trajectory_choice(args.summary_trajectory)
    except ValueError as exc:
        return fail(f"--summary-trajectory: {exc}")
    try:
        if args.planner is not None:
            resolve(args.planner)  # a plug-in's module imported, its class checked
        scenario = load_scenario(args.scenario)
        rrd, summary_path, video_path = outputs(args, scenario.name)
    except (PlannerError, ScenarioError, OutputPathError) as exc:
        return fail(str(exc))
    try:
        return _run(args, scenario, rrd, summary_path, video_path)
    except PlannerError as exc:  # a plug-in that raised, or built no Navigator
        return fail(str(exc))
    finally:  # every way out: no temporary file is left beside a target
        remove_temporaries()


def _close_incomplete(recorder: RerunRecorder, fault: str) -> str:
    """Close the recording of an episode that did not finish, as far as it can be written.

    Args:
        recorder: the run's recorder.
        fault: what cut the episode short.

    Returns:
        "" when the recording was written, else what became of it (for the error line).
    """
    try:
        recorder.close(None, fault)
    except (RecordingWriteError, OSError) as exc:  # its folder gone, a full disk
        recorder.discard()
        return f"; {exc}"
    return ""


def _run(args: argparse.Namespace, scenario: Scenario, rrd: Path | None,
         summary_path: Path | None, video_path: Path | None) -> int:
    """Run the checked episode and write its outputs; return the exit code."""
    scenario = scenario.with_planner(profile=args.profile)
    episode = start_episode(scenario, args.seed, args.planner, args.sensing,
                            args.perception)
    recorder = video = None
    try:
        if rrd is not None:
            # imported here, not at the top: Rerun (with pyarrow and pandas) takes ~0.8 s
            # to import, and a --no-rrd run never needs it
            from sim.recorder import RerunRecorder

            recorder = RerunRecorder(rrd, episode, decimate=args.rrd_decimate)
        if video_path is not None:
            video = VideoRecorder(video_path, episode)
        stop = StopAtTick()
        for sig in STOP_SIGNALS:
            signal.signal(sig, stop.handler)
        run_loop(episode, Listeners(recorder, video, stop))
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        stop.tick()  # a signal during the last tick stops the run all the same
        # the files of an earlier run these outputs replace (said in the printout)
        replaced = frozenset(p for p in (rrd, summary_path, video_path)
                             if p is not None and p.exists())
        # the figures; the trajectory streamed from the episode's samples when written
        every = summary_every(args.summary_trajectory)
        summary = episode.summary(trajectory="stream" if every else False, every=max(every, 1))
        if args.summary_trajectory != "full":
            summary["trajectory_sampling"] = args.summary_trajectory
        if video is not None:
            video.close()
            video = None
        try:
            if recorder is not None:
                recorder.close(summary)
        finally:
            if summary_path is not None:
                write_json_atomic(summary_path, summary)
    except Stopped as exc:
        if video is not None:
            video.discard()
        where = ""
        if recorder is not None:
            lost = _close_incomplete(recorder, f"stopped by {exc}")
            where = lost or f"; the recording {rrd} holds the episode up to here"
        return fail(f"stopped by {exc} at t = {episode.task.log.times[-1]:.2f} s{where}", 1)
    except RecordingWriteError as exc:  # the earlier recording at the path stays as it was
        recorder.discard()
        kept = "; the summary was written" if summary_path is not None else ""
        return fail(f"{exc}{kept}", 1)
    except OSError as exc:  # a full disk, a vanished folder: the earlier files stay
        if recorder is not None:
            recorder.discard()
        return fail(f"cannot write the outputs: {exc.strerror or exc}", 1)
    except Exception as exc:  # an internal fault: keep what was recorded
        if video is not None:
            video.discard()
        lost = "" if recorder is None else _close_incomplete(recorder, f"internal fault: {exc!r}")
        return fail(f"internal fault: {exc!r}{lost}", 1)
    if not args.quiet:
        # the outputs are written: a reader that closed the pipe early is no failure
        # (exit 0), a stdout that fails otherwise (/dev/full) is exit 1 (docs/outputs.md)
        return print_stdout(human_summary(summary, rrd, video_path, summary_path, replaced))
    return 0



def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    sys.exit(main())

if __name__ == "__main__":
    sys.exit(main())
else:  # imported as a library (or by the psomfb-run entry point, which calls main())
    for _sig, _handler in _PREVIOUS.items():
        signal.signal(_sig, _handler)
