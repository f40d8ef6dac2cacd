"""Point clouds: the `Cloud` message and PCD/PLY reading and writing (pypcd4, trimesh).

Organised clouds (a depth camera's 640x480 grid) keep their NaN points so that
pixel neighbours stay neighbours; `Cloud.finite()` drops them when a step wants
only measured points.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class CloudError(ValueError):
    """A point-cloud file or array that cannot be used; the message names it and why."""


@dataclass(frozen=True, eq=False)
class Cloud:
    """Points in metres (N x 3 float32, NaN where a pixel had no depth), in the sensor frame.

    `colors` are RGB uint8 (N x 3) and `labels` a per-point uint32 ground-truth field
    when the source has them. `width` x `height` is the pixel grid of an organised
    cloud (height 1 when unorganised).
    """

    points: np.ndarray
    colors: np.ndarray | None = None
    labels: np.ndarray | None = None
    width: int = 0
    height: int = 1

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float32)
        if points.ndim != 2 or points.shape[1] != 3:
            raise CloudError(f"cloud points must be N x 3, got shape {points.shape}")
        object.__setattr__(self, "points", points)
        if self.width == 0:
            object.__setattr__(self, "width", len(points))
            object.__setattr__(self, "height", 1)
        if self.width * self.height != len(points):
            raise CloudError(
                f"cloud grid {self.width}x{self.height} does not hold {len(points)} points"
            )
        for name in ("colors", "labels"):
            value = getattr(self, name)
            if value is not None and len(value) != len(points):
                raise CloudError(f"cloud {name} has {len(value)} rows for {len(points)} points")

    def __len__(self) -> int:
        return len(self.points)

    @property
    def organised(self) -> bool:
        return self.height > 1

    def valid(self) -> np.ndarray:
        """Mask of points with finite coordinates."""
        return np.isfinite(self.points).all(axis=1)

    def select(self, mask: np.ndarray) -> Cloud:
        """The points where `mask` (boolean or index array) holds, as an unorganised cloud."""
        return Cloud(
            self.points[mask],
            None if self.colors is None else self.colors[mask],
            None if self.labels is None else self.labels[mask],
        )

    def finite(self) -> Cloud:
        """The measured points only (drops NaN), unorganised."""
        return self.select(self.valid())


def read_cloud(path: str | os.PathLike[str]) -> Cloud:
    """Read a PCD (ascii, binary, binary_compressed) or PLY point cloud."""
    path = Path(path)
    if not path.is_file():
        raise CloudError(f"{path}: no such point-cloud file")
    suffix = path.suffix.lower()
    if suffix == ".pcd":
        return _read_pcd(path)
    if suffix == ".ply":
        return _read_ply(path)
    raise CloudError(f"{path}: unknown point-cloud format {suffix!r} (use .pcd or .ply)")


def _read_pcd(path: Path) -> Cloud:
    import pypcd4

    _check_pcd_header(path)
    try:
        pc = pypcd4.PointCloud.from_path(path)
        data = np.atleast_1d(pc.pc_data)
        width, height = int(pc.metadata.width), int(pc.metadata.height)
    except Exception as err:  # pypcd4 raises many kinds (pydantic's over many lines)
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CloudError(f"{path}: not a PCD point cloud: {reason}") from err
    names = data.dtype.names or ()
    if len(data) != width * height:
        what = "is truncated" if len(data) < width * height else "holds more than its header says"
        raise CloudError(f"{path}: PCD {what}: {len(data)} points for a {width}x{height} grid")
    points = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float32)
    colors = None
    for name in ("rgba", "rgb"):
        if name in names:
            colors = _unpack_rgb(data[name])
            break
    labels = data["label"].astype(np.uint32) if "label" in names else None
    return Cloud(points, colors, labels, width, height)


# What a PCD header may claim before its points are read: a Kinect's cloud is 307 200
# points, and a header is a few bytes anyone can write.
MAX_POINTS = 20_000_000
_HEADER_BYTES = 1 << 16
_PCD_KEYS = (
    "VERSION",
    "FIELDS",
    "SIZE",
    "TYPE",
    "COUNT",
    "WIDTH",
    "HEIGHT",
    "VIEWPOINT",
    "POINTS",
    "DATA",
)
_PCD_SIZES = {"F": (4, 8), "U": (1, 2, 4, 8), "I": (1, 2, 4, 8)}
_ENCODINGS = ("ascii", "binary", "binary_compressed", "binaryscompressed")  # pypcd4's too


def _check_pcd_header(path: Path) -> None:
    """CloudError "<file>: not a PCD point cloud: <reason>" for a header that is no PCD
    header or claims more points than the file holds, before pypcd4 reads (and allocates)
    what it claims."""

    def refuse(reason: str) -> CloudError:
        return CloudError(f"{path}: not a PCD point cloud: {reason}")

    with path.open("rb") as file:
        header, start = _pcd_header(file.read(_HEADER_BYTES), refuse)
        file.seek(start)
        sizes = file.read(8)  # of binary_compressed data: compressed, uncompressed
        held = os.fstat(file.fileno()).st_size - start
    fields = header["FIELDS"]
    for key in ("SIZE", "TYPE", "COUNT"):
        if len(header[key]) != len(fields):
            raise refuse(
                f"the FIELDS line names {len(fields)} fields but {key} gives {len(header[key])}"
            )

    def whole(key: str, text: str, least: int) -> int:
        if not text.isdigit() or int(text) < least:
            raise refuse(f"{key} {text[:20]!r} is not a whole number of {least} or more")
        return int(text)

    row = 0  # bytes a point
    for name, kind, size, count in zip(
        fields, header["TYPE"], header["SIZE"], header["COUNT"], strict=True
    ):
        size, count = whole("SIZE", size, 1), whole("COUNT", count, 1)
        if size not in _PCD_SIZES.get(kind, ()):
            raise refuse(f"field {name!r} is of TYPE {kind!r} and SIZE {size}, which PCD has not")
        if name in ("x", "y", "z") and count != 1:
            raise refuse(f"its {name} field has COUNT {count}; a coordinate is one number")
        if name in ("rgb", "rgba") and size * count != 4:
            raise refuse(f"its {name} field is {size * count} bytes; PCL packs a colour in 4")
        row += size * count
    if not {"x", "y", "z"} <= set(fields):
        raise refuse(f"it has no x, y and z fields (its fields: {' '.join(fields)})")
    width, height = whole("WIDTH", header["WIDTH"][0], 0), whole("HEIGHT", header["HEIGHT"][0], 0)
    points = whole("POINTS", header["POINTS"][0], 0)
    if width * height != points:
        raise refuse(
            f"WIDTH {width} x HEIGHT {height} is {width * height} points but POINTS {points}"
        )
    if points > MAX_POINTS:
        raise refuse(f"{points} points is more than the {MAX_POINTS} Eva reads")
    encoding, need = header["DATA"][0], points * row
    if encoding not in _ENCODINGS:
        raise refuse(f"DATA {encoding[:20]!r} is not ascii, binary or binary_compressed")
    if encoding == "binary" and held < need:
        raise refuse(f"truncated: {points} points need {need} bytes, the file holds {held}")
    if encoding in ("binary_compressed", "binaryscompressed") and points > 0:
        if len(sizes) < 8:
            raise refuse("truncated: the compressed data has no sizes")
        packed, unpacked = struct.unpack("<II", sizes)
        if unpacked != need:
            raise refuse(f"its data unpacks to {unpacked} bytes, {points} points are {need}")
        if packed > held - 8:
            raise refuse(
                f"truncated: {packed} compressed bytes promised, the file holds {held - 8}"
            )


def _pcd_header(
    head: bytes, refuse: Callable[[str], CloudError]
) -> tuple[dict[str, list[str]], int]:
    """The header lines of `head` (the values of each key, COUNT and HEIGHT defaulted) and
    where the points start; `refuse(reason)` makes the error for one that is no header."""
    if not head:
        raise refuse("the file is empty")
    header: dict[str, list[str]] = {}
    start = 0
    for number, raw in enumerate(head.splitlines(keepends=True), start=1):
        start += len(raw)
        try:
            line = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise refuse(f"line {number} of its header is not text") from None
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        if key not in _PCD_KEYS:
            raise refuse(f"line {number} starts with {key[:20]!r}, which is no PCD header field")
        if not values:
            raise refuse(f"its {key} line has no values")
        header[key] = values
        if key == "DATA":
            break
    else:
        raise refuse(f"no DATA line ends a header in its first {_HEADER_BYTES} bytes")
    for key in ("FIELDS", "SIZE", "TYPE", "WIDTH", "POINTS"):
        if key not in header:
            raise refuse(f"its header has no {key} line")
    header.setdefault("COUNT", ["1"] * len(header["FIELDS"]))
    header.setdefault("HEIGHT", ["1"])
    return header, start


def _unpack_rgb(packed: np.ndarray) -> np.ndarray:
    """PCL packs colour as 0xAARRGGBB in a uint32, or in the bits of a float32 'rgb'."""
    bits = np.ascontiguousarray(packed).view(np.uint32)
    return np.stack([(bits >> 16) & 255, (bits >> 8) & 255, bits & 255], axis=1).astype(np.uint8)


def _read_ply(path: Path) -> Cloud:
    import trimesh

    try:
        loaded = trimesh.load(path, process=False)
    except Exception as err:
        raise CloudError(f"{path}: not a readable PLY file ({type(err).__name__}: {err})") from err
    vertices = getattr(loaded, "vertices", None)
    if vertices is None or len(vertices) == 0:
        raise CloudError(f"{path}: PLY holds no vertices")
    promised = _ply_vertices_promised(path)
    if promised is not None and len(vertices) != promised:  # trimesh keeps what is there
        what = "truncated" if len(vertices) < promised else "more vertices than its header says"
        raise CloudError(
            f"{path}: {what}: its header promises {promised} vertices, the file holds "
            f"{len(vertices)}"
        )
    colors = None
    raw = getattr(loaded, "colors", None)
    if raw is None and hasattr(loaded, "visual"):
        raw = getattr(loaded.visual, "vertex_colors", None)
    if raw is not None and len(raw) == len(vertices):
        colors = np.asarray(raw)[:, :3].astype(np.uint8)
    return Cloud(np.asarray(vertices, dtype=np.float32), colors)


def _ply_vertices_promised(path: Path) -> int | None:
    """The vertex count a PLY header states (None if it states none readably)."""
    with path.open("rb") as file:
        header = file.read(65536).split(b"end_header", 1)[0]
    for line in header.splitlines():
        words = line.split()
        if words[:2] == [b"element", b"vertex"] and len(words) == 3:
            if not words[2].isdigit():  # "-3": trimesh read on and gave what followed
                count = words[2].decode(errors="replace")
                raise CloudError(f"{path}: its header's vertex count {count!r} is no count")
            return int(words[2])
    return None


def write_pcd(
    cloud: Cloud, path: str | os.PathLike[str], encoding: str = "binary_compressed"
) -> None:
    """Write `cloud` as PCD (ascii, binary or binary_compressed), keeping its grid and fields."""
    import pypcd4

    fields: list[str] = ["x", "y", "z"]
    types: list[type] = [np.float32] * 3
    columns = [cloud.points[:, 0], cloud.points[:, 1], cloud.points[:, 2]]
    if cloud.colors is not None:
        c = cloud.colors.astype(np.uint32)
        fields.append("rgb")
        types.append(np.uint32)
        columns.append((255 << 24) | (c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2])
    if cloud.labels is not None:
        fields.append("label")
        types.append(np.uint32)
        columns.append(cloud.labels.astype(np.uint32))
    pc = pypcd4.PointCloud.from_points(columns, tuple(fields), tuple(types))
    pc.metadata.width, pc.metadata.height = cloud.width, cloud.height
    pc.save(path, encoding=pypcd4.Encoding(encoding))
