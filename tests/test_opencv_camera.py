"""OpenCVCamera on real files: a video written here, image folders, and every way opening fails."""

from __future__ import annotations

import logging
from itertools import count
from pathlib import Path

import cv2
import numpy as np
import pytest

from hardware.opencv_camera import OpenCVCamera
from hardware.protocols import Camera, DeviceError

LEVELS = [20, 70, 120, 170, 220]  # one grey level per frame, far enough apart to tell apart


def write_video(path: Path, fourcc: str, size: tuple[int, int] = (64, 48)) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10.0, size)
    assert writer.isOpened(), f"this OpenCV cannot write {fourcc} to {path.suffix}"
    for level in LEVELS:
        image = np.full((size[1], size[0], 3), level, np.uint8)
        image[:, :, 2] = 255 - level  # red differs from blue, so a channel swap would show
        writer.write(image)
    writer.release()


def counting_clock():
    ticks = count()
    return lambda: float(next(ticks))


def test_is_a_camera():
    assert isinstance(OpenCVCamera(0), Camera)


@pytest.mark.parametrize(("fourcc", "suffix"), [("MJPG", ".avi"), ("mp4v", ".mp4")])
def test_reads_back_every_frame_of_a_video_then_ends(tmp_path, fourcc, suffix):
    path = tmp_path / f"clip{suffix}"
    write_video(path, fourcc)
    camera = OpenCVCamera(path, width=640, height=480, clock=counting_clock())
    camera.open()
    assert (camera.width, camera.height) == (64, 48)  # the file's size, not the requested one

    frames = [camera.read() for _ in LEVELS]

    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    assert [f.t for f in frames] == [0.0, 1.0, 2.0, 3.0, 4.0]
    for frame, level in zip(frames, LEVELS, strict=True):
        assert frame.image.shape == (48, 64, 3)
        assert frame.image.dtype == np.uint8
        blue, red = frame.image[:, :, 0].mean(), frame.image[:, :, 2].mean()
        assert abs(blue - level) < 10 and abs(red - (255 - level)) < 10
    with pytest.raises(DeviceError, match="end of video") as error:
        camera.read()
    assert error.value.device == f"camera {path}"
    camera.close()


def test_reopen_starts_the_video_again(tmp_path):
    path = tmp_path / "clip.avi"
    write_video(path, "MJPG")
    camera = OpenCVCamera(str(path))
    camera.open()
    camera.read()
    camera.read()
    camera.close()
    camera.open()
    frame = camera.read()
    assert frame.index == 0
    assert abs(frame.image[:, :, 0].mean() - LEVELS[0]) < 10


def test_image_folder_in_name_order_with_grey_as_bgr(tmp_path):
    cv2.imwrite(str(tmp_path / "b.pgm"), np.full((30, 40), 90, np.uint8))  # grey
    colour = np.zeros((30, 40, 3), np.uint8)
    colour[:, :, 2] = 200
    cv2.imwrite(str(tmp_path / "a.png"), colour)
    cv2.imwrite(str(tmp_path / "c.bmp"), np.full((30, 40, 3), 10, np.uint8))
    (tmp_path / "notes.txt").write_text("not an image")
    camera = OpenCVCamera(tmp_path)
    camera.open()

    first, second, third = camera.read(), camera.read(), camera.read()

    assert (camera.width, camera.height) == (40, 30)
    assert first.image[0, 0].tolist() == [0, 0, 200]
    assert second.image.shape == (30, 40, 3) and second.image[0, 0].tolist() == [90, 90, 90]
    assert third.image[0, 0].tolist() == [10, 10, 10]
    assert [first.index, second.index, third.index] == [0, 1, 2]
    with pytest.raises(DeviceError, match="end of image folder"):
        camera.read()


def test_folder_images_of_another_size_are_resized_to_the_first(tmp_path):
    cv2.imwrite(str(tmp_path / "1.png"), np.zeros((30, 40, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "2.png"), np.zeros((60, 80, 3), np.uint8))
    camera = OpenCVCamera(tmp_path)
    camera.open()
    camera.read()
    assert camera.read().image.shape == (30, 40, 3)


def test_corrupt_image_in_folder_is_skipped_with_a_warning(tmp_path, caplog):
    cv2.imwrite(str(tmp_path / "1.png"), np.full((20, 20, 3), 50, np.uint8))
    (tmp_path / "2.png").write_bytes(b"\x89PNG\r\n\x1a\n but then garbage")
    cv2.imwrite(str(tmp_path / "3.png"), np.full((20, 20, 3), 150, np.uint8))
    camera = OpenCVCamera(tmp_path)
    camera.open()

    with caplog.at_level(logging.WARNING, logger="hardware.opencv_camera"):
        levels = [int(camera.read().image.mean()) for _ in range(2)]

    assert levels == [50, 150]
    assert any("2.png" in record.getMessage() for record in caplog.records)


def test_folder_of_only_corrupt_images_fails_at_open(tmp_path):
    (tmp_path / "1.jpg").write_bytes(b"not a jpeg")
    (tmp_path / "2.png").write_bytes(b"")
    with pytest.raises(DeviceError, match="no readable image") as error:
        OpenCVCamera(tmp_path).open()
    assert "2 image files are unreadable" in error.value.cause


def test_empty_folder_fails_at_open(tmp_path):
    with pytest.raises(DeviceError, match="no image files"):
        OpenCVCamera(tmp_path).open()


@pytest.mark.parametrize("source", [97, "97"])
def test_missing_device_index_fails_naming_it(source):
    camera = OpenCVCamera(source)
    with pytest.raises(DeviceError) as error:
        camera.open()
    assert error.value.device == "camera 97"
    assert "index 97" in error.value.cause
    assert error.value.fix


def test_missing_file_fails(tmp_path):
    with pytest.raises(DeviceError, match="no such file or folder"):
        OpenCVCamera(tmp_path / "nowhere.mp4").open()


def test_text_file_named_mp4_fails(tmp_path):
    path = tmp_path / "fake.mp4"
    path.write_text("this is not a video\n" * 50)
    with pytest.raises(DeviceError, match="not a readable video") as error:
        OpenCVCamera(path).open()
    assert error.value.device == f"camera {path}"


def test_truncated_video_fails(tmp_path):
    whole = tmp_path / "whole.mp4"
    write_video(whole, "mp4v")
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 3])
    with pytest.raises(DeviceError, match="not a readable video"):
        OpenCVCamera(cut).open()


def test_read_before_open_and_after_close_fails(tmp_path):
    path = tmp_path / "clip.avi"
    write_video(path, "MJPG")
    camera = OpenCVCamera(path)
    with pytest.raises(DeviceError, match="not open"):
        camera.read()
    camera.open()
    camera.close()
    with pytest.raises(DeviceError, match="not open"):
        camera.read()
