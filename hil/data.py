"""Locating the project's shared data (the real wave-buoy record) outside the source tree.

The record lives in ``shared/data`` beside the checkout (``<repo>/../shared/data``); it is
never copied into the tree. ``PHOENIX_HIL_DATA`` overrides the folder.
"""

from __future__ import annotations

import os
from pathlib import Path

BUOY_RECORD = "spotter-displacement-2020-08-20.csv"


def shared_data_dir() -> Path:
    """The shared data folder; raises FileNotFoundError naming where it looked."""
    env = os.environ.get("PHOENIX_HIL_DATA")
    candidates = [Path(env)] if env else []
    here = Path(__file__).resolve()
    candidates += [p / "shared" / "data" for p in here.parents]
    candidates.append(Path.cwd().parent / "shared" / "data")
    for c in candidates:
        if c.is_dir():
            return c
    raise FileNotFoundError(
        "shared data folder not found; set PHOENIX_HIL_DATA. Looked in: "
        + ", ".join(str(c) for c in candidates)
    )


def shared_file(name: str) -> Path:
    """A file of the shared data folder, by name; FileNotFoundError naming it if absent."""
    path = shared_data_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"shared data file {name!r} not found at {path}")
    return path
