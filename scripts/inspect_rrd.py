#!/usr/bin/env python3
"""Print the episode summary recovered from a recording written by run_dynamic.py."""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("RUST_LOG", "off")  # a bad file is reported here, in one line

from sim.outputs import print_stdout, program_name  # noqa: E402
from sim.reading import RecordingError, UnverifiedRecording, read_recording  # noqa: E402

#: The widest ``--indent``.
MAX_INDENT = 16


def main(argv: list[str] | None = None) -> int:
    """Read the recording and print its summary; return the exit code."""
    parser = argparse.ArgumentParser(prog=program_name("psomfb-inspect", "inspect_rrd.py"),
                                     description=__doc__ or "")
    parser.add_argument("recording", type=Path, help="an .rrd written by run_dynamic.py")
    parser.add_argument("--json", action="store_true",
                        help="print the run-summary fields as JSON (one line), trajectory "
                             "included")
    parser.add_argument("--indent", type=int, default=None, metavar="N",
                        help=f"with --json: pretty-print with N spaces (0 to {MAX_INDENT})")
    args = parser.parse_args(argv)
    if args.indent is not None and not 0 <= args.indent <= MAX_INDENT:
        # (a huge one wrote without end: 10^8 spaces a line)
        parser.error(f"argument --indent: must be in 0 to {MAX_INDENT}, got {args.indent}")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UnverifiedRecording)
            s = read_recording(args.recording)
    except RecordingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for warning in caught:
        if issubclass(warning.category, UnverifiedRecording):
            print(f"warning: {warning.message}", file=sys.stderr)
    # print_stdout: a reader that closed the pipe early (| head -1) is exit 0, a
    # failing stdout (/dev/full) one error line and exit 1, an ASCII stdout gets escapes
    if args.json:
        return print_stdout(json.dumps(s, indent=args.indent,
                                       separators=None if args.indent else (",", ":")))
    clear = s["min_clearance"]
    return print_stdout("\n".join([
        f"scenario       {s['scenario']}",
        f"planner        {s['planner']}   seed {s['seed']}",
        f"perception     {s.get('perception', 'n/a')}   profile {s.get('profile', 'n/a')}",
        f"outcome        {s['outcome']}" + (f" ({s['reason']})" if s.get("reason") else ""),
        f"collisions     {s['collisions']}" + (
            f" (first at {s['first_collision_time']:.3f} s)" if s["collisions"] else ""),
        f"path length    {s['path_length']:.3f} m",
        "min clearance  " + (f"{clear:.3f} m" if clear is not None else "n/a"),
        f"sim time       {s['sim_time']:.2f} s   ({len(s['trajectory'])} samples"
        + (f", every {s['decimate']}th physics step: --rrd-decimate {s['decimate']})"
           if s.get("decimate") else ")"),
    ]))



def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    sys.exit(main())

if __name__ == "__main__":
    sys.exit(main())
