"""Where things live: the files shipped in the package, and the user's robot folder.

Shipped files (the default robot, the jig, the trots and the shipped gaits) are
package data, read through :mod:`importlib.resources`, so an installed package
works from any folder. What the user makes (calibrations, the gait store) lives
in a *robot folder* the user owns, never inside the installed package. The robot
description is, first match wins:

1. ``--robot PATH``: that file (or ``PATH/robot.yaml`` for a folder);
2. else ``./robot.yaml`` when the current folder has one (``firmware-tools init DIR``
   makes such a folder);
3. else ``$FIRMWARE_TOOLS_ROBOT`` (a file, or a robot folder);
4. else the per-user data folder (``platformdirs``, e.g. ``~/.local/share/firmware-tools``,
   honouring ``$XDG_DATA_HOME``): its ``robot.yaml`` if there is one, else the packaged
   default robot, whose state goes to that per-user folder.

The robot folder is the description's folder (the per-user folder for the packaged
default); its ``jig.yaml``, when there is one, replaces the packaged jig.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from firmware_tools.io.errors import FileFormatError

ROBOT_FILE = "robot.yaml"
JIG_FILE = "jig.yaml"
ENV_ROBOT = "FIRMWARE_TOOLS_ROBOT"


def packaged(name: str) -> Path:
    """A file shipped in ``firmware_tools/data`` (robot.yaml, jig.yaml, trot-sprint.yaml, ...)."""
    return Path(str(resources.files("firmware_tools") / "data" / name))


def packaged_gait(name: str) -> Path:
    """A shipped gait by name: ``trot-sprint``, ``sprint``, ``rotation``, ..."""
    return packaged(f"{name}.yaml")


def is_packaged(path: Path | None) -> bool:
    """True for a file inside the installed package's data folder."""
    if path is None:
        return False
    try:
        return Path(path).resolve().parent == packaged(ROBOT_FILE).resolve().parent
    except OSError:
        return False


def user_folder() -> Path:
    """The per-user robot folder (platformdirs' user data folder for firmware-tools)."""
    import platformdirs

    return Path(platformdirs.user_data_dir("firmware-tools", appauthor=False))


def _description(path: str | os.PathLike[str]) -> Path:
    """A robot description path as given; a folder means the ``robot.yaml`` in it."""
    p = Path(path)
    return p / ROBOT_FILE if p.is_dir() else p


def robot_file(explicit: str | os.PathLike[str] | None = None) -> Path:
    """The robot description to use (see the module docstring for the order). The file may
    not exist: the reader then says "no such file", naming it."""
    if explicit:
        return _description(explicit)
    here = Path.cwd() / ROBOT_FILE
    if here.is_file():
        return here
    env = os.environ.get(ENV_ROBOT)
    if env:
        return _description(env)
    mine = user_folder() / ROBOT_FILE
    if mine.is_file():
        return mine
    return packaged(ROBOT_FILE)


def robot_folder(source: Path | None) -> Path:
    """Where a robot's calibrations and gait store live: beside its description, or the
    per-user folder for the packaged default (never inside the installed package)."""
    if source is None or is_packaged(source):
        return user_folder()
    return Path(source).resolve().parent


def jig_file(source: Path | None) -> Path:
    """The calibration jig of the robot described by ``source``: its robot folder's
    ``jig.yaml`` when there is one (``firmware-tools init`` writes it), else the packaged jig."""
    mine = robot_folder(source) / JIG_FILE
    return mine if mine.is_file() else packaged(JIG_FILE)


def packaged_gaits() -> list[str]:
    """Names of the gaits shipped in the package (``trot-sprint``, ``sprint``, ...)."""
    folder = packaged(ROBOT_FILE).parent
    return sorted(p.stem for p in folder.glob("*.yaml")
                  if not p.stem.startswith(("robot", "jig")))  # robots and jigs are not gaits


def gait_file(arg: str | os.PathLike[str]) -> Path:
    """A gait argument as a file: a shipped gait's name (``sprint``, ``trot-rotation``, ...)
    means the shipped gait, anything with a suffix or a folder (``./sprint``,
    ``my.yaml``) a file, as ``run NAME`` means the store's gait: a file of that name in
    the current folder never takes its place. Another bare name is a file when there is
    one; when there is none, the error lists the shipped gaits (``evaluate nosuch``)."""
    p = Path(arg)
    if p.suffix or len(p.parts) > 1 or str(arg).startswith("."):
        return p
    shipped = packaged_gaits()
    if str(arg) in shipped:
        return packaged_gait(str(arg))
    if not os.path.lexists(p):
        raise FileFormatError(p, None, f"no such file, and no shipped gait of that name "
                              f"(shipped: {', '.join(shipped)}); give a gait file or one of "
                              "those names")
    return p
