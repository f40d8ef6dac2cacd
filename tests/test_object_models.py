"""Object models on disk: saved and loaded back, never unpickled, the built-in one cached."""

import pickle

import numpy as np
import pytest

from app.object_models import FEATURES, FORMAT, default_model, load_model, save_model
from perception.esf import EsfSettings
from perception.object_classifier import ModelError, ObjectClassifier, ObjectModel, view_descriptors
from perception.procedural_objects import CLASSES, make_object
from perception.render_views import ViewSettings, render_views

KINDS = ("ball", "bottle", "box")


@pytest.fixture(scope="module")
def model() -> ObjectModel:
    X, y = [], []
    for k, kind in enumerate(KINDS):
        views = ViewSettings(views=4, seed=k, surface_samples=20_000)
        features, _ = view_descriptors(make_object(kind, 0), views, EsfSettings(), None)
        X.append(features)
        y += [kind] * len(features)
    classifier = ObjectClassifier(n_estimators=20).fit(np.concatenate(X), np.array(y))
    return ObjectModel(classifier, EsfSettings(), ViewSettings(views=4), "test")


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


def test_a_model_of_an_older_format_asks_to_be_trained_again(tmp_path):
    import skops.io

    skops.io.dump({"format": "eva-object-model/1", "forest": None}, tmp_path / "old.skops")
    with pytest.raises(ModelError, match="old.skops.*train it again"):
        load_model(tmp_path / "old.skops")
    assert FORMAT != "eva-object-model/1"


def test_default_model_is_trained_once_then_loaded_from_the_data_dir(tmp_path):
    trained = []
    progress = lambda done, total, what: trained.append((done, total, what))  # noqa: E731
    first = default_model(tmp_path, instances=1, views=1, progress=progress)
    steps = len(CLASSES) + 1  # a step per mesh, then the forest
    assert first.classes == tuple(sorted(CLASSES)) and len(trained) == steps
    assert [t[:2] for t in trained] == [(k, steps) for k in range(steps)]
    assert trained[-1][2] == "fitting the forest"
    again = default_model(tmp_path, instances=1, views=1, progress=progress)
    assert len(trained) == steps  # nothing re-rendered: the cache was used
    assert again.training_hash == first.training_hash
    (tmp_path / "objects" / "default.skops").write_bytes(b"garbage")
    rebuilt = default_model(tmp_path, instances=1, views=1, progress=progress)
    assert len(trained) == 2 * steps and rebuilt.classes == first.classes


def test_every_setting_a_classifier_may_be_trained_with_loads_back(tmp_path):
    """The load checks refuse malformed files (tests/bad_input/test_crafted_models.py),
    not models trained with other legal scikit-learn settings."""
    rng = np.random.default_rng(1)
    X, y = rng.random((30, FEATURES)), np.array(["cup", "mug", "vase"] * 10)
    for k, (features, seed) in enumerate([(0.5, None), (7, 3), ("log2", 0), (None, 1)]):
        classifier = ObjectClassifier(n_estimators=2, max_features=features, random_state=seed)
        model = ObjectModel(classifier.fit(X, y), EsfSettings(samples=500), ViewSettings(), "t")
        save_model(model, tmp_path / f"m{k}.skops")
        back = load_model(tmp_path / f"m{k}.skops")
        assert back.classes == ("cup", "mug", "vase") and back.esf.samples == 500
        assert (back.classifier.predict(X) == model.classifier.predict(X)).all()
