"""The data files the project ships (the real wave-buoy record), found wherever it is installed.

The files are package data of ``hil.data`` (provenance and licence in ``README.md`` and
``LICENSE-ewdm.txt`` beside this module), so a pip-installed copy run from any directory
finds them. ``PHOENIX_HIL_DATA`` names a folder to read them from instead.

A file is asked for by its plain name (``BUOY_RECORD``); a gzip-compressed copy
(``NAME.gz``) serves as well, and numpy's text readers open either.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

BUOY_RECORD = "spotter-displacement-2020-08-20.csv"
"""The Sofar Spotter displacement record (1 h at 2.5 Hz); shipped as ``BUOY_RECORD + '.gz'``."""

ENV_VAR = "PHOENIX_HIL_DATA"


def data_dir() -> Path:
    """The folder data files are read from: ``$PHOENIX_HIL_DATA`` if set, else this package's.

    Raises FileNotFoundError naming the variable if it is set to something that is no folder.
    """
    env = os.environ.get(ENV_VAR)
    if env:
        path = Path(env)
        if not path.is_dir():
            raise FileNotFoundError(f"{ENV_VAR}={env!r} is not a folder")
        return path
    return Path(str(resources.files(__name__)))


def data_file(name: str) -> Path:
    """The path of data file ``name`` (or of its ``.gz`` copy) in :func:`data_dir`.

    Raises FileNotFoundError naming the file and the folder it looked in.
    """
    folder = data_dir()
    for candidate in (folder / name, folder / f"{name}.gz"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"data file {name!r} (or {name}.gz) not found in {folder}")
