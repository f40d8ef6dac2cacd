"""follow.depth: from the poster-only start the head never follows the poster and follows
the person when they come; without depth (or with depth that is no use) it is as before."""

import pytest
from sim_follow import FPS, follow_in
from sim_follow import on as on_face

from app.config import load_config, set_value
from app.devices import build
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from hardware.protocols import HeadPose
from hardware.sim import POSTER_NAME, POSTER_PLACE, poster_scenario
from speech.command_file import read_commands
from speech.commands import english

SECONDS = 12.0  # the person walks in from azimuth -30 at t = 3 s and past the poster


def follow_from_the_poster(seed: int, depth: bool, max_range_m: float | None = None):
    """Each frame's (followed track, camera truths), the head first facing only the poster."""
    start = HeadPose(POSTER_PLACE.azimuth, POSTER_PLACE.elevation)
    frames = follow_in(poster_scenario(seed), SECONDS, depth, start, max_range_m)
    return [(step.track, truths) for step, truths in frames]


def on(track, truths, name: str) -> bool:
    """The followed box's centre lies on this face (its box), nearer it than any other."""
    return track is not None and on_face(track.box.center, truths, name)


def person_of(truths) -> str:
    return next(n for n in truths if n != POSTER_NAME)


@pytest.mark.parametrize("seed", (0, 1, 2))
def test_with_depth_the_poster_is_never_followed_and_the_person_is(seed):
    frames = follow_from_the_poster(seed, depth=True)
    for i, (track, truths) in enumerate(frames):
        assert not on(track, truths, POSTER_NAME), f"on the poster at frame {i}"
    person = sum(on(track, truths, person_of(truths)) for track, truths in frames)
    assert person > 3.0 * FPS


def test_without_depth_the_head_locks_onto_the_poster():
    """Today's rule (a followed face is never switched) from the poster-only start: in
    this seed's room the poster is found first, and the person is never followed."""
    frames = follow_from_the_poster(2, depth=False)
    assert sum(on(track, truths, POSTER_NAME) for track, truths in frames) > 3.0 * FPS
    assert not any(on(track, truths, person_of(truths)) for track, truths in frames)


def test_depth_that_measures_nothing_follows_on_colour_alone_as_without_depth():
    blind = follow_from_the_poster(2, depth=True, max_range_m=0.0)
    plain = follow_from_the_poster(2, depth=False)
    assert any(t for t, _ in plain)  # something was followed: the lists can differ
    assert [t.box if t else None for t, _ in blind] == [t.box if t else None for t, _ in plain]


def poster_session(seed: int, depth: bool) -> tuple[int, int]:
    """A simulated session of the poster scenario ("follow me" at 0.5 s, the poster in view
    and the person not yet): (frames followed, of which on the poster)."""
    config = load_config(None)
    for key, value in (
        ("sim.seed", seed),
        ("sim.scenario", "poster"),
        ("follow.depth", depth),
        ("speaker.kind", "transcript"),
    ):
        set_value(config, key, value)
    built = build(config, simulated=True)
    world, fov = built.world, tuple(config.camera.fov_deg)
    schedule = CommandSchedule(read_commands(["0.5 follow me", "9 goodbye"]).commands)
    session = SimulatedSession(built.robot, world, english(), schedule)
    record = session._on_follow_step
    followed = []

    def keep(step):
        record(step)
        if step.track is not None:
            truths = {t.name: t for t in world.truth(world.head.pose_exact(), 640, 480, fov)}
            followed.append(on(step.track, truths, POSTER_NAME))

    built.robot.on_follow_step = keep
    session.run()
    return len(followed), sum(followed)


def test_a_session_with_follow_depth_on_never_follows_the_poster_it_follows_without(capsys):
    """The key reaches the follow activity through the session's devices (seed 3's room:
    without depth the head locks onto the poster)."""
    frames, on_poster = poster_session(3, depth=False)
    assert on_poster > 3.0 * FPS
    frames, on_poster = poster_session(3, depth=True)
    assert frames > 0 and on_poster == 0


def test_follow_depth_without_a_depth_camera_says_so_and_builds(caplog):
    config = load_config(None)
    set_value(config, "follow.depth", True)
    set_value(config, "objects.depth", "none")
    with caplog.at_level("WARNING"):
        built = build(config, simulated=True)
    assert built.robot.depth is None
    assert caplog.text.count("follow.depth is on, but objects.depth = 'none' gives no depth") == 1
    set_value(config, "objects.depth", "sim")
    caplog.clear()
    build(config, simulated=True)
    assert "follow.depth" not in caplog.text
