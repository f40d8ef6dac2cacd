"""Where Eva keeps its data, private to the user: --data-dir, else $EVA_DATA_DIR, else the XDG
data home. Every folder Eva makes there is 0700 and every file 0600, whatever the umask."""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import IO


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
    return private_dir(path)


def private_dir(path: Path) -> Path:
    """`path` created 0700, or made 0700 if it is the user's and open to others (as older
    versions of Eva left the data directory's folders)."""
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    make_private(path)
    return path


def make_private(path: Path) -> None:
    """A folder 0700, a file 0600: only the user's own, and never through a symbolic link."""
    info = path.lstat()
    if stat.S_ISLNK(info.st_mode) or info.st_uid != os.getuid():
        return
    mode = 0o700 if stat.S_ISDIR(info.st_mode) else 0o600
    if stat.S_IMODE(info.st_mode) != mode:
        path.chmod(mode)


def create_private(path: Path, text: bool = False) -> IO:
    """A new 0600 file open for writing: never an existing file, never through a link."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    descriptor = os.open(path, flags, 0o600)
    return os.fdopen(descriptor, "w", encoding="utf-8") if text else os.fdopen(descriptor, "wb")


def write_private(path: Path, data: bytes) -> None:
    """Replace `path` by a 0600 file of `data`, atomically: a failed write keeps the old file.

    The new file is created beside it (never an existing file or through a link), written
    whole and flushed to disk before it is renamed over the old one.
    """
    partial = path.with_name(path.name + ".partial")
    partial.unlink(missing_ok=True)  # left by a save that was killed
    try:
        with create_private(partial) as file:  # write() writes all
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
