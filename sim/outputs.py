"""Output files that are whole or absent: write to a temporary file, then rename."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the option."""


def check_output_path(path: str | Path, option: str) -> Path:
    """Reject an output path whose folder is missing or that names a folder.

    Args:
        path: the file to be written.
        option: the command-line option that named it (for the message).

    Returns:
        The path.

    Raises:
        OutputPathError: with a one-line reason.
    """
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"{option} {p}: is a directory")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputPathError(f"{option} {p}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputPathError(f"{option} {p}: folder {parent} is not writable")
    return p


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
