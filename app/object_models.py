"""Object models on disk: saving and loading them safely, and the cached built-in model.

Models are stored with skops, never pickle: loading refuses any type that is not a plain
scikit-learn/numpy one, since a model file may come from anyone. perception/ trains and
uses models; keeping files is the app's business.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from perception.esf import EsfSettings
from perception.object_classifier import ModelError, ObjectClassifier, ObjectModel
from perception.procedural_objects import builtin_model, builtin_training_hash
from perception.render_views import ViewSettings

FORMAT = "eva-object-model/3"  # /2: ESF and shape features; /3: pooled ESF, extra trees
# the one type a fitted forest holds beyond skops's default trust (the trees' arrays)
TRUSTED = ("sklearn.tree._tree.Tree",)


def save_model(model: ObjectModel, path: str | os.PathLike[str]) -> None:
    """Write the model (skops format) atomically: a failed save keeps the old file."""
    import skops.io

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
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
    partial = path.with_name(path.name + ".partial")
    skops.io.dump(state, partial)
    os.replace(partial, path)


def load_model(path: str | os.PathLike[str]) -> ObjectModel:
    """Read a model saved by `save_model`, refusing files that would run foreign code."""
    import skops.io

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    try:
        untrusted = skops.io.get_untrusted_types(file=path)
    except Exception as err:
        raise ModelError(f"{path}: not an Eva object model ({type(err).__name__}: {err})") from err
    foreign = [t for t in untrusted if t not in TRUSTED]
    if foreign:
        raise ModelError(f"{path}: model holds types that are not trusted: {', '.join(foreign)}")
    state = skops.io.load(path, trusted=list(untrusted))
    if not isinstance(state, dict) or not str(state.get("format", "")).startswith("eva-object"):
        raise ModelError(f"{path}: not an Eva object model (format {FORMAT} expected)")
    if state["format"] != FORMAT:
        raise ModelError(
            f"{path}: model format {state['format']} is from an older Eva ({FORMAT} expected);"
            " train it again with `eva objects train`"
        )
    classifier = ObjectClassifier(**state["params"])
    classifier.forest_ = state["forest"]
    classifier.classes_ = classifier.forest_.classes_
    views = {k: tuple(v) if isinstance(v, list) else v for k, v in state["views"].items()}
    return ObjectModel(
        classifier, EsfSettings(**state["esf"]), ViewSettings(**views), state["training_hash"]
    )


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
    path = Path(data) / "objects" / "default.skops"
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


def load_object_model(
    path: str, data: Path, progress: Callable[[int, int, str], None] | None = None
) -> ObjectModel:
    """The model at `path`; else the one `eva objects train` saved under the data directory;
    else the built-in objects' model (trained on first use and cached)."""
    if path:
        return load_model(path)
    trained = data / "objects" / "model.skops"
    if trained.is_file():
        return load_model(trained)
    return default_model(data, progress=progress)
