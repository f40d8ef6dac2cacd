"""The Starke et al. face filter: confirmation after k_min hits, flicker never confirmed."""

from perception.face_filter import FaceFilter
from perception.geometry import Box, Detection

FACE = Detection(Box(100, 100, 160, 160))


def test_a_face_is_confirmed_on_its_third_consecutive_detection():
    f = FaceFilter()
    seen = [bool(f.confirmed([FACE])) for _ in range(4)]
    assert seen == [False, False, True, True]


def test_a_one_frame_false_detection_never_confirms_and_is_dropped():
    f = FaceFilter()
    f.update([FACE])
    assert f.update([]) == []  # k=1 < k_min: dropped on its first miss


def test_a_confirmed_face_survives_short_gaps_but_not_long_ones():
    f = FaceFilter()
    for _ in range(6):
        f.update([FACE])  # k reaches k_max = 6
    assert [face.confirmed for face in f.update([])] == [True]  # k = 5
    for _ in range(2):
        f.update([])  # k = 3
    assert [face.confirmed for face in f.update([])] == [False]  # k = 2
    assert f.update([]) == []


def test_a_box_of_very_different_size_starts_a_new_candidate():
    f = FaceFilter()
    f.update([FACE])
    bigger = Detection(FACE.box.scaled(1.3))  # area ratio 1.69, outside 1 +- 0.2
    faces = f.update([bigger])
    assert sorted(face.k for face in faces) == [1]  # the old one was dropped, a new one began


def test_a_slightly_moved_face_keeps_its_track():
    f = FaceFilter()
    ids = {face.id for d in range(5) for face in f.update([Detection(FACE.box.shifted(d, d))])}
    assert len(ids) == 1
