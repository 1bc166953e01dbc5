"""Output files that are whole or absent: write to a temporary file, then rename."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the option."""


class RecordingWriteError(OSError):
    """The recording could not be written (a full disk, a file too large, ...).

    Defined here, not in :mod:`sim.recorder`, so that a caller can catch it without
    importing Rerun (the recorder re-exports it).
    """


#: Longest file name most file systems take.
NAME_MAX = 255


def check_output_path(path: str | Path, option: str) -> Path:
    """Reject an output path that cannot be written as a regular file.

    A symlink is followed: the file it points to is what gets (atomically) replaced.

    Args:
        path: the file to be written.
        option: the command-line option that named it (for the message).

    Returns:
        The path to write (a symlink's target).

    Raises:
        OutputPathError: with a one-line reason.
    """
    p = Path(path)
    shown = str(p).encode("unicode_escape").decode("ascii")
    if len(os.fsencode(p.name)) > NAME_MAX:
        raise OutputPathError(f"{option} {shown}: file name longer than {NAME_MAX} bytes")
    if p.is_symlink():
        p = p.resolve()
    if p.is_dir():
        raise OutputPathError(f"{option} {shown}: is a directory")
    if p.exists() and not p.is_file():
        raise OutputPathError(f"{option} {shown}: not a regular file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"{option} {shown}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputPathError(f"{option} {shown}: folder {parent} is not writable")
    return p


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file (through symlinks and relative paths).

    Args:
        a: a path.
        b: another path.

    Returns:
        True if writing one would overwrite the other.
    """
    a, b = Path(a), Path(b)
    if a.exists() and b.exists():
        return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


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


def temporary_beside(path: Path, suffix: str = ".tmp") -> Path:
    """A fresh, unique, hidden name in the target's folder, to write before moving in.

    Args:
        path: the final file.
        suffix: the temporary name's ending (a writer may choose its format by it).

    Returns:
        The temporary path (created empty, so no other run can take it).
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name[:200]}.", suffix=suffix,
                               dir=path.parent or ".")
    os.close(fd)
    return Path(tmp)


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write JSON so that the file is either the whole document or absent.

    Args:
        path: destination file.
        data: a JSON-serialisable object with finite numbers only.
    """
    p = Path(path)
    text = json.dumps(data, indent=1, allow_nan=False)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent or ".")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
