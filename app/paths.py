"""Where Eva keeps its data: --data-dir, else $EVA_DATA_DIR, else the XDG data home."""

from __future__ import annotations

import os
from pathlib import Path


def data_dir(override: str | os.PathLike[str] | None = None) -> Path:
    """The data directory, created private to the user (0700) if it does not exist yet."""
    if override:
        path = Path(override)
    elif os.environ.get("EVA_DATA_DIR"):
        path = Path(os.environ["EVA_DATA_DIR"])
    else:
        xdg = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
        path = Path(xdg) / "eva"
    path = path.expanduser()
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"data directory {path} is a file, not a directory")
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path
