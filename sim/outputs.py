"""Output files that are whole or absent: write to a temporary file, then rename."""

from __future__ import annotations

import base64
import errno
import json
import os
import stat
import sys
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the option."""


class RecordingWriteError(OSError):
    """The recording could not be written (a full disk, a file too large, ...).

    Defined here, not in :mod:`sim.recorder`, so that a caller can catch it without
    importing Rerun (the recorder re-exports it).
    """


#: Longest file name most file systems take.
NAME_MAX = 255
#: Longest path Linux takes (PATH_MAX, the terminating NUL included).
PATH_MAX = 4096

#: Every temporary file :func:`temporary_beside` made that may still exist: removed by
#: :func:`remove_temporaries` on every way out (a signal, a fault, a full disk).
TEMPORARIES: set[Path] = set()


def shown(path: str | Path) -> str:
    """A path as one printable ASCII line (non-ASCII and undecodable bytes escaped).

    Args:
        path: any path, also one holding bytes that are not UTF-8 (surrogate escapes).

    Returns:
        The text to put in a message.
    """
    return str(path).encode("unicode_escape").decode("ascii")


def program_name(command: str, script: str) -> str:
    """The program name a command's ``--help`` and ``usage:`` lines give: the one typed.

    Args:
        command: the installed console command (``psomfb-run``).
        script: the script's file name (``run_dynamic.py``).

    Returns:
        ``command`` when the process was started as it (``sys.argv[0]`` names it, with
        or without Windows' ``.exe``), else ``script`` (``python scripts/run_dynamic.py``,
        ``make run``, or a caller that imported the module).
    """
    invoked = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else ""
    return command if invoked.removesuffix(".exe") == command else script


def check_output_path(path: str | Path, option: str) -> Path:
    """Reject an output path that cannot be written as a regular file.

    Checked before anything is written: a name that is not UTF-8 (Rerun's writer takes
    UTF-8 only), a folder or file name over 255 bytes, a path over PATH_MAX, a symlink
    loop, anything existing that is not a regular file (a folder, a FIFO, a device such
    as ``/dev/stdout``), a missing or unwritable folder. A symlink is followed: the file
    it points to is what gets (atomically) replaced.

    Args:
        path: the file to be written.
        option: the command-line option that named it (for the message).

    Returns:
        The path to write (a symlink's target).

    Raises:
        OutputPathError: with a one-line reason.
    """
    p = Path(path)
    name = shown(p)

    def refuse(why: str) -> OutputPathError:
        return OutputPathError(f"{option} {name}: {why}")

    try:
        str(p).encode("utf-8")
    except UnicodeEncodeError:
        raise refuse("the file name is not valid UTF-8") from None
    raw = os.fsencode(p)
    if any(len(part) > NAME_MAX for part in raw.split(b"/")):
        raise refuse(f"file name longer than {NAME_MAX} bytes")
    if len(os.fsencode(os.path.abspath(p))) >= PATH_MAX:
        raise refuse(f"path longer than {PATH_MAX - 1} bytes")
    try:
        st = os.stat(p)  # follows symlinks
    except FileNotFoundError:
        st = None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise refuse("a symlink loop") from None
        if exc.errno == errno.ENOTDIR:
            raise refuse("a part of the path is not a folder") from None
        raise refuse(exc.strerror or str(exc)) from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise refuse("is a directory")
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise refuse("not a regular file")
    if p.is_symlink():
        try:
            p = p.resolve(strict=st is not None)
        except (OSError, RuntimeError):
            raise refuse("a symlink loop or a broken symlink") from None
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise refuse(f"folder {shown(parent)} does not exist")
    try:  # tried, not asked (os.access says yes to root in /proc or /sys)
        probe = temporary_beside(p, ".probe")
    except OSError as exc:
        raise refuse(f"folder {shown(parent)} is not writable "
                     f"({exc.strerror or exc})") from None
    probe.unlink()
    TEMPORARIES.discard(probe)
    return p


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file (through symlinks, hard links, relative paths).

    Args:
        a: a path.
        b: another path.

    Returns:
        True if writing one would overwrite the other.
    """
    try:
        return os.path.samefile(a, b)
    except OSError:
        pass
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, RuntimeError):
        return False


def print_stdout(text: str) -> int:
    """Print ``text`` and a newline on stdout, surviving a closed or failing stdout.

    A reader that closed the pipe early (``| head -1``) chose to stop reading: that is
    not a failure, stdout is pointed at /dev/null so that Python's exit flush stays
    quiet, and 0 is returned. Any other failure (``/dev/full``: no space) is one
    ``error:`` line on stderr and 1. Characters the stdout's encoding lacks (an ASCII
    locale) are printed as backslash escapes.

    Args:
        text: what to print.

    Returns:
        0 when printed or the reader had gone; 1 when the write failed.
    """
    try:
        if hasattr(sys.stdout, "reconfigure"):
            sys.stdout.reconfigure(errors="backslashreplace")
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
    except BrokenPipeError:
        _stdout_to_devnull()
        return 0
    except OSError as exc:
        _stdout_to_devnull()
        print(f"error: cannot print to stdout: {exc.strerror or exc}", file=sys.stderr)
        return 1
    return 0


def _stdout_to_devnull() -> None:
    """Point fd 1 at /dev/null so that the interpreter's exit flush cannot fail."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def remove_temporaries() -> None:
    """Delete every temporary output file not moved into place (safe in a signal handler)."""
    for tmp in list(TEMPORARIES):
        try:
            os.unlink(tmp)
        except OSError:
            pass
        TEMPORARIES.discard(tmp)


def move_into_place(partial: Path, path: Path) -> None:
    """Give a finished temporary file the usual permissions and rename it to its target.

    Args:
        partial: the complete temporary file (from :func:`temporary_beside`).
        path: the final path; whatever was there is replaced in one step.
    """
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(partial, 0o666 & ~umask)
    os.replace(partial, path)
    TEMPORARIES.discard(Path(partial))


def temporary_beside(path: Path, suffix: str = ".tmp") -> Path:
    """A fresh, unique, hidden name in the target's folder, to write before moving in.

    The name is put in :data:`TEMPORARIES` before the file is made (``O_EXCL``), so a
    signal handler that calls :func:`remove_temporaries` at any moment leaves nothing
    behind (with ``tempfile.mkstemp`` the file existed a moment before it was known).

    Args:
        path: the final file.
        suffix: the temporary name's ending (a writer may choose its format by it).

    Returns:
        The temporary path (created empty, so no other run can take it).
    """
    folder = path.parent if str(path.parent) else Path(".")
    for _ in range(100):
        tag = base64.b32encode(os.urandom(5)).decode("ascii").lower()
        tmp = folder / f".{path.name[:200]}.{tag}{suffix}"
        TEMPORARIES.add(tmp)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            TEMPORARIES.discard(tmp)
            continue
        except BaseException:
            TEMPORARIES.discard(tmp)
            raise
        os.close(fd)
        return tmp
    raise FileExistsError(errno.EEXIST, "no free temporary name", str(folder))


class StreamedRows:
    """A JSON list of number rows made block by block as it is written (never held whole).

    :func:`write_json_atomic` writes it as ``json.dumps`` would write the list of the
    blocks' rows: the same text.
    """

    def __init__(self, blocks: Callable[[], Iterable[np.ndarray]]) -> None:
        """A list whose rows are those of ``blocks()``'s arrays, in order.

        Args:
            blocks: makes the iterator of (k, w) float arrays (called once a write).
        """
        self.blocks = blocks

    def rows(self) -> list[list[float]]:
        """The whole list, in memory (for a caller that wants it)."""
        return [row for block in self.blocks() for row in np.asarray(block).tolist()]


#: The text put in a document where a :class:`StreamedRows` goes, before it is written.
_HOLE = "\x00streamed rows {}\x00"


def _rows_text(rows: StreamedRows, indent: int, level: int) -> Iterator[str]:
    """The text ``json.dumps(..., indent=indent)`` gives a list of rows at ``level``.

    Args:
        rows: the rows.
        indent: the document's indent (spaces).
        level: the nesting level of the list (1: a top-level key's value).

    Yields:
        The text in pieces, one block's rows a piece.
    """
    outer = "\n" + " " * (indent * level)
    item = "\n" + " " * (indent * (level + 1))
    inner = "\n" + " " * (indent * (level + 2))
    first = True
    for block in rows.blocks():
        values = np.asarray(block, dtype=float)
        if not len(values):
            continue
        if not np.isfinite(values).all():
            raise ValueError("Out of range float values are not JSON compliant")
        lead = "[" + item if first else "," + item
        first = False
        yield lead + ("," + item).join(
            "[" + inner + ("," + inner).join(map(float.__repr__, row)) + item + "]"
            for row in values.tolist())
    yield "[]" if first else outer + "]"


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write JSON so that the file is either the whole document or absent.

    The text is ``json.dumps(data, indent=1)`` and a newline. A value that is a
    :class:`StreamedRows` (at the top level, or in a table at the top level) is written
    block by block, as the list it stands for: a long episode's trajectories are never
    held whole, in memory or as text.

    Args:
        path: destination file.
        data: a JSON-serialisable object with finite numbers only (top-level values,
            and the values of top-level tables, may be :class:`StreamedRows`).
    """
    p = Path(path)
    streamed: list[tuple[StreamedRows, int]] = []  # the rows and their nesting level

    def holes(table: dict[str, Any], level: int) -> dict[str, Any]:
        table = dict(table)
        for key, value in table.items():
            if isinstance(value, StreamedRows):
                table[key] = _HOLE.format(len(streamed))
                streamed.append((value, level))
            elif isinstance(value, dict) and level == 1:
                table[key] = holes(value, 2)
        return table

    if isinstance(data, dict):
        data = holes(data, 1)
    text = json.dumps(data, indent=1, allow_nan=False)
    tmp = temporary_beside(p)
    try:
        with open(tmp, "w") as f:
            for i, (rows, level) in enumerate(streamed):
                hole = json.dumps(_HOLE.format(i))
                head, text = text.split(hole, 1)
                f.write(head)
                f.writelines(_rows_text(rows, 1, level))
            f.write(text)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        move_into_place(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:  # gone, or its folder replaced by a file
            pass
        TEMPORARIES.discard(tmp)
        raise
