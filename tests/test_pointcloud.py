"""Point-cloud and mesh files: PCD in all three encodings, PLY, OBJ/OFF, resting pose, bad input."""

from pathlib import Path

import numpy as np
import pytest

from perception.meshes import Mesh, MeshError, load_mesh, resting_pose
from perception.pointcloud import Cloud, CloudError, read_cloud, write_pcd
from perception.procedural_objects import make_object

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "objects"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/objects")


def organised_cloud(width=8, height=6, seed=0) -> Cloud:
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(width * height, 3)).astype(np.float32)
    points[::5] = np.nan  # missing depth
    colors = rng.integers(0, 256, size=(width * height, 3)).astype(np.uint8)
    labels = rng.integers(0, 40, size=width * height).astype(np.uint32)
    return Cloud(points, colors, labels, width, height)


@pytest.mark.parametrize("encoding", ["ascii", "binary", "binary_compressed"])
def test_pcd_round_trip_keeps_grid_nan_colours_and_labels(tmp_path, encoding):
    cloud = organised_cloud()
    write_pcd(cloud, tmp_path / "c.pcd", encoding)
    back = read_cloud(tmp_path / "c.pcd")
    assert (back.width, back.height) == (8, 6) and back.organised
    np.testing.assert_array_equal(np.isnan(back.points), np.isnan(cloud.points))
    np.testing.assert_allclose(back.points, cloud.points, equal_nan=True, rtol=1e-6)
    np.testing.assert_array_equal(back.colors, cloud.colors)
    np.testing.assert_array_equal(back.labels, cloud.labels)
    assert len(back.finite()) == np.isfinite(cloud.points).all(axis=1).sum()


def test_float_rgb_field_is_unpacked_like_pcl_packs_it(tmp_path):
    # PCL's own files store colour as the bits of a float32 "rgb" field
    bits = np.array([0x00FF8010], dtype=np.uint32)
    text = "\n".join(
        [
            "# .PCD v0.7",
            "VERSION 0.7",
            "FIELDS x y z rgb",
            "SIZE 4 4 4 4",
            "TYPE F F F F",
            "COUNT 1 1 1 1",
            "WIDTH 1",
            "HEIGHT 1",
            "VIEWPOINT 0 0 0 1 0 0 0",
            "POINTS 1",
            "DATA ascii",
            f"1 2 3 {bits.view(np.float32)[0]:.10e}",
            "",
        ]
    )
    (tmp_path / "f.pcd").write_text(text)
    cloud = read_cloud(tmp_path / "f.pcd")
    assert cloud.colors.tolist() == [[255, 128, 16]]


def test_truncated_pcd_is_one_clear_error_naming_the_file(tmp_path):
    write_pcd(organised_cloud(), tmp_path / "c.pcd", "binary")
    data = (tmp_path / "c.pcd").read_bytes()
    (tmp_path / "cut.pcd").write_bytes(data[: len(data) - 100])
    with pytest.raises(CloudError, match="cut.pcd"):
        read_cloud(tmp_path / "cut.pcd")


def test_missing_and_unknown_cloud_files_are_clear_errors(tmp_path):
    with pytest.raises(CloudError, match="no such"):
        read_cloud(tmp_path / "nope.pcd")
    (tmp_path / "a.xyz").write_text("1 2 3\n")
    with pytest.raises(CloudError, match="unknown point-cloud format"):
        read_cloud(tmp_path / "a.xyz")


def test_ply_cloud_with_colours_is_read(tmp_path):
    import trimesh

    points = np.random.default_rng(1).normal(size=(50, 3))
    colours = np.tile([[10, 20, 30, 255]], (50, 1)).astype(np.uint8)
    trimesh.PointCloud(points, colors=colours).export(tmp_path / "c.ply")
    cloud = read_cloud(tmp_path / "c.ply")
    np.testing.assert_allclose(cloud.points, points, rtol=1e-5)
    assert cloud.colors[0].tolist() == [10, 20, 30]


@pytest.mark.skipif(not (DATA / "clouds" / "milk.pcd").is_file(), reason="objects data absent")
def test_real_binary_compressed_clouds_are_read():
    milk = read_cloud(DATA / "clouds" / "milk.pcd")
    assert (milk.width, milk.height, len(milk.finite())) == (13704, 1, 13704)
    scene = read_cloud(DATA / "clouds" / "mosd_test31.pcd")
    assert (scene.width, scene.height) == (640, 480)
    assert len(scene.finite()) == 170909 and set(np.unique(scene.labels // 10)) >= {0, 2, 3}


def write_obj(mesh: Mesh, path: Path) -> None:
    lines = [f"v {x} {y} {z} " for x, y, z in mesh.vertices]
    lines += [f"f {a + 1}//1 {b + 1}//1 {c + 1}//1" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")


def test_obj_and_off_with_glued_counts_give_the_same_mesh(tmp_path):
    mesh = make_object("bottle")
    write_obj(mesh, tmp_path / "b.obj")
    header = f"OFF{len(mesh.vertices)} {len(mesh.faces)} 0\n"
    body = "".join(f"{x} {y} {z}\n" for x, y, z in mesh.vertices)
    body += "".join(f"3 {a} {b} {c}\n" for a, b, c in mesh.faces)
    (tmp_path / "b.off").write_text(header + body)
    obj, off = load_mesh(tmp_path / "b.obj"), load_mesh(tmp_path / "b.off")
    np.testing.assert_allclose(obj.vertices, mesh.vertices, atol=1e-9)
    np.testing.assert_allclose(off.vertices, mesh.vertices, atol=1e-9)
    np.testing.assert_array_equal(off.faces, mesh.faces)


def test_mesh_without_faces_is_a_clear_error(tmp_path):
    (tmp_path / "empty.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(MeshError, match="empty.obj"):
        load_mesh(tmp_path / "empty.obj")
    (tmp_path / "bad.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n")
    with pytest.raises(MeshError, match="bad.off"):
        load_mesh(tmp_path / "bad.off")


def test_resting_pose_ignores_file_scale_and_up_axis():
    mug = make_object("mug")
    # the same mug, 1000 times larger and lying with its up axis along x
    turn = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)
    tilted = Mesh(mug.vertices @ turn.T * 1000 + 55.0, mug.faces)
    a, b = resting_pose(mug, 0.1), resting_pose(tilted, 0.1)
    for placed in (a, b):
        assert placed.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(
        np.sort(np.ptp(a.vertices, 0)), np.sort(np.ptp(b.vertices, 0)), atol=1e-3
    )
    # a mug settles upright (on its base), the base being the largest stable face
    assert np.ptp(a.vertices[:, 2]) == pytest.approx(np.ptp(b.vertices[:, 2]), abs=1e-3)


def test_pcd_camera_plays_clouds_in_order_and_names_a_damaged_one(tmp_path):
    from app.tabletop import load_depth_frame
    from hardware.pcd_camera import PcdCamera
    from hardware.protocols import DeviceError

    for k in range(2):
        write_pcd(organised_cloud(seed=k), tmp_path / f"{k}.pcd")
    camera = PcdCamera(tmp_path, load_depth_frame)
    camera.open()
    frames = [camera.read() for _ in range(3)]
    assert frames[0].points.shape == (6, 8, 3) and frames[0].colors.shape == (6, 8, 3)
    np.testing.assert_array_equal(frames[0].points, frames[2].points)  # looped round
    assert not np.array_equal(frames[0].points, frames[1].points, equal_nan=True)
    (tmp_path / "2.pcd").write_bytes(b"not a cloud")
    camera.open()
    with pytest.raises(DeviceError, match="2.pcd"):
        [camera.read() for _ in range(3)]
