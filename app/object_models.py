"""Object models on disk: saving and loading them safely, and the cached built-in model.

Models are stored with skops, never pickle: loading refuses any type that is not a plain
scikit-learn/numpy one, since a model file may come from anyone, and checks every value
and array of what it loaded, since the trees' compiled code trusts them. perception/
trains and uses models; keeping files is the app's business.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from app.paths import make_private, private_dir, write_private
from perception.esf import EsfSettings
from perception.object_classifier import ESF_COLUMNS, ModelError, ObjectClassifier, ObjectModel
from perception.procedural_objects import builtin_model, builtin_training_hash
from perception.render_views import ViewSettings
from perception.shape_features import LENGTH as SHAPE_FEATURES

FORMAT = "eva-object-model/3"  # /2: ESF and shape features; /3: pooled ESF, extra trees
# the one type a fitted forest holds beyond skops's default trust (the trees' arrays)
TRUSTED = ("sklearn.tree._tree.Tree",)


def save_model(model: ObjectModel, path: str | os.PathLike[str]) -> None:
    """Write the model (skops format, 0600) atomically: a failed save keeps the old file."""
    import skops.io

    path = Path(path)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    state = {
        "format": FORMAT,
        "forest": model.classifier.forest_,
        "params": {
            k: getattr(model.classifier, k)
            for k in ("n_estimators", "max_features", "min_samples_leaf", "random_state")
        },
        "esf": asdict(model.esf),
        "views": {
            k: list(v) if isinstance(v, tuple) else v for k, v in asdict(model.views).items()
        },
        "training_hash": model.training_hash,
    }
    write_private(path, skops.io.dumps(state))


def load_model(path: str | os.PathLike[str]) -> ObjectModel:
    """Read a model saved by `save_model`, refusing files that would run foreign code.

    The trees are compiled code that trusts its arrays: a child or feature index out of
    range reads past them (a crash, not an exception), so every array is checked here
    before the model is used; anything unexpected is a ModelError naming the file.
    """
    import skops.io

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    try:
        untrusted = skops.io.get_untrusted_types(file=path)
        foreign = [t for t in untrusted if t not in TRUSTED]
        if foreign:
            raise _Invalid(f"it holds types that are not trusted: {', '.join(foreign)}")
        state = skops.io.load(path, trusted=list(untrusted))
        _check_format(state)
        return _model(state)
    except _OldFormat as err:
        raise ModelError(
            f"{path}: model format {err} is from an older Eva ({FORMAT} expected);"
            " train it again with `eva objects train`"
        ) from None
    except _Invalid as err:
        raise ModelError(f"{path}: not an Eva object model: {err}") from None
    except Exception as err:  # noqa: BLE001 - whatever a damaged file makes skops raise
        raise ModelError(f"{path}: not an Eva object model: {type(err).__name__}: {err}") from None


class _Invalid(Exception):
    """Why a loaded state is not a model `save_model` could have written."""


class _OldFormat(Exception):
    """A model of an earlier FORMAT: the message is its format."""


KEYS = {"format", "forest", "params", "esf", "views", "training_hash"}
PARAMS = {"n_estimators", "max_features", "min_samples_leaf", "random_state"}
FEATURES = ESF_COLUMNS + SHAPE_FEATURES  # the width of perception's `describe`
MAX_ESF_SAMPLES = 1_000_000  # 50x the default: more would make each "what is this" hang


def _check_format(state: object) -> None:
    if not isinstance(state, dict):
        raise _Invalid(f"a {type(state).__name__}, not a dict")
    fmt = state.get("format")
    if not (isinstance(fmt, str) and fmt.startswith("eva-object")):
        raise _Invalid(f"format {fmt!r} ({FORMAT} expected)")
    if fmt != FORMAT:
        raise _OldFormat(fmt)
    if set(state) != KEYS:
        missing, extra = sorted(KEYS - set(state)), sorted(set(state) - KEYS)
        raise _Invalid(f"keys missing: {missing}, unexpected: {extra}")


def _model(state: dict) -> ObjectModel:
    """The ObjectModel of a state whose every part has been checked."""
    if not isinstance(state["training_hash"], str):
        raise _Invalid("training_hash is not a string")
    params = _params(state["params"])
    forest = state["forest"]
    _check_forest(forest, params["n_estimators"])
    forest.n_jobs = 1  # the file's thread count is not Eva's: one, as everything else
    esf = EsfSettings(**_settings("esf", state["esf"], EsfSettings))
    if not 1 <= esf.samples <= MAX_ESF_SAMPLES or esf.seed < 0:
        raise _Invalid(f"esf samples {esf.samples} / seed {esf.seed} out of range")
    views = _settings("views", state["views"], ViewSettings)
    try:
        views = ViewSettings(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in views.items()}
        )
    except ValueError as err:
        raise _Invalid(f"views: {err}") from None
    classifier = ObjectClassifier(**params)
    classifier.forest_ = forest
    classifier.classes_ = forest.classes_
    return ObjectModel(classifier, esf, views, state["training_hash"])


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _params(params: object) -> dict:
    if not isinstance(params, dict) or set(params) != PARAMS:
        raise _Invalid(f"params must be a dict of {sorted(PARAMS)}")
    n, leaf, seed, features = (
        params["n_estimators"],
        params["min_samples_leaf"],
        params["random_state"],
        params["max_features"],
    )
    if not (_is_int(n) and n >= 1 and _is_int(leaf) and leaf >= 1):
        raise _Invalid("params n_estimators and min_samples_leaf must be positive integers")
    if not (seed is None or _is_int(seed)):
        raise _Invalid("params random_state must be an integer or None")
    fraction = isinstance(features, float) and 0.0 < features <= 1.0
    if not (
        features in ("sqrt", "log2", None) or fraction or (_is_int(features) and features >= 1)
    ):
        raise _Invalid(f"params max_features {features!r} is no scikit-learn max_features")
    return params


def _settings(name: str, values: object, kind: type) -> dict:
    """`values` as keyword arguments of the dataclass `kind`, each of its field's type."""
    if not isinstance(values, dict):
        raise _Invalid(f"{name} is not a dict")
    defaults = {f.name: f.default for f in fields(kind)}
    for key, value in values.items():
        if key not in defaults:
            raise _Invalid(f"{name} has no setting {key!r}")
        default = defaults[key]
        if isinstance(default, tuple):
            ok = isinstance(value, list | tuple) and len(value) == len(default)
            ok = ok and all(_is_number(v) for v in value)
        elif isinstance(default, bool) or isinstance(default, str):
            ok = type(value) is type(default)
        elif isinstance(default, int):
            ok = _is_int(value)
        else:
            ok = _is_number(value)
        if not ok:
            raise _Invalid(f"{name} {key} = {value!r}: a {type(default).__name__} expected")
    return values


def _is_number(value: object) -> bool:
    return (_is_int(value) or isinstance(value, float)) and math.isfinite(value)


def _check_forest(forest: object, n_estimators: int) -> None:
    """The forest `ObjectClassifier.fit` makes, with trees its compiled code can walk."""
    from sklearn.ensemble import ExtraTreesClassifier
    from sklearn.tree import ExtraTreeClassifier

    if type(forest) is not ExtraTreesClassifier:
        raise _Invalid(f"forest is a {type(forest).__name__}, not an ExtraTreesClassifier")
    classes = getattr(forest, "classes_", None)
    if not (isinstance(classes, np.ndarray) and classes.ndim == 1 and classes.dtype.kind == "U"):
        raise _Invalid("forest classes_ is not a 1-D array of names")
    if len(classes) < 2 or len(set(classes.tolist())) != len(classes):
        raise _Invalid("forest classes_ must be two or more different names")
    n_features = getattr(forest, "n_features_in_", None)
    if n_features != FEATURES:
        raise _Invalid(f"forest takes {n_features!r} features, Eva's descriptor has {FEATURES}")
    if getattr(forest, "n_outputs_", None) != 1 or getattr(forest, "n_classes_", None) != len(
        classes
    ):
        raise _Invalid("forest n_outputs_ / n_classes_ do not match one output of its classes")
    trees = getattr(forest, "estimators_", None)
    if not (isinstance(trees, list) and len(trees) == n_estimators):
        raise _Invalid(f"forest has no list of {n_estimators} estimators_")
    for k, tree in enumerate(trees):
        if type(tree) is not ExtraTreeClassifier:
            raise _Invalid(f"tree {k} is a {type(tree).__name__}, not an ExtraTreeClassifier")
        if (
            getattr(tree, "n_features_in_", None) != n_features
            or getattr(tree, "n_outputs_", None) != 1
            or getattr(tree, "n_classes_", None) != len(classes)
        ):
            raise _Invalid(f"tree {k} does not match the forest's features and classes")
        reason = _tree_problem(getattr(tree, "tree_", None), n_features, len(classes))
        if reason:
            raise _Invalid(f"tree {k}: {reason}")


def _tree_problem(tree: object, n_features: int, n_classes: int) -> str | None:
    """Why the compiled tree's arrays could not be walked safely, or None."""
    from sklearn.tree._tree import Tree

    if type(tree) is not Tree:
        return "tree_ is not a fitted tree"
    if tree.n_features != n_features:
        return f"{tree.n_features} features, the forest has {n_features}"
    count = tree.node_count
    if not 1 <= count <= tree.capacity:  # the arrays below are `count` long: check first
        return f"node_count {count} outside 1..{tree.capacity} (its nodes)"
    value = tree.value  # (nodes, outputs, classes): one output of the forest's classes
    if value.shape != (count, 1, n_classes):
        return f"values of shape {value.shape}, not ({count}, 1, {n_classes})"
    if not (np.isfinite(value) & (value >= 0)).all():
        return "a value that is not a finite count"
    left, right = tree.children_left, tree.children_right
    feature, threshold = tree.feature, tree.threshold
    nodes = np.arange(count)
    leaf = (left == -1) & (right == -1)
    split = ~leaf
    if (
        not ((left[split] > nodes[split]) & (left[split] < count)).all()
        or not ((right[split] > nodes[split]) & (right[split] < count)).all()
    ):
        return "a child index out of range (each must be a later node, or -1 for a leaf)"
    if not ((feature[split] >= 0) & (feature[split] < n_features)).all():
        return f"a feature index out of range 0..{n_features - 1}"
    if not np.isfinite(threshold[split]).all():
        return "a threshold that is not a finite number"
    return None


def default_model(
    data: str | os.PathLike[str],
    instances: int = 3,
    views: int = 24,
    progress: Callable[[int, int, str], None] | None = None,
) -> ObjectModel:
    """The built-in classes' model, trained on first use and cached under `data`.

    A cached model is used only when it was trained from the same built-in meshes and
    settings (its training hash says so); otherwise, or if it is damaged, it is trained again.
    """
    path = models_dir(data) / "default.skops"
    if path.is_file():
        try:
            model = load_model(path)
            if model.training_hash == builtin_training_hash(instances, views):
                return model
        except ModelError:
            pass  # a damaged cache is simply rebuilt
    model = builtin_model(instances, views, progress)
    save_model(model, path)
    return model


def models_dir(data: str | os.PathLike[str]) -> Path:
    """The data directory's folder of object models, private (0700, its files 0600) also
    when an older Eva made it 0755 and its models 0644."""
    folder = private_dir(Path(data) / "objects")
    for path in folder.iterdir():
        make_private(path)
    return folder


def load_object_model(
    path: str, data: Path, progress: Callable[[int, int, str], None] | None = None
) -> ObjectModel:
    """The model at `path`; else the one `eva objects train` saved under the data directory;
    else the built-in objects' model (trained on first use and cached)."""
    if path:
        return load_model(path)
    trained = models_dir(data) / "model.skops"
    if trained.is_file():
        return load_model(trained)
    return default_model(data, progress=progress)
