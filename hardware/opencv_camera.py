"""The Camera adapter over OpenCV: a webcam by index, a video file, or a folder of images.

Files and folders let the whole app run on recorded footage, so every failure mode
(missing, not a video, empty, corrupt, finished) ends in one DeviceError that says
what to fix instead of OpenCV's silent `None` or its log noise.
"""

from __future__ import annotations

import logging
import os
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from hardware.image_files import MAX_IMAGE_PIXELS, ImageFileError, quiet_opencv, read_image
from hardware.protocols import DeviceError, Frame

log = logging.getLogger(__name__)

# Extensions cv2.imread decodes in the wheel; anything else in a folder (notes, .json) is ignored.
IMAGE_EXTENSIONS = frozenset(
    {".bmp", ".jpeg", ".jpg", ".pbm", ".pgm", ".png", ".pnm", ".ppm", ".tif", ".tiff", ".webp"}
)


def _as_bgr(image: np.ndarray) -> np.ndarray:
    """Grey or BGRA frames become BGR, so everything downstream sees one format."""
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    return image


class OpenCVCamera:
    """A Camera reading a device index, a video file, or a folder of images sorted by name.

    `source` is an index (an int or a string of digits: write "./3" for a file named 3),
    a video file path, or a folder. After open(), `width` and `height` are the size of
    the frames read() returns: a device may not honour the requested size, and files
    have their own.
    """

    def __init__(
        self,
        source: int | str | os.PathLike[str],
        width: int = 640,
        height: int = 480,
        fov_deg: tuple[float, float] = (58.0, 45.0),
        clock: Callable[[], float] = time.monotonic,
        max_pixels: int = MAX_IMAGE_PIXELS,
    ):
        text = os.fspath(source) if not isinstance(source, int) else str(source)
        self.name = f"camera {text}"
        self.width = width
        self.height = height
        self.fov_deg = fov_deg
        self._clock = clock
        self._max_pixels = max_pixels  # of a folder's images
        self._index: int | None = int(text) if text.isdigit() else None
        self._path = Path(text)
        self._capture: cv2.VideoCapture | None = None
        self._images: deque[Path] = deque()  # folder files not yet read
        self._pending: np.ndarray | None = None  # first file frame, grabbed by open() as a probe
        self._count = 0
        self._open = False

    def open(self) -> None:
        self.close()
        if self._index is not None:
            first = self._open_device(self._index)
        elif not self._path.exists():
            raise DeviceError(self.name, "no such file or folder", fix="check the path")
        elif self._path.is_dir():
            first = self._open_folder()
        else:
            first = self._open_video()
        self.height, self.width = first.shape[:2]
        self._count = 0
        self._open = True

    def read(self) -> Frame:
        if not self._open:
            raise DeviceError(self.name, "camera is not open", fix="call open() first")
        if self._pending is not None:
            image, self._pending = self._pending, None
        elif self._capture is not None:
            image = self._read_capture()
        else:
            image = self._next_image()
        frame = Frame(t=self._clock(), image=image, index=self._count)
        self._count += 1
        return frame

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()
        self._capture = None
        self._images.clear()
        self._pending = None
        self._open = False

    def _open_device(self, index: int) -> np.ndarray:
        with quiet_opencv():
            capture = cv2.VideoCapture(index)
        if not capture.isOpened():
            raise DeviceError(
                self.name,
                f"no camera at index {index}",
                fix="plug it in, list cameras with `ls /dev/video*`, or choose another index",
            )
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
        ok, image = capture.read()
        if not ok or image is None:
            capture.release()
            raise DeviceError(
                self.name,
                f"camera {index} opened but gave no frame",
                fix="close any other program using it, or choose another index",
            )
        # The probe frame is dropped: a live camera's frame is stale by the first read().
        self._capture = capture
        return _as_bgr(image)

    def _open_video(self) -> np.ndarray:
        with quiet_opencv():
            capture = cv2.VideoCapture(str(self._path))
        ok, image = capture.read() if capture.isOpened() else (False, None)
        if not ok or image is None:
            capture.release()
            raise DeviceError(
                self.name,
                "not a readable video (unknown format, empty or truncated)",
                fix="use a video OpenCV can decode, e.g. .mp4 or .avi",
            )
        self._capture = capture
        self._pending = _as_bgr(image)
        return self._pending

    def _open_folder(self) -> np.ndarray:
        files = sorted(
            p for p in self._path.iterdir() if p.suffix.lower() in IMAGE_EXTENSIONS and p.is_file()
        )
        self._images = deque(files)
        try:
            self._pending = self._next_image()
        except DeviceError:
            kinds = ", ".join(sorted(IMAGE_EXTENSIONS))
            detail = f"all {len(files)} image files are unreadable" if files else "no image files"
            raise DeviceError(
                self.name,
                f"the folder holds no readable image ({detail})",
                fix=f"put images ({kinds}) in the folder",
            ) from None
        return self._pending

    def _read_capture(self) -> np.ndarray:
        assert self._capture is not None
        ok, image = self._capture.read()
        if ok and image is not None:
            return _as_bgr(image)
        if self._index is not None:
            raise DeviceError(
                self.name, "camera stopped delivering frames", fix="check the cable, then reopen"
            )
        raise DeviceError(self.name, "end of video")

    def _next_image(self) -> np.ndarray:
        """Next readable folder image, skipping corrupt ones: one bad file must not end a run."""
        while self._images:
            path = self._images.popleft()
            try:
                # also turns grey into BGR
                image = read_image(path, cv2.IMREAD_COLOR, self._max_pixels)
            except ImageFileError as err:
                log.warning("%s: skipping %s", self.name, err)
                continue
            # Keep the size promised by width/height, which perception maps to angles.
            if self._open and image.shape[:2] != (self.height, self.width):
                image = cv2.resize(image, (self.width, self.height))
            return image
        raise DeviceError(self.name, "end of image folder")
