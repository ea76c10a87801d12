"""Where the package's data files are, in a source checkout and in an installed wheel.

In the repository the MJCF lives in ``models/`` and the scenarios in ``scenarios/`` at the top
level; an installed wheel carries them as the folders ``ssmr_mj/models`` and ``ssmr_mj/scenarios``
beside this module (see ``[tool.setuptools.package-dir]`` in pyproject.toml).
"""

from __future__ import annotations

from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def _data_dir(name: str) -> Path:
    repo_dir = _REPO / name
    if (_REPO / "pyproject.toml").is_file() and repo_dir.is_dir():  # a source checkout
        return repo_dir
    # an installed wheel: the data folders sit beside this module (ssmr_mj/models, .../scenarios)
    return Path(__file__).resolve().parent / name


def models_dir() -> Path:
    """The folder that holds ``mms/`` (the robot model and its scenes)."""
    return _data_dir("models")


def scenarios_dir() -> Path:
    """The folder that holds the built-in scenario files."""
    return _data_dir("scenarios")


def default_scene() -> Path:
    """The default scene: ``models/mms/scene.xml``."""
    return models_dir() / "mms" / "scene.xml"


def sweeps_dir() -> Path:
    """The folder that holds the built-in sweep files (``ssmr-mj sweep NAME``)."""
    return _data_dir("sweeps")
