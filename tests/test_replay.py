"""Recording a simulated session and replaying it gives the same report; bad folders fail."""

import json
import re

import pytest
from eva_cli import run_eva

from app.recording import RecordingError, read_recording
from app.replay import replay
from app.runner import make_report

COMMANDS = "0.5 hello\n1 follow me\n5 stop\n5.5 look down\n6 what is this\n12 goodbye\n"
WALL_CLOCK_FIELDS = {"preempt_ms", "wall_s"}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec")
    (out / "c.txt").write_text(COMMANDS)
    (out / "eva.toml").write_text('[speaker]\nkind = "transcript"\n[sim]\nseed = 5\n')
    result = run_eva(
        "run",
        "--sim",
        "--config",
        str(out / "eva.toml"),
        "--commands",
        str(out / "c.txt"),
        "--record",
        str(out / "session"),
        "--report",
        str(out / "live.json"),
    )
    assert result.returncode == 0, result.stderr
    return out


def test_replay_reproduces_the_live_report(recorded):
    live = json.loads((recorded / "live.json").read_text())
    session = replay(recorded / "session")
    again = make_report(session, session.chart, 0.0)
    for key in set(live) - WALL_CLOCK_FIELDS:
        assert again[key] == live[key], key
    assert live["follow"]["frames"] > 100  # it really followed
    assert "follow_face" in again["states"]
    # the object was classified again from the recorded depth captures, to the same answer
    assert "classify_object" in again["states"]
    assert any(line.startswith("This is a") for line in again["transcript"])


def test_a_replay_without_its_depth_captures_cannot_see_the_object(recorded, tmp_path):
    import shutil

    copy = tmp_path / "no-depth"
    shutil.copytree(recorded / "session", copy)
    events = (copy / "events.jsonl").read_text().splitlines()
    kept = [e for e in events if json.loads(e)["kind"] != "depth"]
    (copy / "events.jsonl").write_text("\n".join(kept) + "\n")
    session = replay(copy)
    live = json.loads((recorded / "live.json").read_text())
    report = make_report(session, session.chart, 0.0)
    assert report["transcript"] != live["transcript"]
    assert not any(line.startswith("This is a") for line in report["transcript"])


def test_a_bad_depth_capture_is_named(recorded, tmp_path):
    import shutil

    copy = tmp_path / "bad-depth"
    shutil.copytree(recorded / "session", copy)
    (copy / "depth" / "000000.npz").write_bytes(b"not numpy")
    with pytest.raises(RecordingError, match="000000.npz is missing or bad"):
        read_recording(copy).depth(0)


def test_replay_command_writes_the_report(recorded, tmp_path):
    out = tmp_path / "replay.json"
    result = run_eva("replay", str(recorded / "session"), "--report", str(out))
    assert result.returncode == 0, result.stderr
    assert json.loads(out.read_text())["exit"] == "end"


def test_incomplete_recording_is_named(recorded, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "session.json").write_text((recorded / "session" / "session.json").read_text())
    lines = (recorded / "session" / "events.jsonl").read_text().splitlines()
    (broken / "events.jsonl").write_text("\n".join(lines[:-1]) + "\n")  # no end: killed
    with pytest.raises(RecordingError, match="incomplete"):
        read_recording(broken)


def test_recording_from_another_version_is_refused(recorded, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    header = json.loads((recorded / "session" / "session.json").read_text())
    header["version"] = 99
    (other / "session.json").write_text(json.dumps(header))
    (other / "events.jsonl").write_text('{"kind": "end", "t": 0}\n')
    with pytest.raises(RecordingError, match="version 99"):
        read_recording(other)


def test_a_folder_that_is_no_recording(tmp_path):
    with pytest.raises(RecordingError, match="session.json is missing"):
        read_recording(tmp_path)
    result = run_eva("replay", str(tmp_path))
    assert result.returncode == 2 and "session.json is missing" in result.stderr


def test_a_session_followed_with_depth_replays_to_the_same_people(tmp_path):
    """follow.depth's depth frames are recorded and replayed in the order they were read:
    the turned person is kept again, the same way."""
    (tmp_path / "c.txt").write_text("0.5 follow me\n16 goodbye\n")
    (tmp_path / "eva.toml").write_text(
        '[speaker]\nkind = "transcript"\n[sim]\nscenario = "turn"\n[follow]\ndepth = true\n'
    )
    result = run_eva(
        "run",
        "--sim",
        "--config",
        str(tmp_path / "eva.toml"),
        "--commands",
        str(tmp_path / "c.txt"),
        "--record",
        str(tmp_path / "session"),
        "--report",
        str(tmp_path / "live.json"),
    )
    assert result.returncode == 0, result.stderr
    live = json.loads((tmp_path / "live.json").read_text())
    (turn,) = live["people"]["turns"]
    assert turn["kept_s"] >= 0.9 * turn["turned_s"] and turn["same_person_after"]
    assert read_recording(tmp_path / "session").depth_times  # the depth frames were kept
    session = replay(tmp_path / "session")
    again = make_report(session, session.chart, 0.0)
    assert again["people"] == live["people"] and again["follow"] == live["follow"]


def _damaged_copy(recorded, tmp_path, edit_header=None, edit_event=None):
    """A copy of the recording with its header or its events changed."""
    import shutil

    copy = tmp_path / "damaged"
    shutil.copytree(recorded / "session", copy)
    if edit_header is not None:
        header = json.loads((copy / "session.json").read_text())
        (copy / "session.json").write_text(edit_header(header))
    if edit_event is not None:
        events = [json.loads(e) for e in (copy / "events.jsonl").read_text().splitlines()]
        kind, change = edit_event
        first = next(e for e in events if e["kind"] == kind)
        change(first)
        # what json.dumps writes for inf and nan, as a hand-edited file may hold them
        (copy / "events.jsonl").write_text("\n".join(json.dumps(e) for e in events) + "\n")
    return copy


@pytest.mark.parametrize(
    ("header", "event", "says"),
    [
        (lambda h: "null", None, "session.json: is no JSON object"),
        (lambda h: json.dumps({**h, "camera": None}), None, "'camera' is missing"),
        (lambda h: json.dumps({k: v for k, v in h.items() if k != "config"}), None, "'config'"),
        (None, ("command", lambda e: e.update(text=None)), "text is None, not words"),
        (None, ("frame", lambda e: e.update(index="11")), "'11' is not a frame number"),
        (None, ("command", lambda e: e.update(before_frame=1e400)), "inf is not a frame number"),
        (None, ("command", lambda e: e.update(t=float("inf"))), "inf is not a finite number"),
        (None, ("frame", lambda e: e.update(pose=[float("nan"), 0.0])), "nan is not a finite"),
    ],
    ids=["null", "no-camera", "no-config", "text", "index", "huge", "inf", "nan-pose"],
)
def test_a_damaged_recording_is_refused_naming_what_is_wrong(
    recorded, tmp_path, header, event, says
):
    """Each of these gave a traceback (AttributeError, KeyError, TypeError, OverflowError)
    in replay or export, or replayed without a word."""
    copy = _damaged_copy(recorded, tmp_path, header, event)
    with pytest.raises(RecordingError, match=re.escape(says)):
        read_recording(copy)


def test_a_truncated_depth_capture_is_named(recorded, tmp_path):
    copy = _damaged_copy(recorded, tmp_path)
    path = copy / "depth" / "000000.npz"
    path.write_bytes(path.read_bytes()[:500])  # a BadZipFile, which start's check let pass
    with pytest.raises(RecordingError, match="000000.npz is missing or bad"):
        read_recording(copy).depth(0)


def test_a_replay_that_cannot_start_fails_and_says_why(recorded, tmp_path):
    import shutil

    copy = _damaged_copy(recorded, tmp_path)
    shutil.rmtree(copy / "frames")
    result = run_eva("replay", str(copy), "--report", str(tmp_path / "r.json"))
    assert result.returncode == 2  # it was 0, the failure only inside the report
    assert "no such image file" in result.stderr and "could not start" in result.stderr
    assert json.loads((tmp_path / "r.json").read_text())["exit"] == "start_failed"
