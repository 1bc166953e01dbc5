#!/usr/bin/env python3
"""Print the episode summary recovered from a recording written by run_dynamic.py."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("RUST_LOG", "off")  # a bad file is reported here, in one line

from sim.reading import RecordingError, read_recording  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Read the recording and print its summary; return the exit code."""
    parser = argparse.ArgumentParser(prog="inspect_rrd.py", description=__doc__)
    parser.add_argument("recording", type=Path, help="an .rrd written by run_dynamic.py")
    parser.add_argument("--json", action="store_true",
                        help="print the run-summary fields as JSON (one line), trajectory "
                             "included")
    parser.add_argument("--indent", type=int, default=None, metavar="N",
                        help="with --json: pretty-print with N spaces")
    args = parser.parse_args(argv)
    try:
        s = read_recording(args.recording)
    except RecordingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(s, indent=args.indent, separators=None if args.indent else (",", ":")))
        return 0
    clear = s["min_clearance"]
    print(f"scenario       {s['scenario']}")
    print(f"planner        {s['planner']}   seed {s['seed']}")
    print(f"outcome        {s['outcome']}" + (f" ({s['reason']})" if s.get("reason") else ""))
    print(f"collisions     {s['collisions']}" + (
        f" (first at {s['first_collision_time']:.3f} s)" if s["collisions"] else ""))
    print(f"path length    {s['path_length']:.3f} m")
    print("min clearance  " + (f"{clear:.3f} m" if clear is not None else "n/a"))
    print(f"sim time       {s['sim_time']:.2f} s   ({len(s['trajectory'])} samples)")
    return 0



def entry() -> None:
    """The console command installed by ``pip install``: exit with main's code."""
    sys.exit(main())

if __name__ == "__main__":
    sys.exit(main())
