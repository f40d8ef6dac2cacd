"""The session report's people figures: frames aimed at a poster, and each turn of a
followed person, measured against hand-made truths."""

from types import SimpleNamespace

import pytest

from app.report import FollowMeter, PeopleMeter, aims_at
from perception.geometry import Box


def face(name, x, facing=True, poster=False):
    """A true face 40 px wide centred at (x, 240)."""
    return {
        "name": name,
        "center": [x, 240.0],
        "in_view": True,
        "in_reach": True,
        "is_poster": poster,
        "box": [x - 20.0, 220.0, x + 20.0, 260.0],
        "facing": facing,
    }


def step(x=None, body_x=None, person_id=None):
    """A follow step aiming at a face at x, or at a body's head at body_x."""
    track = SimpleNamespace(box=Box(x - 20, 220, x + 20, 260)) if x is not None else None
    body = Box(body_x - 30, 210, body_x + 30, 270) if body_x is not None else None
    return SimpleNamespace(track=track, body=body, person_id=person_id)


def test_a_point_is_on_the_nearest_face_whose_box_holds_it():
    truths = [face("Anna", 300.0), face("Bob", 340.0)]
    assert aims_at((310.0, 240.0), truths[0], truths)
    assert not aims_at((325.0, 240.0), truths[0], truths)  # inside Anna's box, nearer Bob
    assert not aims_at((300.0, 300.0), truths[0], truths)  # below her face
    assert aims_at((300.0, 300.0), truths[0], truths, grow=4.0)
    old = {k: v for k, v in truths[0].items() if k != "box"}  # a recording without boxes
    assert not aims_at((300.0, 240.0), old, [old])


def test_frames_on_a_poster_are_counted():
    meter = PeopleMeter()
    truths = [face("poster", 100.0, poster=True), face("Anna", 300.0)]
    for x in (100.0, 100.0, 300.0, None):
        meter.add(0.0, step(x) if x is not None else None, truths)
    assert meter.summary()["poster_frames"] == 2


def run_turn(aims, after_person_id=7):
    """Anna turns away at t = 1 s for 2 s (30 frames a second); the head aims as told."""
    meter = PeopleMeter()
    for i in range(150):
        t = i / 30
        facing = not 1.0 <= t < 3.0
        truths = [face("Anna", 320.0, facing), face("Bob", 500.0)]
        meter.add(t, aims(t, after_person_id), truths)
    return meter.summary()["turns"]


def test_a_turn_followed_by_the_body_throughout_is_kept_and_the_same_person_after():
    def aims(t, after):
        if 1.0 <= t < 3.0:
            return step(body_x=320.0, person_id=7)
        return step(320.0, person_id=7 if t < 1.0 else after)

    (turn,) = run_turn(aims)
    assert turn["person"] == "Anna" and turn["at_s"] == pytest.approx(1.0, abs=0.04)
    assert turn["turned_s"] == pytest.approx(2.0, abs=0.04)
    assert turn["kept_s"] == pytest.approx(2.0, abs=0.04) and turn["same_person_after"]
    (other,) = run_turn(aims, after_person_id=8)  # another person track after: not the same
    assert not other["same_person_after"]


def test_a_turn_where_the_head_went_to_someone_else_is_kept_as_long_as_it_stayed():
    def aims(t, after):
        if t < 1.5:
            return step(320.0 if t < 1.0 else None, body_x=320.0 if t >= 1.0 else None)
        return step(500.0)  # the stranger from 1.5 s on

    (turn,) = run_turn(aims)
    assert turn["kept_s"] == pytest.approx(0.5, abs=0.05)
    assert not turn["same_person_after"]


def test_nobody_followed_before_the_turn_makes_no_turn():
    assert run_turn(lambda t, after: step(500.0)) == []


def test_a_face_turned_away_is_in_view_but_not_visible_and_its_head_is_still_centred():
    meter = FollowMeter(640, 480)
    meter.add(0.0, (320.0, 240.0), True, True)
    meter.add(0.1, (320.0, 240.0), True, True, facing=False)  # the back of the head
    summary = meter.summary()
    assert summary["frames_face_visible"] == 1
    assert summary["frames_in_reach"] == 2 and summary["centred_fraction"] == 1.0
