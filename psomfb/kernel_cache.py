"""Where the compiled kernels are cached, and a damaged cache entry rebuilt instead of loaded.

The testbed's kernels are ``@numba.njit(cache=True)``: numba saves each compiled kernel as
an index (``.nbi``) and object-code files (``.nbc``) and loads them on the next run. numba
trusts what it reads: a truncated, emptied, bit-flipped or swapped file ends the run with
an ``UnpicklingError``, an LLVM error or a wrong-arity ``TypeError`` (or, worse, loads
another kernel's code), and it refuses to decorate a kernel at all when no cache folder is
writable (a read-only install). This module runs before numba is imported (``psomfb``
imports it first; ``perception``, ``planners`` and ``sim`` import it before their kernels)
and uses only numba's documented ``NUMBA_CACHE_DIR`` and ``NUMBA_DISABLE_JIT`` settings:

1. Where: the user's ``NUMBA_CACHE_DIR`` if set; else numba's default beside the sources
   (``<package>/__pycache__``) when every kernel package may be written; else a per-user
   folder, ``$XDG_CACHE_HOME`` (or ``~/.cache``) ``/psomfb-testbed/<version>``; else a
   temporary folder removed at exit (the kernels compile on every run; one warning line).
2. Damage: each cache folder holds a manifest (``psomfb-kernels.json``) of its files' size,
   times, inode and SHA-256, written at the end of every run that compiled something. At
   start-up a file whose metadata match its record is trusted (one ``stat``, no read); one
   whose metadata changed is hashed and kept if its digest still matches (a copied cache);
   a file with a wrong digest, or any file when the manifest is unreadable, is deleted
   before numba reads it, so numba compiles that kernel again (numba tolerates missing
   cache files), and one ``warning:`` line on stderr says how many were removed. A file
   with no record yet (written by a run still going, or killed: numba's writes are atomic
   renames) and a folder with no manifest (a cache from before this module) are taken as
   found and recorded at exit; deleting them would make concurrent runs warn and recompile
   each other's fresh kernels. For the same reason a recorded data file that another run
   still going has rewritten whole (two runs compiling one kernel at once; every run holds
   a shared lock on ``psomfb-kernels.live`` until it exits) is kept, unless it holds
   another entry's bytes.
"""

from __future__ import annotations

import atexit
import hashlib
import io
import json
import os
import pickletools
import shutil
import stat
import sys
import tempfile
from typing import NamedTuple

try:
    import fcntl
except ImportError:  # not POSIX: the manifest is written unlocked
    fcntl = None

#: The packages whose modules hold ``cache=True`` kernels (siblings of this package).
KERNEL_PACKAGES = ("psomfb", "perception", "planners", "sim")
#: The manifest of a cache folder, and the lock its writers take.
MANIFEST = "psomfb-kernels.json"
LOCK = "psomfb-kernels.lock"
#: The file every running process holds a shared lock on (see :func:`mark_running`).
LIVE = "psomfb-kernels.live"
_SUFFIXES = (".nbi", ".nbc")
_SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class CachePlan(NamedTuple):
    """Where this process's kernels are cached.

    ``mode`` is ``"no-jit"`` (``NUMBA_DISABLE_JIT``: nothing compiled, nothing cached),
    ``"user"`` (the user's ``NUMBA_CACHE_DIR``), ``"in-tree"`` (numba's default beside the
    sources), ``"per-user"`` (the per-user folder), ``"temporary"`` (a folder removed at
    exit) or ``"numba"`` (numba was imported before this module and no ``NUMBA_CACHE_DIR``
    was set: numba's own choice stands, unchecked). ``cache_dir`` is the value
    ``NUMBA_CACHE_DIR`` gets ("" when it is left alone); ``roots`` are the folders that hold
    this project's cache files and are checked.
    """

    mode: str
    cache_dir: str
    roots: tuple[str, ...]


class _Root(NamedTuple):
    """One checked cache folder: what was found in it at start-up."""

    path: str
    seen: dict[str, tuple[int, int, int, int]]
    refresh: frozenset[str]


def _stamp(st: os.stat_result) -> tuple[int, int, int, int]:
    """The metadata a rewrite, a truncation or a swap cannot leave unchanged."""
    return (st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino)


def _writable(path: str) -> bool:
    """Whether files can be made in ``path`` (or in its nearest existing parent)."""
    while not os.path.isdir(path):
        parent = os.path.dirname(path)
        if parent == path:
            return False
        path = parent
    if os.access in os.supports_effective_ids:
        return os.access(path, os.W_OK | os.X_OK, effective_ids=True)
    return os.access(path, os.W_OK | os.X_OK)


def _version() -> str:
    """The installed testbed's version ("dev" when it runs from a source tree only)."""
    # Imported here, on the per-user path only: importing it costs 15-70 ms.
    from importlib import metadata

    try:
        return metadata.version("psomfb-testbed")
    except metadata.PackageNotFoundError:
        return "dev"


def _numba_subdir(cache_dir: str, package_dir: str) -> str:
    """The folder numba gives a package's kernels under ``NUMBA_CACHE_DIR``.

    numba names it after the source folder and the SHA-1 of its absolute path; if a
    later numba names it otherwise, the folder is not found and simply goes unchecked.
    """
    digest = hashlib.sha1(package_dir.encode()).hexdigest()
    return os.path.join(cache_dir, f"{os.path.basename(package_dir)}_{digest}")


def plan(environ: dict[str, str] | os._Environ, source_root: str = _SOURCE_ROOT,
         numba_imported: bool = False) -> CachePlan:
    """Choose where the kernels are cached (creates the per-user folder when it is chosen).

    Args:
        environ: the process environment (``NUMBA_CACHE_DIR``, ``NUMBA_DISABLE_JIT``,
            ``XDG_CACHE_HOME``, ``HOME`` are read).
        source_root: the folder holding the kernel packages.
        numba_imported: numba was imported already (it has read ``NUMBA_CACHE_DIR``).

    Returns:
        The plan; the temporary folder of mode ``"temporary"`` is made by :func:`prepare`.
    """
    packages = [os.path.join(source_root, name) for name in KERNEL_PACKAGES]
    try:
        no_jit = int(environ.get("NUMBA_DISABLE_JIT", "0") or "0") != 0
    except ValueError:
        no_jit = False
    if no_jit:
        return CachePlan("no-jit", "", ())
    user_dir = environ.get("NUMBA_CACHE_DIR", "")
    if user_dir:
        user_dir = os.path.abspath(user_dir)
        return CachePlan("user", "", tuple(_numba_subdir(user_dir, p) for p in packages))
    in_tree = tuple(os.path.join(p, "__pycache__") for p in packages)
    if all(_writable(root) for root in in_tree):
        return CachePlan("in-tree", "", in_tree)
    if numba_imported:
        return CachePlan("numba", "", ())
    base = environ.get("XDG_CACHE_HOME") or os.path.join(
        environ.get("HOME") or os.path.expanduser("~"), ".cache")
    folder = os.path.join(os.path.abspath(base), "psomfb-testbed", _version())
    try:
        os.makedirs(folder, exist_ok=True)
        usable = _writable(folder)
    except OSError:
        usable = False
    if usable:
        return CachePlan("per-user", folder, tuple(_numba_subdir(folder, p) for p in packages))
    return CachePlan("temporary", "", ())


def _read_manifest(root: str) -> dict[str, list] | None:
    """A folder's records by file name, None when its manifest is missing or unreadable."""
    try:
        with open(os.path.join(root, MANIFEST), "rb") as handle:
            data = json.loads(handle.read())
        files = data["files"]
        if data.get("schema") != 1 or not isinstance(files, dict):
            return None
        return {name: rec for name, rec in files.items()
                if isinstance(rec, list) and len(rec) == 5}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _entries(root: str) -> dict[str, os.stat_result]:
    """The cache files of a folder (not following links), by name."""
    found = {}
    try:
        with os.scandir(root) as listing:
            for entry in listing:
                if entry.name.endswith(_SUFFIXES):
                    try:
                        found[entry.name] = entry.stat(follow_symlinks=False)
                    except OSError:
                        continue
    except OSError:
        return {}
    return found


def _digest(path: str) -> tuple[tuple[int, int, int, int], str] | None:
    """The metadata and SHA-256 of one open file (None if it cannot be read)."""
    try:
        with open(path, "rb", buffering=0) as handle:
            st = os.fstat(handle.fileno())
            return _stamp(st), hashlib.file_digest(handle, "sha256").hexdigest()
    except OSError:
        return None


def _whole_pickles(path: str, count: int) -> bool:
    """Whether a cache file is ``count`` whole pickles and nothing more.

    A function's index is two pickles (numba's version, then the overloads), a data file
    one. numba rewrites an index each time it adds a compiled version, so a changed index
    is usually not damage: it is kept when its pickles are whole (walked opcode by opcode,
    nothing loaded), and removed when not.
    """
    try:
        with open(path, "rb") as handle:
            stream = io.BytesIO(handle.read())
        for _ in range(count):
            for _op in pickletools.genops(stream):
                pass
        return stream.read(1) == b""
    except (OSError, ValueError, EOFError):
        return False


def mark_running(root: str) -> bool:
    """Mark this process as a run using ``root`` until it exits; say whether another is.

    Every run holds a shared lock on the folder's ``LIVE`` file until it exits; a run that
    cannot take it exclusively for a moment knows another is going. The probe and the
    step down to the shared lock happen under the manifest's lock, so two runs starting
    together cannot both miss each other. A folder whose file system refuses ``flock``
    (or a system without ``fcntl``) never counts a run as live: the damage rules then
    stay strict. Call once per process and folder: a second call sees the first's lock.

    Args:
        root: a writable cache folder.

    Returns:
        Whether another process was running on ``root`` when this one started.
    """
    if fcntl is None:
        return False
    try:
        # O_RDONLY is enough for flock, so a LIVE file another user made still serves
        fd = os.open(os.path.join(root, LIVE), os.O_RDONLY | os.O_CREAT, 0o666)
    except OSError:
        return False
    try:
        with open(os.path.join(root, LOCK), "a") as lock:
            fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                live = False
            except BlockingIOError:
                live = True
            fcntl.flock(fd, fcntl.LOCK_SH)
    except OSError:  # flock refused, or the lock file: nothing is taken as live
        os.close(fd)
        return False
    _LIVE_FDS.append(fd)  # held until the process exits
    return live


def check(root: str, others_live: bool = False) -> tuple[_Root, int]:
    """Delete the cache files of ``root`` that do not match their records.

    Args:
        root: a cache folder.
        others_live: whether another run on ``root`` was going at start-up
            (:func:`mark_running`).

    Returns:
        What was found (for :func:`record` at exit) and how many files were deleted.
    """
    entries = _entries(root)
    if not os.path.lexists(os.path.join(root, MANIFEST)):
        # No manifest yet (a cache made before this module): adopt it, record it at exit.
        return _Root(root, {}, frozenset(entries)), 0
    manifest = _read_manifest(root)
    seen, refresh, removed = {}, set(), 0
    # A data file rewritten whole by a run still going (two runs compiling the same
    # kernel at once, as on a fresh install under pytest -n or a bench's workers) is that
    # run's, recorded at its exit; with no other run going, or holding another entry's
    # bytes, it is damage.
    recorded = frozenset(rec[4] for rec in (manifest or {}).values()
                         if isinstance(rec[4], str))
    for name, st in entries.items():
        path = os.path.join(root, name)
        entry = manifest.get(name) if manifest is not None else None
        if entry is None and manifest is not None and stat.S_ISREG(st.st_mode):
            # No record: written by a run that has not ended (or was killed; numba writes
            # by atomic rename, so the file is whole). Taken as found, recorded at exit.
            seen[name] = _stamp(st)
            refresh.add(name)
            continue
        if entry is not None and stat.S_ISREG(st.st_mode):
            if tuple(entry[:4]) == _stamp(st):
                seen[name] = _stamp(st)
                continue
            read = _digest(path)  # moved or copied: the content decides
            if read is not None and (
                    read[1] == entry[4]
                    or (name.endswith(".nbi") and _whole_pickles(path, 2))
                    or (others_live and read[1] not in recorded and name.endswith(".nbc")
                        and _whole_pickles(path, 1))):
                seen[name] = read[0]
                refresh.add(name)
                continue
        try:
            os.unlink(path)
            removed += 1
        except FileNotFoundError:
            continue
        except OSError:
            seen[name] = _stamp(st)
    if manifest is None:
        refresh.add(MANIFEST)  # rewrite the unreadable manifest at exit
    return _Root(root, seen, frozenset(refresh)), removed


def record(found: _Root) -> None:
    """Record, at exit, the files of a cache folder written or re-verified during the run.

    Args:
        found: what :func:`check` found in the folder at start-up.
    """
    now = _entries(found.path)
    changed = [name for name, st in now.items()
               if name in found.refresh or found.seen.get(name) != _stamp(st)]
    if not changed and MANIFEST not in found.refresh:
        return
    try:
        with open(os.path.join(found.path, LOCK), "a") as lock:
            if fcntl is not None:
                fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
            files = _read_manifest(found.path) or {}
            for name in changed:
                read = _digest(os.path.join(found.path, name))
                if read is not None:
                    files[name] = [*read[0], read[1]]
            files = {name: rec for name, rec in files.items() if name in now}
            handle = tempfile.NamedTemporaryFile(
                "w", dir=found.path, prefix=".psomfb-kernels.", suffix=".tmp", delete=False)
            with handle:
                json.dump({"schema": 1, "files": files}, handle)
            os.replace(handle.name, os.path.join(found.path, MANIFEST))
    except OSError:
        return  # a cache is a cache: next start-up re-checks what could not be recorded


_PLAN: CachePlan | None = None
_LIVE_FDS: list[int] = []


def prepare() -> CachePlan:
    """Choose the cache folder, delete damaged entries and arrange the manifests' update.

    Runs once per process (later calls return the first plan). Must run before numba is
    imported to move the cache (numba reads ``NUMBA_CACHE_DIR`` when it is imported).

    Returns:
        The plan in force.
    """
    global _PLAN
    if _PLAN is not None:
        return _PLAN
    chosen = plan(os.environ, numba_imported="numba" in sys.modules)
    if chosen.mode == "temporary":
        folder = tempfile.mkdtemp(prefix="psomfb-kernels-")
        atexit.register(shutil.rmtree, folder, True)
        chosen = CachePlan("temporary", folder, ())
        sys.stderr.write("warning: kernel cache: no writable cache folder (the package is "
                         "read-only and so is ~/.cache); kernels compile on every run "
                         "(set NUMBA_CACHE_DIR)\n")
    if chosen.cache_dir:
        os.environ["NUMBA_CACHE_DIR"] = chosen.cache_dir
    removed, found = 0, []
    for root in chosen.roots:
        if os.path.isdir(root) and _writable(root):
            checked, gone = check(root, others_live=mark_running(root))
            found.append(checked)
            removed += gone
        else:
            found.append(_Root(root, {}, frozenset()))
    if removed:
        sys.stderr.write(f"warning: kernel cache: {removed} damaged compiled-kernel "
                         f"file{'s' if removed != 1 else ''} removed; compiling "
                         f"{'them' if removed != 1 else 'it'} again\n")
    for checked in found:
        atexit.register(record, checked)
    _PLAN = chosen
    return chosen
