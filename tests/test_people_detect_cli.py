"""`eva people-detect`, `eva eval people`, `eva bench people`: real files, real processes."""

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from eva_cli import run_eva

from app.cli import main
from perception.people_scenes import Figure, Room, render
from perception.pointcloud import Cloud, write_pcd

SET = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "people_rgbd"
UC3M = SET / "uc3m_vision_utils"
ALPHA, BETA = 50.0, 0.0  # 8-bit depth: z = (v - beta) / alpha, so 2 cm steps up to 5.1 m
CALIBRATION = """height: 480
width: 640
distortion_model: plumb_bob
K: [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0]
"""
TWO = Room((Figure(-0.8, 3.0, 1.8), Figure(0.7, 3.4, 1.6)), wall_z_m=4.8)


def write_frame(folder: Path, name: str, room: Room, seed: int = 0, depth=None) -> Path:
    """A uc3m-style frame of `room` (colour, 8-bit depth, params, user mask); its PREFIX."""
    cloud = render(room, seed=seed, colors=True)
    z = cloud.points[:, 2].reshape(480, 640)
    if depth is None:
        depth = np.where(np.isfinite(z), np.clip(np.round(z * ALPHA + BETA), 1, 255), 0)
    prefix = folder / name
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(f"{prefix}_rgb.png", cloud.colors.reshape(480, 640, 3))
    cv2.imwrite(f"{prefix}_depth.png", np.asarray(depth, np.uint8))
    Path(f"{prefix}_depth_params.yaml").write_text(f"%YAML:1.0\nalpha: {ALPHA}\nbeta: {BETA}\n")
    cv2.imwrite(f"{prefix}_user_mask.png", cloud.labels.reshape(480, 640).astype(np.uint8))
    return prefix


@pytest.fixture
def frames(tmp_path) -> Path:
    """A set: calibration folder, two frames of two people, one of the wall alone."""
    (tmp_path / "set" / "calib").mkdir(parents=True)
    (tmp_path / "set" / "calib" / "kinect_rgb.yaml").write_text(CALIBRATION)
    images = tmp_path / "set" / "images"
    write_frame(images, "two_a", TWO, seed=1)
    write_frame(images, "two_b", TWO, seed=2)
    write_frame(images, "nobody", Room(wall_z_m=4.8))
    (images / "depth_bench.txt").write_text("// heights\ntwo_a 1.8 1\ntwo_a 1.6 2\n")
    return tmp_path / "set"


def test_people_detect_prints_the_people_of_a_frame_and_their_json(frames, capsys):
    prefix = frames / "images" / "two_a"
    assert main(["people-detect", f"{prefix}_rgb.png"]) == 0
    out = capsys.readouterr().out
    assert "ground fitted: sensor 1.20 m above it; 2 people" in out
    assert main(["people-detect", str(prefix), "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert found["ground"]["fitted"] is True
    heights = sorted(p["height_m"] for p in found["people"])
    assert heights == pytest.approx([1.6, 1.8], abs=0.06)
    for person in found["people"]:
        assert {"ground_point", "centroid", "head_box", "head_centre", "confidence"} <= set(person)
        x1, y1, x2, y2 = person["head_box"]
        assert x1 < x2 and y1 < y2 and person["box"][1] <= y1


def test_people_detect_reads_an_organised_pcd_in_a_child_process(tmp_path):
    cloud = render(TWO, colors=True)
    write_pcd(Cloud(cloud.points, cloud.colors, width=640, height=480), tmp_path / "two.pcd")
    done = run_eva("people-detect", tmp_path / "two.pcd", "--json")
    assert done.returncode == 0, done.stderr
    assert len(json.loads(done.stdout)["people"]) == 2


def test_bad_input_gets_one_line_naming_it_and_exit_2(frames, tmp_path, capsys):
    prefix = frames / "images" / "two_a"
    bare = write_frame(tmp_path / "bare", "two", TWO)  # no calibration folder above it
    zeros = write_frame(frames / "images", "zeros", TWO, depth=np.zeros((480, 640)))
    small = write_frame(tmp_path / "small", "two", TWO)
    cv2.imwrite(f"{small}_depth.png", np.full((240, 320), 150, np.uint8))
    cloud = render(TWO)
    write_pcd(Cloud(cloud.points[::7]), tmp_path / "row.pcd")  # unorganised
    cases = [
        ([str(frames / "images" / "missing")], "missing_rgb.png: no such file"),
        ([str(bare)], "give --fx --fy --cx --cy"),
        ([str(bare), "--fx", "525", "--fy", "525"], "missing --cx --cy"),
        ([str(zeros)], "zeros: the depth frame has no measured points (all zero or NaN)"),
        ([str(small)], "two_depth.png: 320x240 pixels but its colour image is 640x480"),
        ([str(tmp_path / "row.pcd")], "row.pcd: people detection needs an organised cloud"),
    ]
    for args, message in cases:
        assert main(["people-detect", *args]) == 2, args
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (args, err)
    # the intrinsics given in full replace the missing calibration
    assert (
        main(
            [
                "people-detect",
                str(bare),
                "--fx",
                "525",
                "--fy",
                "525",
                "--cx",
                "319.5",
                "--cy",
                "239.5",
            ]
        )
        == 0
    )
    assert "2 people" in capsys.readouterr().out
    with pytest.raises(SystemExit) as refused:  # argparse's range, before any work
        main(["people-detect", str(prefix), "--fx", "-3"])
    assert refused.value.code == 2
    assert "--fx: -3 is not a number from 1 to 100000" in capsys.readouterr().err


def test_eval_people_scores_a_set_and_its_counts(frames, tmp_path, capsys):
    cloud = render(TWO)
    write_pcd(cloud, tmp_path / "two.pcd")
    write_pcd(render(Room(wall_z_m=4.8)), tmp_path / "none.pcd")
    counts = tmp_path / "counts.csv"
    counts.write_text("cloud,people\ntwo.pcd,2\nnone.pcd,1\n")  # the second is wrong
    out = tmp_path / "people.json"
    plot = tmp_path / "people.png"
    args = ["eval", "people", "--frames", str(frames), "--json", str(out), "--plot", str(plot)]
    assert main([*args, "--counts", str(counts)]) == 0
    figures = json.loads(out.read_text())
    assert json.loads(capsys.readouterr().out) == figures
    assert set(figures) == {
        "frames",
        "people",
        "detected",
        "false_positives",
        "mean_mask_iou",
        "height_error_m",
        "ms_per_frame",
        "count_errors",
    }
    assert (figures["frames"], figures["people"], figures["detected"]) == (3, 4, 4)
    assert figures["false_positives"] == 0 and figures["count_errors"] == 1
    assert figures["mean_mask_iou"] > 0.8  # the cluster is the person, not only the box
    assert figures["height_error_m"] < 0.06  # two_a's two stated heights
    assert plot.stat().st_size > 1000


def test_eval_people_names_bad_counts_and_folders(frames, tmp_path, capsys):
    counts = tmp_path / "counts.csv"
    counts.write_text("cloud,people\ntwo.pcd,two\n")
    assert main(["eval", "people", "--frames", str(frames), "--counts", str(counts)]) == 2
    assert "counts.csv, line 2: 'people' must be a whole number" in capsys.readouterr().err
    assert main(["eval", "people", "--frames", str(tmp_path / "none")]) == 2
    assert "none: no such folder of frames" in capsys.readouterr().err
    assert main(["eval", "people", "--frames", str(tmp_path / "set" / "calib")]) == 2
    assert "no frames below it" in capsys.readouterr().err


def test_bench_people_prints_its_figures_against_the_target(frames, tmp_path):
    out = tmp_path / "bench.json"
    done = run_eva("bench", "people", "--frames", "10", "--data", frames, "--json", out)
    assert done.returncode == 0, done.stderr
    assert "x target 33 ms" in done.stdout
    figures = json.loads(out.read_text())
    assert figures["frames"] == 10
    # the frames given were timed: the set's three, not the rendered room of no --data
    assert figures["clouds"] == f"3 real frames of {frames.resolve()}"
    assert "no real frames found" not in done.stderr


@pytest.mark.skipif(not UC3M.is_dir(), reason=f"the people_rgbd data set is not at {UC3M}")
def test_eval_people_on_the_uc3m_frames_meets_what_was_measured(tmp_path):
    done = run_eva("eval", "people", "--frames", UC3M)
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    # inside1 (empty mask, a man in view) is left out and named
    assert "inside1: its NiTE mask is empty" in done.stderr and figures["frames"] == 25
    assert figures["people"] == 27
    assert figures["detected"] / figures["people"] >= 0.90  # measured 25 of 27
    assert figures["false_positives"] / figures["frames"] <= 0.05  # measured 0
    assert figures["mean_mask_iou"] >= 0.70  # measured 0.94
    assert figures["height_error_m"] <= 0.10  # measured 0.087


def test_eval_people_leaves_out_a_frame_with_no_depth_by_name_and_scores_the_rest(frames, capsys):
    write_frame(frames / "images", "blind", TWO, depth=np.zeros((480, 640)))
    assert main(["eval", "people", "--frames", str(frames)]) == 0
    out, err = capsys.readouterr()
    assert "blind: the depth frame has no measured points" in err
    assert json.loads(out)["frames"] == 3  # the other three, scored


def test_eval_people_refuses_a_counts_file_that_is_not_utf8_before_any_frame(
    frames, tmp_path, capsys
):
    counts = tmp_path / "counts.csv"
    counts.write_bytes("cloud,people\nzwei\xe4.pcd,2\n".encode("latin-1"))
    assert main(["eval", "people", "--frames", str(frames), "--counts", str(counts)]) == 2
    out, err = capsys.readouterr()
    assert "counts.csv: is not UTF-8 text" in err and err.count("\n") == 1
    assert out == ""  # refused before the frames were scored, not after


def test_eval_people_refuses_a_person_given_two_heights_naming_both_lines(frames, capsys):
    bench = frames / "images" / "depth_bench.txt"
    bench.write_text(bench.read_text() + "two_a 1.8 1\ntwo_a 1.7 2\n")  # a repeat, a clash
    assert main(["eval", "people", "--frames", str(frames)]) == 2
    said = capsys.readouterr().err
    assert "depth_bench.txt, line 5: two_a user 2 is 1.7 m here but 1.6 m on line 3" in said
