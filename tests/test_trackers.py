"""The selectable trackers and the multi-face tracker on synthetic frames drawn by the test."""

import cv2
import numpy as np
import pytest

from perception.geometry import Box, Detection
from perception.multi_tracker import TRACKERS, MultiTracker, make_tracker

SIZE = 40


def textured_frame(x: float, y: float, seed: int = 0) -> np.ndarray:
    """A grey textured background with a textured orange square at (x, y)."""
    rng = np.random.default_rng(seed)
    image = cv2.GaussianBlur(rng.integers(60, 120, (240, 320, 3), dtype=np.uint8), (5, 5), 0)
    patch = np.random.default_rng(99).integers(0, 255, (SIZE, SIZE), dtype=np.uint8)
    patch = cv2.GaussianBlur(patch, (3, 3), 0)
    face = np.dstack([patch // 4, patch // 2 + 60, np.full_like(patch, 230)])
    xi, yi = int(round(x)), int(round(y))
    image[yi : yi + SIZE, xi : xi + SIZE] = face
    return image


def det(x, y, size=SIZE):
    return Detection(Box(x, y, x + size, y + size))


@pytest.mark.parametrize("kind", ["lk", "particle"])
def test_appearance_bridges_frames_without_detections(kind):
    tracker = make_tracker(kind, q=(4.0, 2500.0), max_missing_s=0.2)
    for i in range(5):  # detected while moving right 3 px per frame
        tracker.step(i / 30, [det(100 + 3 * i, 100)], textured_frame(100 + 3 * i, 100))
    for i in range(5, 35):  # one second without a detection; the square moves back left
        x = 112 - 2 * (i - 5)
        track = tracker.step(i / 30, [], textured_frame(x, 100))
        assert track is not None, f"lost at frame {i}"
        assert track.bridged and not track.detected
        assert abs(track.box.center[0] - (x + SIZE / 2)) < 8, f"frame {i}"


def test_kalman_alone_is_lost_after_max_missing():
    tracker = make_tracker("kalman", max_missing_s=0.2)
    tracker.step(0.0, [det(100, 100)], textured_frame(100, 100))
    assert tracker.step(0.1, [], textured_frame(100, 100)) is not None
    assert tracker.step(0.3, [], textured_frame(100, 100)) is None


def test_particle_filter_gives_up_on_a_vanished_face():
    tracker = make_tracker("particle", max_missing_s=0.2)
    tracker.step(0.0, [det(100, 100)], textured_frame(100, 100))
    blank = cv2.GaussianBlur(
        np.random.default_rng(0).integers(60, 120, (240, 320, 3), dtype=np.uint8), (5, 5), 0
    )
    tracks = [tracker.step(i / 30, [], blank) for i in range(1, 12)]
    assert tracks[-1] is None


def test_unknown_tracker_kind_is_one_clear_error():
    with pytest.raises(ValueError, match="tracker 'meanshift' is unknown"):
        make_tracker("meanshift")
    assert set(TRACKERS) == {"kalman", "lk", "particle"}


def test_hungarian_assignment_keeps_crossing_faces_apart():
    multi = MultiTracker("kalman", {"q": (4.0, 2500.0)}, confirm_hits=1)
    for i in range(20):  # two faces, 100 px apart, approach at 2 px per frame each
        a, b = det(100 + 2 * i, 100), det(200 - 2 * i, 110)
        multi.step(i / 30, [b, a] if i % 2 else [a, b])
    by_id = {t.track_id: t for t in multi.tracks_}
    assert len(by_id) == 2
    xs = sorted((t.box.x1, tid) for tid, t in by_id.items())
    assert xs[0][0] == pytest.approx(138, abs=3) and xs[1][0] == pytest.approx(162, abs=3)
    assert xs[0][1] == 1  # the first face (left) kept its track id


def test_target_is_the_largest_confirmed_face_and_does_not_switch_while_visible():
    multi = MultiTracker("kalman", confirm_hits=3)
    assert multi.step(0.0, [det(100, 100, 40)]) is None  # not confirmed yet
    for i in range(1, 4):
        target = multi.step(i / 30, [det(100, 100, 40)])
    assert target.track_id == 1
    for i in range(4, 12):  # a larger face appears: the followed one stays
        target = multi.step(i / 30, [det(100, 100, 40), det(200, 50, 80)])
        assert target.track_id == 1
    for i in range(12, 40):  # the followed face leaves: the other is taken
        target = multi.step(i / 30, [det(200, 50, 80)])
    assert target.track_id == 2


def test_named_person_is_followed_through_the_name_callback():
    calls = []

    def name_of(track_id, image, box):
        calls.append(track_id)
        return "Ana" if box.x1 < 150 else None

    multi = MultiTracker("kalman", confirm_hits=1, name_of=name_of, target_name="Ana")
    image = np.zeros((240, 320, 3), np.uint8)
    for i in range(5):
        target = multi.step(i / 30, [det(200, 50, 80), det(100, 100, 40)], image)
    assert target.box.x1 == pytest.approx(100, abs=1)  # the smaller face, because it is Ana
    assert calls.count(2) == 1  # a named track is not asked again
    assert multi.names_ == {target.track_id: "Ana"}  # the other face is not known


def test_a_nearer_face_passing_over_the_target_does_not_take_its_track():
    """A second person walks in front of the followed one, hiding her for a few frames;
    the detector finds his face only while it is right over hers (his profile before)."""
    multi = MultiTracker("kalman", {"q": (4.0, 2500.0)}, confirm_hits=1)
    for i in range(10):
        target = multi.step(i / 30, [det(150, 100, 40)])
    for i in range(10, 30):  # his face, 1.4 times as wide, moves on left over hers
        passer = det(142 - 2 * (i - 10), 92, 56)
        target = multi.step(i / 30, [passer] if i < 18 else [det(150, 100, 40), passer])
        assert target.track_id == 1
        assert abs(target.box.x1 - 150) < 5, f"frame {i}"
