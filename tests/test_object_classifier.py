"""The object classifier and the classify_object / find activities, on built-in meshes."""

import pickle
import threading

import numpy as np
import pytest

from app.commands.objects import cloud_of, split
from hardware.protocols import HeadPose
from hardware.sim.depth import SimulatedDepthCamera, TableObject, TableScene
from hardware.sim.head import SimulatedHead
from perception.esf import EsfSettings
from perception.object_classifier import (
    Descriptors,
    MeshItem,
    ModelError,
    ObjectClassifier,
    ObjectModel,
    load_model,
    mesh_dataset,
    save_model,
    view_descriptors,
)
from perception.procedural_objects import make_object
from perception.render_views import ViewSettings, render_views, sample_surface
from states.classify_object import ClassifyObject, FindObject, classify_cloud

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


def test_saved_model_loads_with_the_same_answers_and_settings(model, tmp_path):
    save_model(model, tmp_path / "m.skops")
    back = load_model(tmp_path / "m.skops")
    assert back.classes == KINDS and back.training_hash == "test"
    assert back.esf == model.esf and back.views == model.views
    view = render_views(make_object("box", 3), ViewSettings(views=1, seed=4))[0]
    assert back.classify(view.points) == model.classify(view.points)


def test_a_pickle_is_never_loaded_as_a_model(tmp_path):
    (tmp_path / "evil.skops").write_bytes(pickle.dumps({"format": "eva-object-model/1"}))
    with pytest.raises(ModelError, match="evil.skops"):
        load_model(tmp_path / "evil.skops")


def test_failed_save_keeps_the_previous_model(model, tmp_path):
    path = tmp_path / "m.skops"
    save_model(model, path)
    before = path.read_bytes()
    broken = ObjectModel(ObjectClassifier(), model.esf, model.views, "x")  # never fitted
    with pytest.raises(AttributeError):
        save_model(broken, path)
    assert path.read_bytes() == before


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


def table_camera(objects, pose=lambda: HeadPose(0.0, -25.0)):
    rng = np.random.default_rng(0)
    scene = TableScene(
        tuple(
            TableObject(k, sample_surface(make_object(k, 2), 30_000, rng), x, y)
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
    assert answer.sentence() == "I can't find an object in front of me"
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
    assert find.sentence(answer) == "Here is the bottle"


def test_default_model_is_trained_once_then_loaded_from_the_data_dir(tmp_path):
    from perception.procedural_objects import CLASSES, default_model

    trained = []
    first = default_model(tmp_path, instances=1, views=1, progress=trained.append)
    assert first.classes == tuple(sorted(CLASSES)) and len(trained) == len(CLASSES)
    again = default_model(tmp_path, instances=1, views=1, progress=trained.append)
    assert len(trained) == len(CLASSES)  # nothing re-rendered: the cache was used
    assert again.training_hash == first.training_hash
    (tmp_path / "objects" / "default.skops").write_bytes(b"garbage")
    rebuilt = default_model(tmp_path, instances=1, views=1, progress=trained.append)
    assert len(trained) == 2 * len(CLASSES) and rebuilt.classes == first.classes
