#!/usr/bin/env python3
"""A headless screenshot of Rerun's web viewer showing a recording.

Serves the recording with ``rerun --serve-web`` (the viewer of the installed rerun-sdk),
opens it in headless Chromium (the Debian package ``chromium``, driven by Playwright:
``.venv/bin/pip install -e '.[viewer]'``) with software WebGL, waits for the viewer to load and
draw, and writes a PNG of the whole window. The recording opens with the testbed's
own layout (the map with y up, its key and the events; one plot per quantity), at the
end of the episode.

Exit codes: 0 written; 2 bad input (a file that is not a recording, a bad output
path, no Chromium, no Playwright), nothing written; 1 the viewer did not come up.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("RUST_LOG", "off")

from sim.outputs import (  # noqa: E402
    OutputPathError,
    check_output_path,
    move_into_place,
    temporary_beside,
)
from sim.reading import RecordingError, read_recording  # noqa: E402

try:  # optional: only this script needs it
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the installation
    sync_playwright = None
    PlaywrightError = RuntimeError

#: Chromium flags for WebGL without a GPU (SwiftShader, as on a headless server).
CHROMIUM_FLAGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--ignore-gpu-blocklist"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_http(url: str, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                if r.status == 200:
                    return True
        except OSError:
            time.sleep(0.3)
    return False


def _stop(server: subprocess.Popen) -> None:
    """Stop the viewer's server and everything it started.

    ``rerun`` is a Python launcher that runs the viewer binary as its child: ending the
    launcher alone left the server serving (and drawing a CPU) after the script exited,
    so the whole process group goes.
    """
    try:
        os.killpg(server.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        server.wait(timeout=10)
        time.sleep(0.5)  # the viewer's own grace, after its launcher has gone
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(server.pid, signal.SIGKILL)  # whatever of the group is left
    except ProcessLookupError:
        pass
    server.wait()


def _exit_on_sigterm(signum: int, frame: object) -> None:
    """Leave through ``finally`` (so the server is stopped) when the script is killed."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Take the screenshot; return the exit code."""
    parser = argparse.ArgumentParser(prog="viewer_screenshot.py", description=(__doc__ or "").split(
        "\n")[0])
    parser.add_argument("recording", type=Path, help="an .rrd written by run_dynamic.py")
    parser.add_argument("out", type=Path, help="the PNG to write")
    parser.add_argument("--wait", type=float, default=40.0,
                        help="seconds to let the viewer load and draw (software rendering)")
    parser.add_argument("--size", default="1600x900", help="window size, WIDTHxHEIGHT")
    parser.add_argument("--chromium", default=None, help="Chromium executable")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
        if not (320 <= width <= 8000 and 240 <= height <= 8000) or args.wait <= 0:
            raise ValueError
    except ValueError:
        print(f"error: --size {args.size!r} / --wait {args.wait:g}: want WIDTHxHEIGHT "
              "(320-8000 x 240-8000) and a positive wait", file=sys.stderr)
        return 2
    try:
        read_recording(args.recording)
        out = check_output_path(args.out, "out")
    except (RecordingError, OutputPathError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    chromium = args.chromium or shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("error: no Chromium found (apt install chromium, or --chromium PATH)",
              file=sys.stderr)
        return 2
    if sync_playwright is None:
        print("error: Playwright is not installed (.venv/bin/pip install -e '.[viewer]')",
              file=sys.stderr)
        return 2
    rerun = Path(sys.executable).with_name("rerun")
    web, grpc = _free_port(), _free_port()
    server = subprocess.Popen([str(rerun) if rerun.exists() else "rerun", "--serve-web",
                               str(args.recording), "--web-viewer-port", str(web),
                               "--port", str(grpc)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)  # its own group: see _stop
    partial = None
    try:
        if not _wait_http(f"http://127.0.0.1:{web}/", 30.0):
            print("error: the Rerun web viewer did not start", file=sys.stderr)
            return 1
        url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
               "&renderer=webgl")
        partial = temporary_beside(out, ".png")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_FLAGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url)
            page.wait_for_timeout(1000.0 * args.wait)
            page.screenshot(path=str(partial))
            browser.close()
        move_into_place(partial, out)
        partial = None
        print(f"written {out}")
        return 0
    except PlaywrightError as exc:
        print(f"error: the browser failed: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 1
    finally:
        if partial is not None:
            partial.unlink(missing_ok=True)
        _stop(server)


if __name__ == "__main__":
    sys.exit(main())
