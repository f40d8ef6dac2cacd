"""`eva objects ...`, `eva eval segmentation` and `eva eval objects` on data the tests build."""

import json

import numpy as np
import pytest

from app.cli import main
from perception.pointcloud import Cloud, write_pcd
from perception.procedural_objects import make_object
from tests.test_pointcloud import write_obj


def sphere_cloud(n=2000, centre=(0.0, 0.0, 0.8), r=0.04, seed=0):
    p = np.random.default_rng(seed).normal(size=(n, 3))
    return np.asarray(centre) + r * p / np.linalg.norm(p, axis=1, keepdims=True)


def labelled_scene(seed=0) -> Cloud:
    """A table (label 1) seen from above with two separate balls on it (labels 20, 30)."""
    rng = np.random.default_rng(seed)
    xz = rng.uniform([-0.4, 0.5], [0.4, 1.2], size=(20_000, 2))
    table = np.column_stack([xz[:, 0], np.full(len(xz), 0.3), xz[:, 1]])
    balls = [
        sphere_cloud(3000, (x, 0.25, 0.8), 0.05, seed + k) for k, x in enumerate((-0.15, 0.15))
    ]
    balls = [b[b[:, 1] < 0.3] for b in balls]  # above the table top (camera y points down)
    points = np.vstack([table, *balls])
    labels = np.concatenate(
        [np.full(len(table), 1), np.full(len(balls[0]), 20), np.full(len(balls[1]), 30)]
    )
    return Cloud(points.astype(np.float32), labels=labels.astype(np.uint32))


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_esf_json_has_640_values_points_and_time(tmp_path, capsys):
    write_pcd(Cloud(sphere_cloud()), tmp_path / "s.pcd")
    code, out, _ = run(capsys, "objects", "esf", str(tmp_path / "s.pcd"), "--seed", "3", "--json")
    result = json.loads(out)
    assert code == 0 and set(result) == {"esf", "points", "ms"}
    assert len(result["esf"]) == 640 and result["points"] == 2000
    assert sum(result["esf"]) == pytest.approx(1.0) and result["ms"] > 0


def test_segment_json_names_the_plane_segments_and_the_front_one(tmp_path, capsys):
    write_pcd(labelled_scene(), tmp_path / "scene.pcd")
    code, out, _ = run(capsys, "objects", "segment", str(tmp_path / "scene.pcd"), "--json")
    result = json.loads(out)
    assert code == 0 and len(result["segments"]) == 2 and result["front"] in (0, 1)
    assert result["plane"]["points"] > 19_000


def test_eval_segmentation_scores_labelled_clouds(tmp_path, capsys):
    for k in range(2):
        write_pcd(labelled_scene(k), tmp_path / f"scene{k}.pcd")
    code, out, _ = run(
        capsys,
        "eval",
        "segmentation",
        "--clouds",
        str(tmp_path),
        "--json",
        str(tmp_path / "r.json"),
    )
    result = json.loads(out)
    assert code == 0 and result == json.loads((tmp_path / "r.json").read_text())
    assert set(result) == {"clouds", "objects", "mean_object_iou"}
    assert (result["clouds"], result["objects"]) == (2, 4) and result["mean_object_iou"] > 0.8


@pytest.fixture(scope="module")
def trained(mesh_dir, tmp_path_factory):
    folder = tmp_path_factory.mktemp("model")
    model = folder / "m.skops"
    code = main(
        [
            "objects",
            "train",
            str(mesh_dir),
            "--views",
            "4",
            "--out",
            str(model),
            "--data-dir",
            str(folder),
        ]
    )
    assert code == 0
    return model


def test_train_then_classify_a_cloud(trained, tmp_path, capsys):
    model = trained
    assert model.is_file()
    write_pcd(labelled_scene(), tmp_path / "scene.pcd")
    code, out, _ = run(
        capsys, "objects", "classify", str(tmp_path / "scene.pcd"), "--model", str(model), "--json"
    )
    answer = json.loads(out)
    assert code == 0 and answer["label"] == "ball" and answer["points"] > 500


def test_eval_objects_json_has_exactly_the_documented_keys(mesh_dir, tmp_path, capsys):
    code, out, _ = run(
        capsys,
        "eval",
        "objects",
        "--meshes",
        str(mesh_dir),
        "--views",
        "4",
        "--split",
        "instances",
        "--seeds",
        "2",
        "--plot",
        str(tmp_path / "c.png"),
        "--cache",
        str(tmp_path / "cache"),
    )
    result = json.loads(out)
    assert code == 0 and len(list((tmp_path / "cache").glob("*.npz"))) == 4 * 3  # and copies
    assert set(result) == {
        "accuracy",
        "mean_class_accuracy",
        "per_class",
        "esf_ms",
        "points_per_view",
    }
    assert set(result["per_class"]) == {"ball", "box"} and result["mean_class_accuracy"] > 0.8
    assert (tmp_path / "c.png").stat().st_size > 1000


def test_eval_objects_trains_on_stretched_copies_and_tests_on_the_meshes(
    mesh_dir, tmp_path, capsys
):
    argv = ["eval", "objects", "--meshes", str(mesh_dir), "--views", "2"]
    argv += ["--split", "instances", "--cache", str(tmp_path / "cache")]
    _, plain, _ = run(capsys, *argv, "--stretch", "1")
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 4
    code, out, _ = run(capsys, *argv, "--stretch", "0.7", "1.4")
    # the 2 x 4 stretched copies were rendered too; what is scored are the meshes
    assert code == 0 and len(list((tmp_path / "cache").glob("*.npz"))) == 12
    result = json.loads(out)
    assert set(result["per_class"]) == {"ball", "box"}
    assert result["points_per_view"] == json.loads(plain)["points_per_view"]
    code, _, err = run(capsys, *argv, "--stretch", "0")
    assert code != 0 and "stretch 0" in err


def test_bad_input_fails_with_one_clear_message(tmp_path, capsys):
    write_pcd(Cloud(sphere_cloud()), tmp_path / "s.pcd", "binary")
    data = (tmp_path / "s.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(data[:-500])
    code, _, err = run(capsys, "objects", "esf", str(tmp_path / "cut.pcd"))
    assert code == 2 and "cut.pcd" in err and err.count("\n") == 1
    (tmp_path / "empty" / "mug").mkdir(parents=True)
    code, _, err = run(capsys, "objects", "train", str(tmp_path / "empty"))
    assert code == 2 and "holds no meshes" in err
    code, _, err = run(capsys, "eval", "objects", "--meshes", str(tmp_path), "--train-meshes", "x")
    assert code == 2 and "either --meshes" in err


def test_cloud_of_one_plane_is_no_object(tmp_path, capsys, trained):
    plane = labelled_scene()
    write_pcd(plane.select(plane.labels == 1), tmp_path / "table.pcd")
    code, out, _ = run(
        capsys, "objects", "classify", str(tmp_path / "table.pcd"), "--model", str(trained)
    )
    assert code == 0 and out.strip().rstrip(".") == "I can't find an object in front of me"


@pytest.mark.parametrize("command", ["classify", "segment", "esf"])
def test_a_cloud_with_no_measured_point_is_refused_naming_the_file(tmp_path, capsys, command):
    """classify answered "I can't find an object" (exit 0) as if it had looked."""
    write_pcd(Cloud(np.full((50, 3), np.nan, np.float32)), tmp_path / "blind.pcd")
    code, _, err = run(capsys, "objects", command, str(tmp_path / "blind.pcd"))
    assert code == 2 and "blind.pcd: the cloud has no measured points" in err


def test_too_few_points_for_esf_names_the_file(tmp_path, capsys):
    write_pcd(Cloud(np.array([[0, 0, 1], [0, 1, 1]], np.float32)), tmp_path / "two.pcd")
    code, _, err = run(capsys, "objects", "esf", str(tmp_path / "two.pcd"))
    assert code == 2 and "two.pcd: ESF needs at least 3 distinct finite points" in err


def folder_with_unusable_files(root):
    """Two classes of two good meshes each, plus what `eva objects train` has to leave out:
    a text file named .obj, a truncated PLY, a file that is no mesh, an empty class."""
    for kind in ("ball", "box"):
        (root / kind).mkdir(parents=True)
        for instance in (0, 1):
            write_obj(make_object(kind, instance), root / kind / f"{kind}{instance}.obj")
    (root / "ball" / "notes.obj").write_text("bought at the market, 2 euro\n")
    ply = root / "box" / "cut.ply"
    make_object("box").to_trimesh().export(ply)
    ply.write_bytes(ply.read_bytes()[: ply.stat().st_size // 2])
    (root / "box" / "readme.txt").write_text("boxes\n")
    (root / "cup").mkdir()
    return root


def left_out(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("left out ")]


def test_train_names_each_file_it_left_out_and_trains_on_the_rest(tmp_path, capsys):
    root = folder_with_unusable_files(tmp_path / "meshes")
    model = tmp_path / "m.skops"
    argv = ["objects", "train", str(root), "--views", "4", "--stretch", "1", "--out", str(model)]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert "model of 2 classes (ball, box)" in out and model.is_file()
    assert sorted(left_out(err)) == [
        f"left out {root / 'ball' / 'notes.obj'}: mesh has no faces",
        f"left out {root / 'box' / 'cut.ply'}: not a readable mesh "
        "(ValueError: PLY is unexpected length!)",
        f"left out {root / 'box' / 'readme.txt'}: not a mesh file (.obj, .off, .ply, .stl)",
        f"left out {root / 'cup'}: class folder holds no meshes (.obj, .off, .ply, .stl),"
        " class left out",
    ]
    assert f"4 left out of {root}" in err


def test_train_with_no_usable_mesh_names_them_and_fails(tmp_path, capsys):
    root = folder_with_unusable_files(tmp_path / "meshes")
    for good in root.glob("*/*[01].obj"):
        good.unlink()
    code, out, err = run(capsys, "objects", "train", str(root), "--views", "4")
    assert code == 2 and out == ""
    assert len(left_out(err)) == 4 and f"4 left out of {root}" in err
    assert err.splitlines()[-1] == "eva: none of the 2 meshes could be described"


def test_train_to_a_folder_is_refused_before_any_training(tmp_path, capsys, mesh_dir):
    """It trained for the whole run, then failed to rename its file onto the folder."""
    (tmp_path / "models").mkdir()
    code, out, err = run(
        capsys, "objects", "train", str(mesh_dir), "--out", str(tmp_path / "models")
    )
    assert (code, out) == (2, "")
    assert err == f"eva: {tmp_path / 'models'} is a folder; --out names the model file to write\n"
    assert list((tmp_path / "models").iterdir()) == []


def test_train_with_one_class_left_fails_naming_it(tmp_path, capsys):
    root = folder_with_unusable_files(tmp_path / "meshes")
    for good in root.glob("box/*.obj"):
        good.unlink()
    code, _, err = run(capsys, "objects", "train", str(root), "--views", "2", "--stretch", "1")
    assert code == 2 and "cut.ply" in err
    assert "training needs at least two classes with usable meshes (only ball)" in err


def test_eval_objects_names_what_it_left_out_also_from_worker_processes(tmp_path, capsys):
    root = folder_with_unusable_files(tmp_path / "meshes")
    argv = ["eval", "objects", "--meshes", str(root), "--views", "2", "--stretch", "1"]
    code, out, err = run(capsys, *argv, "--cache", "", "--workers", "2")
    assert code == 0, err
    assert set(json.loads(out)["per_class"]) == {"ball", "box"}
    assert len(left_out(err)) == 4 and f"4 left out of {root}" in err
    assert "notes.obj: mesh has no faces" in err and "cut.ply: not a readable mesh" in err


def test_eval_segmentation_names_the_clouds_it_left_out(tmp_path, capsys):
    write_pcd(labelled_scene(), tmp_path / "scene.pcd")
    write_pcd(Cloud(sphere_cloud()), tmp_path / "ball.pcd")  # no labels
    cut = tmp_path / "cut.pcd"
    cut.write_bytes((tmp_path / "scene.pcd").read_bytes()[:-500])
    (tmp_path / "LICENSE.txt").write_text("not a cloud, and not one to mention\n")
    code, out, err = run(capsys, "eval", "segmentation", "--clouds", str(tmp_path))
    assert code == 0 and json.loads(out)["clouds"] == 1
    assert left_out(err)[0] == (
        f"left out {tmp_path / 'ball.pcd'}: no 'label' field, nothing to score against"
    )
    assert left_out(err)[1].startswith(f"left out {cut}: not a PCD point cloud: truncated")
    assert len(left_out(err)) == 2 and f"2 left out of {tmp_path}" in err
    assert "LICENSE" not in err
    (tmp_path / "scene.pcd").unlink()
    code, _, err = run(capsys, "eval", "segmentation", "--clouds", str(tmp_path))
    assert code == 2 and "2 left out" in err and "no PCD clouds with a 'label' field" in err
