"""Object model files crafted to hold only trusted types but unusable contents (#16).

The trees are walked by compiled code that trusts their arrays: before `load_model`
checked them, an out-of-range child or feature index crashed `eva objects classify`
and a session at "what is this" (exit 139). The crash cases run `eva` in a child
process, so a regression fails the test instead of killing the test run.
"""

import os
import re

import numpy as np
import pytest
import skops.io
from eva_cli import run_eva

from app.cli import main
from app.config import Config, set_value
from app.devices import build, session_language
from app.object_models import FEATURES, load_model, save_model
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from perception.esf import EsfSettings
from perception.object_classifier import ModelError, ObjectClassifier, ObjectModel
from perception.pointcloud import write_pcd
from perception.render_views import ViewSettings
from speech.command_file import TimedCommand
from tests.test_objects_cli import labelled_scene


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A real (tiny) model of Eva's descriptor width, saved as Eva saves it."""
    rng = np.random.default_rng(0)
    X, y = rng.random((40, FEATURES)), np.array(["ball", "box"] * 20)
    model = ObjectModel(
        ObjectClassifier(n_estimators=3).fit(X, y), EsfSettings(), ViewSettings(), "crafted"
    )
    path = tmp_path_factory.mktemp("models") / "good.skops"
    save_model(model, path)
    return path


@pytest.fixture(scope="module")
def cloud(tmp_path_factory):
    path = tmp_path_factory.mktemp("clouds") / "scene.pcd"
    write_pcd(labelled_scene(), path)
    return path


def craft(good, path, poke):
    """`good`'s state changed by `poke(state)`, written to `path` with skops."""
    state = skops.io.load(good, trusted=skops.io.get_untrusted_types(file=good))
    poke(state)
    skops.io.dump(state, path)
    return path


def poke_tree(change, n_classes=None):
    """A poke that rebuilds the first tree with `change(nodes, values)` applied to copies
    of its arrays (a fitted tree's own arrays are read-only); `values` may be replaced by
    returning new ones, for `n_classes` other than the forest's."""
    from sklearn.tree._tree import Tree

    def poke(state):
        estimator = state["forest"].estimators_[0]
        old = estimator.tree_
        assert old.node_count > 1  # node 0 is a split
        tree_state = dict(old.__getstate__())
        nodes, values = tree_state["nodes"].copy(), tree_state["values"].copy()
        replaced = change(nodes, values)
        tree_state["nodes"] = nodes
        tree_state["values"] = values if replaced is None else replaced
        classes = np.array([n_classes or old.n_classes[0]], dtype=np.intp)
        tree = Tree(old.n_features, classes, old.n_outputs)
        tree.__setstate__(tree_state)
        estimator.tree_ = tree

    return poke


def left_child(nodes, values):
    nodes["left_child"][0] = 10**6


def right_child_itself(nodes, values):
    nodes["right_child"][0] = 0  # a loop: a walk that goes right never ends


def feature_beyond(nodes, values):
    nodes["feature"][0] = 10**9  # far past the row: unmapped memory


def feature_negative(nodes, values):
    nodes["feature"][0] = -5


def nan_threshold(nodes, values):
    nodes["threshold"][0] = np.nan


def nan_value(nodes, values):
    values[0, 0, 0] = np.nan


def three_classes(nodes, values):
    return np.zeros((len(nodes), 1, 3))


# The trees' arrays: each of the first three crashed or hung the classifier.
WALKING = {
    "child out of range": (left_child, "a child index out of range"),
    "child pointing back": (right_child_itself, "a child index out of range"),
    "feature out of range": (feature_beyond, "a feature index out of range 0..149"),
    "negative feature": (feature_negative, "a feature index out of range"),
}


def _delete(key):
    return lambda state: state.pop(key)


def _set(key, value):
    return lambda state: state.__setitem__(key, value)


def _set_in(key, field, value):
    return lambda state: state[key].__setitem__(field, value)


def _forest(attribute, value):
    return lambda state: setattr(state["forest"], attribute, value)


# Whatever else a file may hold: each a one-line refusal, never a traceback.
SAFE = {
    "NaN threshold": (poke_tree(nan_threshold), "a threshold that is not a finite number"),
    "wrong value shape": (
        poke_tree(three_classes, n_classes=3),
        r"tree 0: values of shape \(\d+, 1, 3\), not \(\d+, 1, 2\)",
    ),
    "NaN value": (poke_tree(nan_value), "tree 0: a value that is not a finite count"),
    "missing params": (_delete("params"), r"keys missing: \['params'\]"),
    "unexpected key": (_set("extra", 1), r"unexpected: \['extra'\]"),
    "params not a dict": (_set("params", [3]), "params must be a dict"),
    "n_estimators a string": (_set_in("params", "n_estimators", "3"), "n_estimators"),
    "max_features unknown": (_set_in("params", "max_features", "all"), "max_features 'all'"),
    "training_hash a number": (_set("training_hash", 5), "training_hash is not a string"),
    "esf samples a string": (_set_in("esf", "samples", "many"), "esf samples = 'many'"),
    "esf samples huge": (_set_in("esf", "samples", 10**12), "esf samples .* out of range"),
    "unknown esf setting": (_set_in("esf", "bins", 4), "esf has no setting 'bins'"),
    "views poses unknown": (_set_in("views", "poses", "floating"), "views: "),
    "views distance a string": (_set_in("views", "distance_m", "far"), "views distance_m"),
    "forest a dict": (_set("forest", {"trees": []}), "forest is a dict"),
    "classes numbers": (_forest("classes_", np.array([0, 1])), "classes_ is not a 1-D array"),
    "classes empty": (_forest("classes_", np.array([], dtype="<U3")), "two or more"),
    "too few trees": (
        lambda state: state["forest"].estimators_.pop(),
        "forest has no list of 3 estimators_",
    ),
    "other feature count": (_forest("n_features_in_", 4), "takes 4 features"),
}


def classify(capsys, model, cloud):
    code = main(["objects", "classify", str(cloud), "--model", str(model)])
    out = capsys.readouterr()
    return code, out.out, out.err


def refused_in_one_line(err: str, path, reason: str) -> bool:
    lines = err.splitlines()
    return (
        len(lines) == 1
        and re.fullmatch(
            rf"eva: {re.escape(str(path))}: not an Eva object model: .*{reason}.*", lines[0]
        )
        is not None
    )


def test_the_crafted_model_untouched_loads_and_classifies(good, tmp_path, cloud, capsys):
    """The crafting itself (load, rebuild a tree unchanged, dump) leaves a working model:
    what the other tests refuse is their poke."""
    path = craft(good, tmp_path / "same.skops", poke_tree(lambda nodes, values: None))
    assert load_model(path).classes == ("ball", "box")
    code, out, err = classify(capsys, path, cloud)
    assert code == 0 and out.startswith("This is a b") and err == ""


@pytest.mark.parametrize("case", WALKING)
def test_tree_arrays_that_crashed_the_classifier_are_refused(good, tmp_path, cloud, case):
    change, reason = WALKING[case]
    path = craft(good, tmp_path / "bad.skops", poke_tree(change))
    with pytest.raises(ModelError, match=f"bad.skops: not an Eva object model: tree 0: {reason}"):
        load_model(path)
    result = run_eva("objects", "classify", cloud, "--model", path, timeout=120)
    assert result.returncode == 2, result.stderr  # not -11 (SIGSEGV), no hang
    assert refused_in_one_line(result.stderr, path, reason), result.stderr


@pytest.mark.parametrize("case", SAFE)
def test_malformed_models_are_refused_in_one_line(good, tmp_path, cloud, capsys, case):
    poke, reason = SAFE[case]
    path = craft(good, tmp_path / "bad.skops", poke)
    with pytest.raises(ModelError, match=f"bad.skops: not an Eva object model: .*{reason}"):
        load_model(path)
    code, out, err = classify(capsys, path, cloud)
    assert code == 2 and out == "" and refused_in_one_line(err, path, reason), err


def test_a_file_that_is_not_a_dict_is_refused(tmp_path, cloud, capsys):
    skops.io.dump(["eva-object-model/3"], tmp_path / "list.skops")
    with pytest.raises(ModelError, match="list.skops: not an Eva object model: a list"):
        load_model(tmp_path / "list.skops")
    code, _, err = classify(capsys, tmp_path / "list.skops", cloud)
    assert code == 2 and refused_in_one_line(err, tmp_path / "list.skops", "a list, not a dict")


def test_a_foreign_type_stays_refused(good, tmp_path, cloud, capsys):
    path = craft(good, tmp_path / "system.skops", _set("training_hash", os.system))
    reason = "it holds types that are not trusted: posix.system"
    with pytest.raises(ModelError, match=reason):
        load_model(path)
    code, _, err = classify(capsys, path, cloud)
    assert code == 2 and refused_in_one_line(err, path, reason), err


def test_a_session_with_a_bad_model_answers_what_is_this_and_parks_at_goodbye(good, tmp_path):
    """A watched session loads the model in the background: the bad one is refused there,
    "what is this" says something went wrong, and the session goes on to goodbye."""
    path = craft(good, tmp_path / "bad.skops", poke_tree(left_child))
    config = Config()
    for key, value in {
        "speaker.kind": "transcript",
        "objects.depth": "sim",
        "objects.model": str(path),
    }.items():
        set_value(config, key, value)
    built = build(config, simulated=True, data=tmp_path / "data")
    robot = built.robot
    robot.objects.background = True
    assert robot.objects.wait(timeout=60)
    assert "not an Eva object model: tree 0: a child index" in str(robot.objects.error)
    commands = [TimedCommand(1.0, "what is this", 1), TimedCommand(4.0, "hello", 2)]
    commands.append(TimedCommand(6.0, "goodbye", 3))
    session = SimulatedSession(
        robot, built.world, session_language(config), CommandSchedule(commands)
    )
    chart = session.run()
    assert robot.speaker.transcript == [
        "Let me have a look at it.",
        "Something went wrong. I stopped.",
        "Hello, I am Eva.",
        "Goodbye!",
    ]
    assert chart.visited[-2:] == ["response", "end"] and chart.is_terminated
    assert any("not an Eva object model" in p for p in chart.problems)
    head = robot.head
    pose, park = head.pose_exact(), head.limits.clamp(robot.park_pose)
    assert abs(pose.pan - park.pan) < 1.0 and abs(pose.tilt - park.tilt) < 1.0  # as _park
    with pytest.raises(Exception, match="before open"):
        head.position()  # parked and released
