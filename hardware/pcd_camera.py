"""A DepthCamera that plays back point-cloud files (PCD/PLY), one per read, in name order.

Parsing lives in perception/pointcloud.py; hardware/ imports none of perception,
so the composition root hands this adapter the loader (path -> DepthFrame).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

from hardware.depth_protocol import DepthFrame
from hardware.protocols import DeviceError

CLOUD_SUFFIXES = (".pcd", ".ply")


class PcdCamera:
    """Reads the clouds of a file or folder; `loop` starts again after the last one."""

    def __init__(
        self,
        source: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
        load: Callable[[Path], DepthFrame],
        loop: bool = True,
        name: str = "",
    ):
        self.source = source
        self.load = load
        self.loop = loop
        self.name = name or f"point-cloud files {source}"
        self._files: list[Path] = []
        self._next = 0

    def open(self) -> None:
        sources = [self.source] if isinstance(self.source, str | os.PathLike) else self.source
        files: list[Path] = []
        for source in map(Path, sources):
            if source.is_dir():
                files += sorted(p for p in source.iterdir() if p.suffix.lower() in CLOUD_SUFFIXES)
            elif source.is_file():
                files.append(source)
            else:
                raise DeviceError(self.name, f"{source} does not exist")
        if not files:
            raise DeviceError(self.name, "no .pcd or .ply files", "give a cloud file or a folder")
        self._files, self._next = files, 0

    def read(self) -> DepthFrame:
        if not self._files:
            raise DeviceError(self.name, "read before open()")
        if self._next >= len(self._files):
            if not self.loop:
                raise DeviceError(self.name, "no more clouds")
            self._next = 0
        path = self._files[self._next]
        self._next += 1
        try:
            return self.load(path)
        except ValueError as err:  # a damaged file names itself; the camera stays usable
            raise DeviceError(self.name, str(err)) from err

    def close(self) -> None:
        self._files = []
