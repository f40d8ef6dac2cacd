"""The followed-face tracker: which detection corrects it, and when the face counts as lost."""

from perception.geometry import Box, Detection
from perception.tracker import BoxTracker


def det(x, y, size=50):
    return Detection(Box(x, y, x + size, y + size))


def test_starts_on_the_largest_face():
    tracker = BoxTracker()
    track = tracker.step(0.0, [det(0, 0, 30), det(200, 200, 80)])
    assert track.box == Box(200, 200, 280, 280)
    assert track.detected and track.hits == 1


def test_far_detection_does_not_correct_the_track():
    tracker = BoxTracker(gate=1.0)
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
