"""The followed-face tracker: which detection corrects it, and when the face counts as lost."""

import numpy as np
import pytest

from perception.geometry import Box, Detection
from perception.tracker import BoxTracker, ColourGallery, FaceConfirmer, chi2_gate


def det(x, y, size=50):
    return Detection(Box(x, y, x + size, y + size))


def test_starts_on_the_largest_face():
    tracker = BoxTracker()
    track = tracker.step(0.0, [det(0, 0, 30), det(200, 200, 80)])
    assert track.box == Box(200, 200, 280, 280)
    assert track.detected and track.hits == 1


def test_far_detection_does_not_correct_the_track():
    tracker = BoxTracker()
    tracker.step(0.0, [det(100, 100)])
    track = tracker.step(0.04, [det(400, 300)])  # another face across the image
    assert not track.detected
    assert abs(track.box.x1 - 100) < 1


def test_nearest_detection_wins():
    tracker = BoxTracker()
    tracker.step(0.0, [det(100, 100)])
    track = tracker.step(0.04, [det(140, 100), det(104, 100)])
    assert track.detected
    assert track.box.x1 < 110


def test_track_coasts_then_is_dropped_after_max_missing():
    tracker = BoxTracker(max_missing_s=0.5)
    tracker.step(0.0, [det(100, 100)])
    assert tracker.step(0.4, []) is not None
    assert tracker.step(0.6, []) is None
    assert not tracker.active
    assert tracker.search_region() is None


def test_shift_compensates_head_motion():
    tracker = BoxTracker()
    tracker.step(0.0, [det(100, 100)])
    tracker.shift(30, 0)
    track = tracker.step(0.04, [det(130, 100)])
    assert track.detected
    assert abs(track.box.x1 - 130) < 1


def test_search_region_surrounds_prediction():
    tracker = BoxTracker()
    tracker.step(0.0, [det(100, 100, 40)])
    region = tracker.search_region(2.0)
    assert region.width == 80 and region.center == (120, 120)


def test_gate_is_the_chi_square_quantile_of_four_degrees_of_freedom():
    from scipy.stats import chi2

    assert chi2_gate(0.99) == pytest.approx(13.2767, abs=1e-3)
    for p in (1e-6, 0.5, 0.9, 0.95, 0.999, 1 - 1e-9):
        assert chi2_gate(p) == pytest.approx(chi2.ppf(p, 4), rel=1e-9)
    with pytest.raises(ValueError, match="gate probability"):
        chi2_gate(1.5)


def test_a_persistent_false_face_does_not_drag_a_tracked_face():
    """The thesis's failure: ~50 frames of a poster face next to the person."""
    tracker = BoxTracker(q=(4.0, 2500.0))
    for i in range(50):
        track = tracker.step(i * 0.04, [det(100, 100), det(180, 100)])
        assert track.detected and abs(track.box.x1 - 100) < 3


def test_a_confirmed_face_outside_the_gate_takes_over_a_track_that_lost_its_face():
    tracker = BoxTracker(reacquire_after_s=0.2, max_missing_s=5.0)
    tracker.step(0.0, [det(100, 100)])
    t, track = 0.0, None
    for i in range(1, 12):  # the face jumped (e.g. the camera was knocked) and stays there
        t = i * 0.04
        track = tracker.step(t, [det(400, 300)])
    assert track.detected and abs(track.box.x1 - 400) < 5


def test_an_unconfirmed_single_detection_never_takes_over():
    tracker = BoxTracker(reacquire_after_s=0.0, max_missing_s=5.0)
    tracker.step(0.0, [det(100, 100)])
    for i in range(1, 12):  # a false positive flickering at a new place every frame
        track = tracker.step(i * 0.04, [det(300 + 40 * (i % 2), 300 - 60 * (i % 3))])
        assert abs(track.box.x1 - 100) < 1


def test_confirmer_needs_k_min_consecutive_matches_and_forgets_misses():
    confirmer = FaceConfirmer(k_min=3)
    face = [det(50, 50)]
    assert confirmer.update(face) == []
    assert confirmer.update(face) == []
    assert confirmer.update(face) == face
    assert confirmer.update([det(50, 50, 90)]) == []  # too different a size: a new candidate


def flat(colour, size=(240, 320)):
    """A plain BGR image of one colour, on which a box's colour is that colour."""
    return np.full((*size, 3), colour, np.uint8)


def paint(image, box, colour):
    image[int(box.y1) : int(box.y2), int(box.x1) : int(box.x2)] = colour
    return image


SKIN, BLUE, GREY = (80, 130, 200), (200, 60, 20), (90, 90, 90)


def test_a_much_larger_face_inside_the_gate_does_not_correct_the_track():
    """Another person passing nearer the camera, right over the followed face."""
    tracker = BoxTracker(q=(4.0, 2500.0))
    tracker.step(0.0, [det(100, 100, 50)])
    track = tracker.step(0.04, [det(90, 90, 70)])  # 1.4 times as wide, same place
    assert tracker.in_gate(Box(90, 90, 160, 160))
    assert not track.detected
    assert tracker.step(0.08, [det(101, 100, 52)]).detected  # her own face still does


def test_a_detection_that_does_not_look_like_the_face_neither_corrects_nor_takes_over():
    tracker = BoxTracker(reacquire_after_s=0.2, max_missing_s=5.0)
    face, elsewhere = det(100, 100).box, det(220, 60).box
    tracker.step(0.0, [Detection(face)], paint(flat(GREY), face, SKIN))
    for i in range(1, 12):  # a blue false face, persistent, near and then far
        image = paint(paint(flat(GREY), face, GREY), elsewhere, BLUE)
        near = paint(image.copy(), Box(104, 100, 154, 150), BLUE)
        track = tracker.step(i * 0.04, [det(104, 100)], near) if i < 3 else None
        track = track or tracker.step(i * 0.04, [Detection(elsewhere)], image)
        assert not track.detected, f"frame {i}"
    image = paint(flat(GREY), elsewhere, SKIN)  # the face itself reappears there: followed
    for i in range(12, 30):
        track = tracker.step(i * 0.04, [Detection(elsewhere)], image)
    assert track.detected and abs(track.box.x1 - 220) < 5


def test_a_coasting_track_becomes_unreliable_but_is_kept():
    tracker = BoxTracker(max_missing_s=1.0, report_coast_s=0.25)
    assert tracker.step(0.0, [det(100, 100)]).reliable
    assert tracker.step(0.2, []).reliable
    track = tracker.step(0.5, [])
    assert track is not None and not track.reliable
    assert tracker.step(0.6, [det(100, 100)]).reliable


def test_gallery_keeps_distinct_views_and_matches_the_best():
    gallery = ColourGallery(size=3, novelty=0.95, hair_margin=0.0)
    box = Box(10, 10, 60, 60)
    assert gallery.similarity(flat(SKIN), box) is None  # nothing learned yet
    gallery.add(flat(SKIN), box)
    gallery.add(flat(SKIN), box)  # the same view again: not kept twice
    assert len(gallery.views_) == 1
    gallery.add(flat(BLUE), box)
    assert len(gallery.views_) == 2
    assert gallery.similarity(flat(BLUE), box) == pytest.approx(1.0)
    assert gallery.similarity(flat(SKIN), box) == pytest.approx(1.0)
    assert gallery.similarity(flat(GREY), box) < 0.5
    for colour in [(0, 0, 255), (0, 255, 0), (255, 255, 255)]:
        gallery.add(flat(colour), box)
    assert len(gallery.views_) == 3  # full: the first view stays, the oldest others go
    assert gallery.similarity(flat(SKIN), box) == pytest.approx(1.0)
    assert gallery.similarity(flat(BLUE), box) < 0.5


def test_scale_tolerance_must_be_positive():
    with pytest.raises(ValueError, match="scale_tolerance"):
        BoxTracker(scale_tolerance=0.0)
