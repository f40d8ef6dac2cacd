"""Image files read with their size checked first: a small file must not decode into gigabytes.

A 250 kB PNG can claim 16000x16000 pixels and cv2.imread would allocate them (and a face
detector many times that) before anything could object. `read_image` reads the width and
height from the file's own header (PNG, JPEG, BMP, TIFF, WebP, PBM/PGM/PPM), refuses an
image over `max_pixels` naming the file and its size, and only then decodes the bytes it
checked. Everything that reads an image file Eva is given goes through it.
"""

from __future__ import annotations

import os
import re
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np

# 40 megapixels: a 7300x5500 photo; decoded as BGR 120 MB, and face detection on it takes
# gigabytes, so anything larger is far more likely a bomb than a face.
MAX_IMAGE_PIXELS = 40_000_000
# No image within the limit needs more than 8 bytes a pixel (16-bit RGBA, uncompressed).
_BYTES_PER_PIXEL = 8
_SLACK_BYTES = 1 << 20
KINDS = "PNG, JPEG, BMP, TIFF, WebP or PBM/PGM/PPM"


class ImageFileError(ValueError):
    """An image file that is not read; the message names the file and what is wrong."""


def read_image(
    path: str | os.PathLike[str], flags: int = cv2.IMREAD_COLOR, max_pixels: int = MAX_IMAGE_PIXELS
) -> np.ndarray:
    """The image of `path` decoded by cv2.imdecode with `flags`, or ImageFileError saying why
    not: no file, a format not listed in KINDS, a damaged header, more than `max_pixels`."""
    path = Path(path)
    if not path.is_file():  # also keeps a FIFO from blocking the open
        raise ImageFileError(f"{path}: no such image file")
    try:
        with path.open("rb") as file:
            size = os.fstat(file.fileno()).st_size
            if size > _BYTES_PER_PIXEL * max_pixels + _SLACK_BYTES:
                raise ImageFileError(
                    f"{path}: {size} bytes is more than any image within the limit of "
                    f"{max_pixels} pixels needs"
                )
            data = file.read()
    except OSError as err:
        raise ImageFileError(f"{path}: cannot be read ({err.strerror})") from None
    kind, width, height = image_size(data, path)
    if width * height > max_pixels:
        raise ImageFileError(
            f"{path}: {width}x{height} pixels is more than the limit of {max_pixels} pixels"
        )
    with quiet_opencv():
        image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if image is None:
        raise ImageFileError(
            f"{path}: not a readable image (its {kind} data is damaged or cut short)"
        )
    return image


@contextmanager
def quiet_opencv() -> Iterator[None]:
    """Silence OpenCV's own warnings ("PNG input buffer is incomplete"): the error raised
    instead says the same thing clearly, naming the file."""
    previous = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        yield
    finally:
        cv2.utils.logging.setLogLevel(previous)


def image_size(data: bytes, name: str | os.PathLike[str] = "image") -> tuple[str, int, int]:
    """(kind, width, height) from the header in `data`; ImageFileError naming `name` else."""
    if not data:
        raise ImageFileError(f"{name}: not a readable image (the file is empty)")
    for kind, magic, reader in _READERS:
        if data.startswith(magic):
            try:
                width, height = reader(data)
            except (struct.error, IndexError, ValueError) as err:
                detail = str(err) if isinstance(err, _HeaderError) else "cut short"
                raise ImageFileError(
                    f"{name}: not a readable image ({kind} header: {detail})"
                ) from None
            return kind, width, height
    raise ImageFileError(f"{name}: not a readable image (its content is not {KINDS})")


class _HeaderError(ValueError):
    """A header that is there but makes no sense; the text says what is wrong."""


def _png(data: bytes) -> tuple[int, int]:
    if data[12:16] != b"IHDR":
        raise _HeaderError("the first chunk is not IHDR")
    return struct.unpack_from(">II", data, 16)


# JPEG markers that stand alone (no length follows): TEM, RST0-7; SOFn are C0-CF but for
# DHT (C4), JPG (C8) and DAC (CC).
_STANDALONE = {0x01, *range(0xD0, 0xD8)}
_SOF = set(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _jpeg(data: bytes) -> tuple[int, int]:
    """The first frame header's size, as libjpeg takes it (a second SOF is an error there)."""
    i = 2
    while True:
        i = data.index(b"\xff", i)  # libjpeg skips stray bytes before a marker
        while data[i] == 0xFF:  # fill bytes
            i += 1
        marker = data[i]
        i += 1
        if marker in _STANDALONE:
            continue
        if marker in (0xD9, 0xDA):
            raise _HeaderError("no frame header before the image data")
        (length,) = struct.unpack_from(">H", data, i)
        if marker in _SOF:
            height, width = struct.unpack_from(">HH", data, i + 3)
            return width, height
        if length < 2:
            raise _HeaderError(f"a segment of length {length}")
        i += length


def _bmp(data: bytes) -> tuple[int, int]:
    (header,) = struct.unpack_from("<I", data, 14)
    if header == 12:  # OS/2 1.x: 16-bit sizes
        return struct.unpack_from("<HH", data, 18)
    width, height = struct.unpack_from("<ii", data, 18)
    return abs(width), abs(height)  # a negative height is a top-down bitmap


def _tiff(data: bytes) -> tuple[int, int]:
    """ImageWidth (256) and ImageLength (257) of the first directory, the page cv2 reads."""
    order = "<" if data[:2] == b"II" else ">"
    (version,) = struct.unpack_from(order + "H", data, 2)
    if version == 42:
        (ifd,) = struct.unpack_from(order + "I", data, 4)
        (count,) = struct.unpack_from(order + "H", data, ifd)
        first, entry, at_value, value = ifd + 2, 12, 8, {3: "H", 4: "I"}
    elif version == 43:  # BigTIFF
        (ifd,) = struct.unpack_from(order + "Q", data, 8)
        (count,) = struct.unpack_from(order + "Q", data, ifd)
        first, entry, at_value, value = ifd + 8, 20, 12, {3: "H", 4: "I", 16: "Q"}
    else:
        raise _HeaderError(f"version {version}, not 42 or 43")
    found = {}
    for k in range(min(count, (len(data) - first) // entry)):
        at = first + k * entry
        tag, kind = struct.unpack_from(order + "HH", data, at)
        if tag in (256, 257) and kind in value and tag not in found:  # libtiff keeps the first
            (found[tag],) = struct.unpack_from(order + value[kind], data, at + at_value)
    if 256 not in found or 257 not in found:
        raise _HeaderError("the first directory gives no width and height")
    return found[256], found[257]


def _webp(data: bytes) -> tuple[int, int]:
    if data[8:12] != b"WEBP":
        raise _HeaderError("a RIFF file that is not WebP")
    chunk, body = data[12:16], data[20:30]
    if chunk == b"VP8 ":
        if body[3:6] != b"\x9d\x01\x2a":
            raise _HeaderError("the VP8 frame has no start code")
        width, height = struct.unpack_from("<HH", body, 6)
        return width & 0x3FFF, height & 0x3FFF
    if chunk == b"VP8L":
        (bits,) = struct.unpack_from("<I", body, 1)
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    if chunk == b"VP8X":
        low_w, high_w, low_h, high_h = struct.unpack_from("<HBHB", body, 4)  # 24-bit sizes - 1
        return low_w + (high_w << 16) + 1, low_h + (high_h << 16) + 1
    raise _HeaderError(f"the first chunk is {chunk!r}, not VP8, VP8L or VP8X")


_PNM_KINDS = {b"P1": "PBM", b"P2": "PGM", b"P3": "PPM", b"P4": "PBM", b"P5": "PGM", b"P6": "PPM"}
_PNM = re.compile(rb"P[1-6](?:\s|#[^\r\n]*)+(\d+)(?:\s|#[^\r\n]*)+(\d+)\s")


def _pnm(data: bytes) -> tuple[int, int]:
    header = _PNM.match(data)
    if header is None:
        raise _HeaderError("no width and height after the magic number")
    return int(header[1]), int(header[2])


_READERS = (
    ("PNG", b"\x89PNG\r\n\x1a\n", _png),
    ("JPEG", b"\xff\xd8", _jpeg),
    ("BMP", b"BM", _bmp),
    ("TIFF", b"II*\x00", _tiff),
    ("TIFF", b"MM\x00*", _tiff),
    ("TIFF", b"II+\x00", _tiff),
    ("TIFF", b"MM\x00+", _tiff),
    ("WebP", b"RIFF", _webp),
    *((kind, magic, _pnm) for magic, kind in _PNM_KINDS.items()),
)
