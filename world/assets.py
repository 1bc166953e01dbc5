"""Where the shipped models are: the robot's MJCF and the scenario files, checkout or wheel.

The files live in the repository's top-level ``models/`` folder. A wheel ships the same
files as package data of this package, in ``world/models/`` (``pyproject.toml`` maps the
folder there: a top-level ``models`` package would take a name too common to install).
Every module that loads the robot or a shipped scenario asks :func:`models_dir`, so that
a run finds them in a checkout, an editable install and a wheel installed anywhere.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["default_logs_dir", "models_dir", "robot_xml", "scenario_path", "scenarios_dir",
           "shipped_scenarios", "source_root"]

#: The folder holding this package and its siblings (a checkout, or ``site-packages``).
_PACKAGES_ROOT = Path(__file__).resolve().parents[1]
#: The robot's MJCF, relative to the models folder: the file that marks one.
ROBOT_FILE = "disc_robot.xml"


def source_root() -> Path | None:
    """The checkout the code runs from, when it runs from one.

    Returns:
        The folder holding the packages and the top-level ``models/`` (a checkout, or a
        copy of its packages), or None for an installed wheel.
    """
    return _PACKAGES_ROOT if (_PACKAGES_ROOT / "models" / ROBOT_FILE).is_file() else None


def models_dir() -> Path:
    """The folder of the robot's MJCF and of ``scenarios/``.

    Returns:
        The checkout's ``models/`` when the code runs from a checkout, else the installed
        package data (``world/models/``).

    Raises:
        FileNotFoundError: neither holds the robot's model (a broken install).
    """
    root = source_root()
    if root is not None:
        return root / "models"
    installed = Path(__file__).resolve().parent / "models"
    if not (installed / ROBOT_FILE).is_file():
        raise FileNotFoundError(f"the testbed's models are missing: neither "
                                f"{_PACKAGES_ROOT / 'models'} nor {installed} holds {ROBOT_FILE}")
    return installed


def robot_xml() -> Path:
    """The robot's MJCF.

    Returns:
        ``models/disc_robot.xml`` of :func:`models_dir`.
    """
    return models_dir() / ROBOT_FILE


def scenarios_dir() -> Path:
    """The folder of the shipped scenario files.

    Returns:
        ``models/scenarios`` of :func:`models_dir`.
    """
    return models_dir() / "scenarios"


def shipped_scenarios() -> list[str]:
    """The names of the shipped scenarios (``paper_dynamic``, ``paper_static``, ...).

    Returns:
        The scenario files' stems, sorted.
    """
    return sorted(p.stem for p in scenarios_dir().glob("*.toml"))


def scenario_path(text: str | Path) -> Path:
    """A ``--scenario`` value as a file: a path as given, or a shipped scenario's name.

    A value that names an existing path, or that looks like a path (a folder separator,
    a ``.toml`` suffix), is that path, whether or not it exists (loading it reports a
    missing file). A bare name such as ``paper_dynamic`` is the shipped scenario of that
    name when no such file is in the working folder.

    Args:
        text: the value given.

    Returns:
        The scenario file's path.
    """
    path = Path(text)
    if path.exists() or len(path.parts) != 1 or path.suffix == ".toml":
        return path
    shipped = scenarios_dir() / f"{path.name}.toml"
    return shipped if shipped.is_file() else path


def default_logs_dir() -> Path:
    """Where outputs go by default: the checkout's ``logs/``, or ``logs/`` of the working folder.

    Returns:
        ``<checkout>/logs`` when running from a checkout, else ``./logs`` (an installed wheel
        never writes into ``site-packages``).
    """
    root = source_root()
    return (root if root is not None else Path.cwd()) / "logs"
