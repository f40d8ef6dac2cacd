"""follow.depth follows a person, not only a face: through a 3 s turn (the back of the head
to the camera, a stranger beside), by name too, and Eva says when the person is gone."""

import pytest
from sim_follow import FPS, aim, follow_in, on

from app.config import Config, set_value
from app.runner import RunOptions, run_session
from hardware.sim import (
    ASTRONAUT,
    POSTER_NAME,
    SECOND_PERSON,
    TURN_AWAY,
    TURN_NAME,
    demo_scenario,
    turn_scenario,
    walk_scenario,
)
from hardware.sim.scenarios import DEMO_TURN, LEAVES_REACH

SECONDS = TURN_AWAY[1] + 3.0
HEAD_GROW = 2.5  # the face box grown to the head and a little more: where the head aims


def phases(frames):
    """The frames before (the last second), during and after (from 1 s on) Anna's turn."""
    t0, t1 = TURN_AWAY
    # the frame's time (a half frame off: the world sums its steps in floating point)
    timed = [((i + 0.5) / FPS, frame) for i, frame in enumerate(frames)]
    before = [f for t, f in timed if t0 - 1.0 <= t < t0]
    during = [f for t, f in timed if t0 <= t < t1]
    after = [f for t, f in timed if t >= t1 + 1.0]
    return before, during, after


def follow_through_the_turn(seed: int, depth: bool):
    return follow_in(turn_scenario(seed), SECONDS, depth)


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_a_person_who_turns_away_for_3_s_is_still_the_followed_person_after(seed):
    before, during, after = phases(follow_through_the_turn(seed, depth=True))
    assert all(on(aim(step), truths, TURN_NAME) for step, truths in before)
    (person,) = {step.person_id for step, _ in before}
    assert person is not None
    assert not any(truths[TURN_NAME].facing for _, truths in during)
    for step, truths in during:
        assert step.person_id == person
        assert not on(aim(step), truths, SECOND_PERSON, HEAD_GROW)
    # the head points at her head while no face shows (not at the stranger, not scanning)
    kept = sum(on(aim(step), truths, TURN_NAME, HEAD_GROW) for step, truths in during)
    assert kept >= 0.9 * len(during)
    assert not any(step.scanning for step, _ in during)
    for step, truths in after:
        assert step.person_id == person
        assert step.track is not None and on(step.track.box.center, truths, TURN_NAME)


def test_without_depth_the_stranger_is_followed_once_the_face_is_gone():
    """Today's rule: a face lost for 0.7 s is gone, and the next face may be followed."""
    _, during, after = phases(follow_through_the_turn(0, depth=False))
    assert any(on(aim(step), truths, SECOND_PERSON) for step, truths in during + after)
    assert not any(on(aim(step), truths, TURN_NAME) for step, truths in after)


def turn_session(tmp_path, seed: int, depth: bool):
    """Anna is learnt alone, then followed by name with a stranger beside her."""
    commands = tmp_path / "commands.txt"
    commands.write_text("0.5 learn person Anna\n9 follow Anna\n18 goodbye\n", encoding="utf-8")
    config = Config()
    for key, value in {
        "speaker.kind": "transcript",
        "objects.depth": "sim",
        "sim.scenario": "turn",
        "sim.seed": seed,
        "follow.depth": depth,
    }.items():
        set_value(config, key, value)
    options = RunOptions(simulated=True, commands=str(commands), data_dir=str(tmp_path / "data"))
    code, report = run_session(config, options)
    assert code == 0, report["problems"]
    return report


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_follow_anna_keeps_anna_through_a_3_s_turn(tmp_path, seed):
    report = turn_session(tmp_path, seed, depth=True)
    assert report["transcript"][:3] == [
        "Please look at me, Anna.",
        "Nice to meet you, Anna.",
        "OK, I will follow Anna.",
    ]
    assert "I have lost Anna." not in report["transcript"]
    (turn,) = report["people"]["turns"]
    assert turn["person"] == TURN_NAME and turn["turned_s"] == pytest.approx(3.0, abs=0.05)
    assert turn["kept_s"] >= 0.9 * turn["turned_s"] and turn["same_person_after"]


def test_eva_says_when_the_followed_person_is_gone():
    """The walk: the person leaves the head's reach and the depth camera's view."""
    world = walk_scenario(0)
    lost = []
    follow_in(world, LEAVES_REACH + 3.0, depth=True, on_lost=lambda n: lost.append((n, world.t)))
    ((name, t),) = lost
    assert name is None  # not named: "I have lost you."
    assert LEAVES_REACH < t < LEAVES_REACH + 3.0


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_in_the_demo_world_the_poster_is_never_followed_and_the_turn_is_kept(seed):
    """The demo's world: the head starts facing only the poster, the person comes in and
    later turns round for 3 s."""
    frames = follow_in(demo_scenario(seed), DEMO_TURN[1] + 2.0, depth=True)
    for i, (step, truths) in enumerate(frames):
        assert not on(aim(step), truths, POSTER_NAME), f"on the poster at frame {i}"
    t0, t1 = DEMO_TURN
    during = [f for i, f in enumerate(frames) if t0 <= (i + 0.5) / FPS < t1]
    kept = sum(on(aim(step), truths, ASTRONAUT, HEAD_GROW) for step, truths in during)
    assert kept >= 0.9 * len(during)
