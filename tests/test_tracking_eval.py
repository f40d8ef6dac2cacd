"""`eva eval tracking` on sequences the test writes itself, bad folders, and OTB Girl."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli import main
from app.tracking_eval import SequenceError, evaluate, load_sequence
from hardware.sim.scenarios import astronaut_face

GIRL = Path(__file__).resolve().parents[2] / "shared" / "data" / "face_video" / "Girl"
FRAMES = 30
FACE = 90  # px, the face image's width on the frame


def write_sequence(folder: Path, hidden: range = range(0), sep: str = ",") -> list[tuple]:
    """A face sliding right over a noisy background; frames in `hidden` show no face."""
    (folder / "img").mkdir(parents=True)
    face = cv2.resize(astronaut_face(), (FACE, round(FACE * 1.2)))
    rng = np.random.default_rng(0)
    lines, boxes = [], []
    for i in range(FRAMES):
        image = rng.integers(80, 110, (240, 320, 3), dtype=np.uint8)
        x, y = 40 + 4 * i, 50
        if i not in hidden:
            image[y : y + face.shape[0], x : x + FACE] = face
        # The face proper inside the pasted head image (world.FACE_BOX_IN_IMAGE).
        box = (x + 0.19 * FACE, y + 0.22 * face.shape[0], 0.62 * FACE, 0.71 * face.shape[0])
        boxes.append(box)
        lines.append(sep.join(f"{v:.0f}" for v in box))
        cv2.imwrite(str(folder / "img" / f"{i + 1:04d}.jpg"), image)
    (folder / "groundtruth_rect.txt").write_text("\n".join(lines) + "\n")
    return boxes


def test_every_tracker_follows_a_clean_synthetic_sequence(tmp_path):
    write_sequence(tmp_path / "seq", sep="\t")
    _, scores, _ = evaluate(tmp_path / "seq", ["kalman", "lk", "particle"])
    for kind, score in scores.items():
        assert score.success_rate >= 0.9, kind
        assert score.fppf <= 0.05, kind


def test_trackers_bridge_frames_the_detector_misses_unlike_raw_detections(tmp_path):
    write_sequence(tmp_path / "seq", hidden=range(12, 18))
    sequence, scores, runs = evaluate(tmp_path / "seq", ["particle"])
    bridged = [runs["particle"][i].box for i in range(12, 18)]
    assert all(b is not None for b in bridged)  # the tracker still reports a box
    assert all(not runs["particle"][i].detections for i in range(12, 18))


def test_a_face_gone_for_good_is_reported_briefly_then_withheld(tmp_path):
    write_sequence(tmp_path / "seq", hidden=range(15, FRAMES))
    _, scores, runs = evaluate(tmp_path / "seq", ["kalman", "lk", "particle"])
    for kind, results in runs.items():
        assert results[15].box is not None, kind  # a gap may be short: the box is kept
        assert all(r.box is None for r in results[-5:]), kind  # a long one: no guessing
        assert scores[kind].fppf <= 0.05, kind


def test_cli_writes_json_and_plot(tmp_path):
    write_sequence(tmp_path / "seq")
    out, png = tmp_path / "scores.json", tmp_path / "plot.png"
    code = main(
        [
            "eval",
            "tracking",
            "--sequence",
            str(tmp_path / "seq"),
            "--tracker",
            "kalman",
            "--json",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert code == 0
    scores = json.loads(out.read_text())["trackers"]["kalman"]
    assert set(scores) == {"success_rate", "fppf", "center_error_px", "ms_per_frame"}
    assert cv2.imread(str(png)) is not None


def test_malformed_ground_truth_line_names_file_and_line(tmp_path):
    write_sequence(tmp_path / "seq")
    gt = tmp_path / "seq" / "groundtruth_rect.txt"
    lines = gt.read_text().splitlines()
    lines[4] = "12,13,fourteen"
    gt.write_text("\n".join(lines) + "\n")
    with pytest.raises(SequenceError, match="line 5"):
        load_sequence(tmp_path / "seq")
    assert main(["eval", "tracking", "--sequence", str(tmp_path / "seq")]) == 2


def test_missing_ground_truth_line_and_unreadable_frame_are_clear_errors(tmp_path):
    write_sequence(tmp_path / "seq")
    gt = tmp_path / "seq" / "groundtruth_rect.txt"
    gt.write_text("\n".join(gt.read_text().splitlines()[:-1]) + "\n")
    with pytest.raises(SequenceError, match="29 ground-truth lines for 30 frames"):
        load_sequence(tmp_path / "seq")
    write_sequence(tmp_path / "other")
    (tmp_path / "other" / "img" / "0003.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(SequenceError, match="0003.jpg: not a readable image"):
        evaluate(tmp_path / "other", ["kalman"])
    with pytest.raises(SequenceError, match="no such folder"):
        load_sequence(tmp_path / "absent")


@pytest.mark.skipif(not GIRL.is_dir(), reason=f"OTB Girl not found at {GIRL}")
def test_tracking_beats_raw_detections_on_otb_girl():
    """The first 160 frames (she turns away for 40 of them); the full figures are
    benchmarks/bench_tracking.py's."""
    from app.tracking_eval import FrameResult, Sequence, run_tracker, score

    full = load_sequence(GIRL)
    assert len(full.frames) == 500
    sequence = Sequence(full.folder, full.frames[:160], full.truth[:160])
    results, ms = run_tracker(sequence, "particle")
    # The baseline is the largest raw detection of the same frames, no tracking.
    raw = [
        FrameResult(max(r.detections, key=lambda b: b.area) if r.detections else None, ())
        for r in results
    ]
    baseline, particle = score(sequence, raw, ms), score(sequence, results, ms)
    assert particle.success_rate > baseline.success_rate + 0.15
    assert particle.success_rate >= 0.9
    assert particle.fppf <= 0.05


def test_a_tracker_that_never_found_the_face_has_a_null_centre_error_in_json():
    import json
    import math

    from app.tracking_eval import TrackerScore

    score = TrackerScore(success_rate=0.0, fppf=0.5, center_error_px=math.nan, ms_per_frame=3.0)
    assert json.loads(json.dumps(score.as_dict(), allow_nan=False))["center_error_px"] is None


def test_the_printed_line_shows_no_centre_error_when_no_frame_was_tracked(tmp_path, capsys):
    """A sequence whose face is never there: the text line says '-', not 'nan'."""
    write_sequence(tmp_path / "seq", hidden=range(FRAMES))
    assert main(["eval", "tracking", "--sequence", str(tmp_path / "seq"), "--tracker", "lk"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("lk ") and "centre error - px" in line, line
