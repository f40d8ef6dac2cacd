"""Face crops: 100x100, eye alignment levels a rolled face, illumination methods, a
recogniser's preprocessing and shifted copies, bad input."""

import cv2
import numpy as np
import pytest

from hardware.sim import SimulatedCamera, walk_scenario
from perception.face_crops import FaceCropper, Preprocessing, normalise_illumination, shifted
from perception.face_detector import FaceDetector


@pytest.fixture(scope="module")
def frame_and_box():
    world = walk_scenario(0)
    camera = SimulatedCamera(world)
    camera.open()
    gray = cv2.cvtColor(camera.read().image, cv2.COLOR_BGR2GRAY)
    return gray, FaceDetector().detect(gray)[0].box


def test_crop_is_100x100_grey_and_finds_the_eyes(frame_and_box):
    gray, box = frame_and_box
    crop = FaceCropper().crop(gray, box)
    assert crop.image.shape == (100, 100) and crop.image.dtype == np.uint8
    assert crop.eyes_found and abs(crop.roll_deg) < 10
    assert crop.face_px == pytest.approx(box.width)


def test_alignment_undoes_a_rolled_head(frame_and_box):
    gray, box = frame_and_box
    cx, cy = box.center
    rolled = cv2.warpAffine(gray, cv2.getRotationMatrix2D((cx, cy), 12, 1.0), gray.shape[::-1])
    upright = FaceCropper().crop(gray, box)
    crop = FaceCropper().crop(rolled, box)
    # Haar eye boxes are coarse, so the measured roll moves with the head, not by all of it.
    assert crop.eyes_found and abs(crop.roll_deg - upright.roll_deg) > 4
    unaligned = FaceCropper(align=False).crop(rolled, box).image
    diff = lambda a: np.abs(a.astype(float) - upright.image).mean()  # noqa: E731
    assert diff(crop.image) < diff(unaligned)


def test_blur_lowers_the_sharpness_score(frame_and_box):
    gray, box = frame_and_box
    sharp = FaceCropper().crop(gray, box).sharpness
    blurred = FaceCropper().crop(cv2.GaussianBlur(gray, (0, 0), 3), box).sharpness
    assert blurred < sharp / 4


def test_tan_triggs_makes_a_dark_crop_look_like_the_bright_one(frame_and_box):
    gray, box = frame_and_box
    crop = FaceCropper(align=False).crop(gray, box).image
    bright = normalise_illumination(crop, "tan_triggs")
    dark = normalise_illumination((crop * 0.3).astype(np.uint8), "tan_triggs")
    raw_gap = np.abs(crop.astype(float) - (crop * 0.3)).mean()
    assert np.abs(bright.astype(float) - dark).mean() < raw_gap / 2


def test_clahe_restores_contrast_of_a_dark_crop(frame_and_box):
    gray, box = frame_and_box
    dark = (FaceCropper(align=False).crop(gray, box).image * 0.3).astype(np.uint8)
    assert normalise_illumination(dark, "clahe").std() > 1.5 * dark.std()


def test_unknown_illumination_and_boxes_outside_the_image_are_named():
    with pytest.raises(ValueError, match="illumination 'sunny'"):
        FaceCropper(illumination="sunny")
    from perception.geometry import Box

    with pytest.raises(ValueError, match="outside"):
        FaceCropper(align=False).crop(np.zeros((50, 50), np.uint8), Box(60, 60, 90, 90))


def test_shifted_copies_move_the_crop_by_the_fraction_in_all_eight_directions():
    crops = np.zeros((2, 100, 100), np.uint8)
    crops[:, 50, 40] = 255
    copies = shifted(crops, 0.05)
    spots = {tuple(int(v) for v in np.argwhere(c[1] == c[1].max())[0]) for c in copies}
    expected = {(50 + dy, 40 + dx) for dy in (-5, 0, 5) for dx in (-5, 0, 5)} - {(50, 40)}
    assert len(copies) == 8 and spots == expected
    assert all(c.shape == crops.shape and c.dtype == np.uint8 for c in copies)


def test_preprocessing_lights_then_resizes_and_names_bad_settings():
    ramp = np.linspace(0, 60, 100).astype(np.uint8)
    dark = np.stack([np.add.outer(ramp // 2, ramp // 2).astype(np.uint8)] * 3)
    assert Preprocessing().apply(dark) is dark  # nothing to do: no copy
    small = Preprocessing(illumination="clahe", size=16).apply(dark)
    assert small.shape == (3, 16, 16) and small.dtype == np.uint8
    assert small.std() > 1.5 * Preprocessing(size=16).apply(dark).std()
    lit = cv2.resize(
        normalise_illumination(dark[0], "clahe"), (16, 16), interpolation=cv2.INTER_AREA
    )
    assert (small[0] == lit).all()
    with pytest.raises(ValueError, match="illumination 'dim'"):
        Preprocessing(illumination="dim")
    with pytest.raises(ValueError, match="size 4"):
        Preprocessing(size=4)
