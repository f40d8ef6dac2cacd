"""The object classifier and the classify_object / find activities, on built-in meshes."""

import threading
from dataclasses import replace

import numpy as np
import pytest

from app.commands.objects import cloud_of, split
from hardware.protocols import HeadPose
from hardware.sim.depth import SimulatedDepthCamera, TableObject, TableScene
from hardware.sim.head import SimulatedHead
from perception.esf import EsfSettings
from perception.meshes import Mesh, stable_poses
from perception.object_classifier import (
    ESF_BINS,
    ESF_COLUMNS,
    Descriptors,
    MeshItem,
    ModelError,
    ObjectClassifier,
    ObjectModel,
    describe_dataset,
    mesh_dataset,
    pooled_esf,
    stretched_copies,
    training_views,
    view_descriptors,
)
from perception.procedural_objects import make_object
from perception.render_views import ViewSettings, render_views, sample_oriented_surface
from perception.shape_features import LENGTH, NORMAL_BINS, SECTIONS, shape_features
from states.classify_object import ClassifyObject, FindObject, classify_cloud
from tests.test_pointcloud import write_obj

KINDS = ("ball", "bottle", "box")


@pytest.fixture(scope="module")
def model() -> ObjectModel:
    X, y = [], []
    for k, kind in enumerate(KINDS):
        for instance in (0, 1):
            views = ViewSettings(views=6, seed=10 * k + instance, surface_samples=40_000)
            features, _ = view_descriptors(make_object(kind, instance), views, EsfSettings(), None)
            X.append(features)
            y += [kind] * len(features)
    classifier = ObjectClassifier(n_estimators=60).fit(np.concatenate(X), np.array(y))
    return ObjectModel(classifier, EsfSettings(), ViewSettings(views=8), "test")


def test_unseen_instances_from_new_viewpoints_are_recognised(model):
    for kind in KINDS:
        views = render_views(make_object(kind, 5), ViewSettings(views=3, seed=99))
        labels = [model.classify(v.points).label for v in views]
        assert labels.count(kind) >= 2, (kind, labels)


def spoon_points(seed: int = 0) -> np.ndarray:
    """A flat spoon-like outline: a thin handle with a wide round bowl at one end."""
    rng = np.random.default_rng(seed)
    handle = np.column_stack([rng.uniform(0, 0.12, 3000), rng.uniform(-0.006, 0.006, 3000)])
    angle, radius = rng.uniform(0, 2 * np.pi, 3000), 0.025 * np.sqrt(rng.random(3000))
    bowl = np.column_stack([0.14 + radius * np.cos(angle), radius * np.sin(angle)])
    flat = np.vstack([handle, bowl])
    return np.column_stack([flat, rng.normal(0, 0.001, len(flat))])


def test_shape_features_ignore_scale_rotation_mirroring_and_point_order():
    spoon = spoon_points() + [0.0, 0.0, 0.8]  # in front of the sensor
    rng = np.random.default_rng(1)
    turn = np.linalg.qr(rng.normal(size=(3, 3)))[0]  # a rotation, or a mirroring one
    # turned about the sensor and moved along its rays: the sensor sees the same shape
    a, b = shape_features(spoon), shape_features(spoon @ turn.T * 7.0)
    assert a.shape == (LENGTH,)
    np.testing.assert_allclose(a, b, atol=1e-9)
    # in another point order the proportions and profiles stay exact; the normal
    # histograms are estimated from other sample points, so they agree closely
    c = shape_features(rng.permutation(spoon))
    normals = LENGTH - 5 * NORMAL_BINS
    np.testing.assert_allclose(c[:normals], a[:normals], atol=1e-9)
    assert np.abs(c[normals:] - a[normals:]).sum() / 5 < 0.1


def test_width_profile_finds_the_wide_end_of_a_spoon():
    spoon, knife = shape_features(spoon_points()), shape_features(spoon_points()[:3000])
    width = slice(5 + 8, 5 + 16)  # the width profile along the longest axis
    assert spoon[width][0] > 3 * spoon[width][-1]  # the bowl comes first, the handle last
    assert knife[width].max() < 1.5 * knife[width].min()  # a bar is equally wide throughout
    assert spoon[1] < 0.1 and spoon[0] > knife[0]  # flat; wider for its length than a bar


def revolved(radius, rng: np.random.Generator, handle: bool = False) -> np.ndarray:
    """The surface of revolution with `radius(z)` (z in 0..0.1 m), optionally with a handle."""
    z, angle = rng.uniform(0, 0.1, 6000), rng.uniform(0, 2 * np.pi, 6000)
    points = np.column_stack([radius(z) * np.cos(angle), radius(z) * np.sin(angle), z])
    if handle:
        a = rng.uniform(-np.pi / 2, np.pi / 2, 1500)  # a half ring beside the body
        ring = np.column_stack([0.03 + 0.025 * np.cos(a), 0 * a, 0.05 + 0.025 * np.sin(a)])
        points = np.vstack([points, ring])
    return points + rng.normal(0, 0.0005, points.shape)  # depth noise


def test_cross_sections_tell_round_from_square_a_neck_and_a_handle():
    rng = np.random.default_rng(3)
    start = 5 + 24 + 18  # proportions, profiles and grid come first
    spread, radius = slice(start, start + 3), slice(start + 7, start + 7 + SECTIONS)
    residual = slice(start + 7 + SECTIONS, start + 7 + 2 * SECTIONS)
    vase = shape_features(revolved(lambda z: 0.04 - 0.25 * z, rng))
    cylinder = shape_features(revolved(lambda z: 0.03 + 0 * z, rng))
    mug = shape_features(revolved(lambda z: 0.03 + 0 * z, rng, handle=True))
    side = rng.uniform(-0.03, 0.03, (6000, 2))
    faces = rng.integers(0, 2, 6000).astype(bool)
    side[faces, 0] = np.sign(side[faces, 0]) * 0.03  # points on the four sides of a box
    side[~faces, 1] = np.sign(side[~faces, 1]) * 0.03
    box = shape_features(np.column_stack([side, rng.uniform(0, 0.1, 6000)]))
    # round about one axis (residuals relative to the radius), a box is not
    assert cylinder[spread].min() < 0.03 and vase[spread].min() < 0.06 < 0.1 < box[spread].min()
    r = vase[radius]
    assert max(r[0], r[-1]) > 1.5 * min(r[0], r[-1])  # a vase narrows along its axis
    assert cylinder[radius].max() < 1.1 * cylinder[radius].min()  # a cylinder does not
    assert mug[residual].max() > 5 * cylinder[residual].max()  # a handle's slices fit no circle


def test_pooled_esf_sums_each_histograms_bins():
    values = np.arange(2 * 640, dtype=float).reshape(2, 640)
    pooled = pooled_esf(values)
    assert pooled.shape == (2, ESF_COLUMNS)
    np.testing.assert_allclose(pooled.sum(axis=1), values.sum(axis=1))
    np.testing.assert_allclose(pooled[0, ESF_BINS], values[0, 64 : 64 + 64 // ESF_BINS].sum())


def test_shape_features_reject_what_is_not_a_cloud():
    with pytest.raises(ValueError, match="N x 3"):
        shape_features(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="at least 3 finite points"):
        shape_features(np.array([[0, 0, 1.0], [np.nan, 0, 0], [1, 1, 1]]))


def test_stable_poses_of_a_brick_lie_flat_most_often():
    corners = np.array([[x, y, z] for x in (0, 4) for y in (0, 2) for z in (0, 1)], float)
    hull_faces = [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4]]
    hull_faces += [[2, 6, 7], [2, 7, 3], [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]]
    poses = stable_poses(Mesh(corners * 30.0, np.array(hull_faces)), size=0.2)
    heights = [np.ptp(m.vertices[:, 2]) for m, _ in poses]
    assert sum(p for _, p in poses) == pytest.approx(1.0)
    for placed, _ in poses:
        assert placed.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        assert np.ptp(placed.vertices, axis=0).max() == pytest.approx(0.2)
    likeliest = max(poses, key=lambda pose: pose[1])[0]
    assert np.ptp(likeliest.vertices[:, 2]) == pytest.approx(0.05)  # on its broad face
    assert {round(h, 3) for h in heights} <= {0.05, 0.1, 0.2} and len(poses) >= 2


def test_sampled_poses_render_a_mesh_in_more_than_its_likeliest_pose():
    mug = make_object("mug", 1)
    settings = ViewSettings(views=6, surface_samples=20_000, seed=3)
    likeliest = training_views(mug, settings)
    sampled = training_views(mug, replace(settings, poses="sampled"))
    again = training_views(mug, replace(settings, poses="sampled"))
    assert len(likeliest) == len(sampled) == 6
    assert [len(c) for c in sampled] == [len(c) for c in again]  # repeatable
    # a mug on its side shows a different outline: the two sets of views differ
    sizes = {round(float(np.ptp(c.points, axis=0).max()), 3) for c in sampled}
    assert sizes != {round(float(np.ptp(c.points, axis=0).max()), 3) for c in likeliest}
    with pytest.raises(ValueError, match="poses"):
        ViewSettings(poses="upside down")


def test_described_views_are_cached_and_read_back(tmp_path):
    for kind in ("ball", "box"):
        (tmp_path / "meshes" / kind).mkdir(parents=True)
        write_obj(make_object(kind, 1), tmp_path / "meshes" / kind / f"{kind}.obj")
    items = mesh_dataset(tmp_path / "meshes")
    views = ViewSettings(views=2, surface_samples=20_000)
    fresh = describe_dataset(items, views, EsfSettings(), cache=tmp_path / "cache")
    stored = sorted((tmp_path / "cache").glob("*.npz"))
    assert len(stored) == 2 and fresh.X.shape == (4, ESF_COLUMNS + LENGTH)
    again = describe_dataset(items, views, EsfSettings(), cache=tmp_path / "cache")
    np.testing.assert_allclose(again.X, fresh.X)
    # what is read back is the cache's ESF (not a new rendering): marked values come back
    with np.load(stored[0]) as f:
        parts = dict(f)
    parts["esf"][:] = 0.5
    np.savez(stored[0], **parts)
    marked = describe_dataset(items, views, EsfSettings(), cache=tmp_path / "cache").X
    assert (marked[:, :ESF_COLUMNS] == 0.5 * 64 / ESF_BINS).all(axis=1).sum() == 2
    other = describe_dataset(items, ViewSettings(views=1), EsfSettings(), cache=tmp_path / "cache")
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 4 and len(other.X) == 2


def test_stretched_copies_are_taller_or_squatter_and_cached_apart(tmp_path):
    (tmp_path / "meshes" / "box").mkdir(parents=True)
    (tmp_path / "meshes" / "ball").mkdir(parents=True)
    write_obj(make_object("box", 1), tmp_path / "meshes" / "box" / "box.obj")
    write_obj(make_object("ball", 1), tmp_path / "meshes" / "ball" / "ball.obj")
    items = mesh_dataset(tmp_path / "meshes")
    copies = stretched_copies(items, (0.5, 1.0, 2.0))
    assert [(c.label, c.family, c.stretch) for c in copies] == [
        (i.label, i.family, f) for f in (0.5, 2.0) for i in items
    ]
    # seen from the horizon (camera y is down), the box's height against its width grows
    # with the stretch
    settings = ViewSettings(views=1, elevation_deg=(0.0, 0.0), noise=False, surface_samples=10_000)
    box = make_object("box", 1)
    shapes = []
    for factor in (0.5, 1.0, 2.0):
        points = training_views(box, settings, stretch=factor)[0].points
        shapes.append(np.ptp(points[:, 1]) / np.ptp(points[:, 0]))
    assert shapes[0] < 0.7 * shapes[1] and shapes[2] > 1.4 * shapes[1]
    views = ViewSettings(views=4, surface_samples=20_000)
    data = describe_dataset(items + copies, views, EsfSettings(), cache=tmp_path / "cache")
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 6  # each stretch its own entry
    # a copy gets a quarter of the views; only views of the meshes as they are are original
    assert [int(np.sum(data.mesh == m)) for m in range(6)] == [4, 4, 1, 1, 1, 1]
    assert data.original.tolist() == [True] * 8 + [False] * 4
    with pytest.raises(ModelError, match="stretch -1"):
        stretched_copies(items, (-1.0,))


def test_empty_class_folder_is_a_clear_error(tmp_path):
    (tmp_path / "mug").mkdir()
    with pytest.raises(ModelError, match="mug"):
        mesh_dataset(tmp_path)


def test_instance_split_keeps_near_duplicate_families_on_one_side():
    items = tuple(
        MeshItem(label, None, family)
        for label, family in [
            ("a", "f1"),
            ("a", "f1"),
            ("a", "a2"),
            ("a", "a3"),
            ("b", "b1"),
            ("b", "b2"),
            ("b", "b3"),
        ]
    )
    mesh = np.repeat(np.arange(len(items)), 4)
    data = Descriptors(items, np.zeros((len(mesh), 640)), mesh, np.zeros(len(mesh)))
    for seed in range(5):
        train, test = split(data, "instances", seed)
        assert test.any() and train.any() and not (train & test).any()
        for family in {i.family for i in items}:
            rows = data.families == family
            assert train[rows].all() or test[rows].all()
        for label in "ab":  # every class keeps instances on both sides
            assert train[data.y == label].any() and test[data.y == label].any()
    train, test = split(data, "views", 0)
    for m in range(len(items)):  # every instance on both sides, different views
        assert train[mesh == m].sum() == 2 and test[mesh == m].sum() == 2


def test_stretched_copies_train_on_their_familys_side_and_are_never_tested():
    originals = [MeshItem(label, None, f"{label}{k}") for label in "ab" for k in range(3)]
    items = tuple(originals + [replace(i, stretch=1.4) for i in originals])
    mesh = np.repeat(np.arange(len(items)), 3)
    data = Descriptors(items, np.zeros((len(mesh), 640)), mesh, np.zeros(len(mesh)))
    plain = Descriptors(tuple(originals), data.X[:18], mesh[:18], data.points[:18])
    for how in ("instances", "views"):
        for seed in range(3):
            train, test = split(data, how, seed)
            assert not test[~data.original].any()
            # the meshes as they are split exactly as without the copies
            np.testing.assert_array_equal(test[:18], split(plain, how, seed)[1])
            if how == "instances":
                for family in {i.family for i in items}:
                    rows = data.families == family
                    assert train[rows].all() or not train[rows].any()


def table_camera(objects, pose=lambda: HeadPose(0.0, -25.0)):
    rng = np.random.default_rng(0)
    scene = TableScene(
        tuple(
            TableObject(k, *sample_oriented_surface(make_object(k, 2), 30_000, rng), x, y)
            for k, x, y in objects
        )
    )
    camera = SimulatedDepthCamera(scene, pose, seed=1)
    camera.open()
    return camera


def test_classify_object_answers_with_label_and_certainty(model):
    answers = []
    ClassifyObject(table_camera([("bottle", 0.75, 0.0)]), model, on_answer=answers.append).run(
        threading.Event()
    )
    assert answers[0].label == "bottle" and answers[0].probability > 0.5
    assert answers[0].sentence().startswith("This is a bottle, I am ")


def test_classify_answers_no_object_instead_of_guessing(model):
    camera = table_camera([])
    answer = ClassifyObject(camera, model).look()
    assert answer.label is None
    assert answer.sentence().rstrip(".") == "I can't find an object in front of me"
    empty = camera.read()
    empty.points[:] = np.nan  # the sensor saw nothing at all
    assert classify_cloud(cloud_of(empty), model).label is None


def test_cancelled_look_gives_no_answer(model):
    cancelled = threading.Event()
    cancelled.set()
    answers = []
    ClassifyObject(table_camera([("box", 0.75, 0.0)]), model, on_answer=answers.append).run(
        cancelled
    )
    assert answers == []


class StepClock:
    """Session time that advances the simulated head while an activity waits."""

    def __init__(self, head):
        self.head, self.t = head, 0.0

    def now(self):
        return self.t

    def sleep(self, seconds):
        self.head.step(seconds)
        self.t += seconds


def test_find_scans_and_points_the_head_at_the_object():
    head = SimulatedHead()
    head.open()
    # the bottle stands 35 degrees to the head's left
    x, y = 0.75 * np.cos(np.radians(35)), 0.75 * np.sin(np.radians(35))
    camera = table_camera([("bottle", x, y)], pose=head.position)
    seen = {}

    class Labeller:
        """Stands in for the forest: says bottle, and records where the head looked."""

        def classify(self, points):
            from perception.object_classifier import Prediction

            seen[head.position().pan] = len(points)
            return Prediction("bottle", 0.9)

    poses = [HeadPose(p, -25.0) for p in (-40.0, 0.0, 35.0, 70.0)]
    find = FindObject(
        "bottle", ClassifyObject(camera, Labeller(), head=head), head, StepClock(head), poses=poses
    )
    answer = find.find(threading.Event())
    # seen from pan 0 and pan 35: the head ends up facing the bottle
    assert answer.found and abs(answer.pose.pan - 35.0) < 4.0
    assert abs(head.position().pan - answer.pose.pan) < 1.5
    looked = {round(pan) for pan in seen}
    assert {0, 35} <= looked and -40 not in looked
    assert find.sentence(answer).rstrip(".") == "Here is the bottle"
