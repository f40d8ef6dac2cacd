"""The object classifier: a random forest on ESF descriptors of views rendered from meshes.

Thesis 5.3: one folder of meshes per class, clouds rendered from many viewpoints,
ESF per view, a random forest. The forest sees each ESF histogram pooled into
ESF_BINS coarse bins, followed by a few cheap shape features
(perception/shape_features.py: proportions, profiles, roundness); the forest is an
extremely randomised one (scikit-learn's ExtraTreesClassifier). Each of these
lifts accuracy on object instances the forest never saw (64 fine bins let trees
learn the noise of one mesh's views), as do training copies of each mesh
stretched and squashed in height (`stretched_copies`). The trained
model is stored with skops (no pickle: loading refuses any type that is not a
plain scikit-learn/numpy one, app/object_models.py) together with its classes, the
ESF and view settings and a hash of the meshes.
"""

from __future__ import annotations

import csv
import hashlib
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from perception.esf import BINS, EsfSettings, esf
from perception.meshes import MESH_SUFFIXES, Mesh, MeshError, load_mesh, mesh_files, stable_poses
from perception.pointcloud import Cloud
from perception.render_views import ViewSettings, render_views
from perception.shape_features import shape_features

# height factors of the stretched training copies of each mesh (see `stretched_copies`)
STRETCHES = (0.7, 1.4)
# bins per ESF histogram the forest sees (the descriptor's 64 summed in groups), and the
# descriptor columns they make, before the shape features
ESF_BINS = 4
ESF_COLUMNS = 10 * ESF_BINS


class ModelError(ValueError):
    """A model file or training set that cannot be used; the message names it and why."""


@dataclass(frozen=True)
class Prediction:
    """The forest's answer for one cloud: best label, its probability, and all of them."""

    label: str
    probability: float
    probabilities: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class MeshItem:
    """One mesh of a training set: its class, file and near-duplicate family.

    `stretch` scales the mesh's height in its resting pose: a stretched or squashed
    training copy (1.0 is the mesh as it is).
    """

    label: str
    path: Path
    family: str
    stretch: float = 1.0


def mesh_dataset(
    folder: str | os.PathLike[str], skipped: list[str] | None = None
) -> list[MeshItem]:
    """The meshes of a folder with one sub-folder per class; families from a manifest.csv.

    A `manifest.csv` (in the folder or its parent) with columns `path` and
    `near_duplicate_family` groups near-duplicate meshes so a split keeps them together.
    An empty class folder is an error; given `skipped`, it is left out instead, and so is
    every file of a class folder that is no mesh, each with a message naming it and why.
    """
    root = Path(folder)
    if not root.is_dir():
        raise ModelError(f"{root}: no such mesh folder")
    classes = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not classes:
        raise ModelError(f"{root}: no class folders (expected one sub-folder of meshes per class)")
    families = _families(root)
    suffixes = ", ".join(MESH_SUFFIXES)
    items = []
    for folder_ in classes:
        files = mesh_files(folder_)
        if skipped is not None:
            others = sorted(set(folder_.iterdir()) - set(files))
            skipped += [f"{p}: not a mesh file ({suffixes})" for p in others if p.name[0] != "."]
        if not files:
            if skipped is None:
                raise ModelError(f"{folder_}: class folder holds no meshes ({suffixes})")
            skipped.append(f"{folder_}: class folder holds no meshes ({suffixes}), class left out")
            continue
        for path in files:
            key = f"{folder_.name}/{path.name}"
            items.append(MeshItem(folder_.name, path, families.get(key) or key))
    if not items:
        raise ModelError(f"{root}: none of its class folders holds a mesh ({suffixes})")
    return items


def _families(root: Path) -> dict[str, str]:
    for manifest in (root / "manifest.csv", root.parent / "manifest.csv"):
        if manifest.is_file():
            with manifest.open(newline="") as f:
                rows = list(csv.DictReader(f))
            return {
                "/".join(Path(r["path"]).parts[-2:]): r.get("near_duplicate_family", "")
                for r in rows
                if r.get("path")
            }
    return {}


def stretched_copies(items: list[MeshItem], stretches: tuple[float, ...]) -> list[MeshItem]:
    """Each item once per height factor in `stretches`: taller and squatter training copies.

    Instances of a class differ in proportions (squat and slender vases); copies that
    stretch or squash each training mesh let the forest see proportions between and
    beyond those of the meshes it has. A copy stays in its mesh's family.
    """
    for factor in stretches:
        if not (np.isfinite(factor) and factor > 0):
            raise ModelError(f"stretch {factor!r}: a height factor must be a positive number")
    return [replace(item, stretch=float(f)) for f in stretches if f != 1.0 for item in items]


def dataset_hash(items: list[MeshItem]) -> str:
    """SHA-256 over the class names and contents of the meshes (file order independent)."""
    digest = hashlib.sha256()
    for item in sorted(items, key=lambda i: (i.label, i.path.name)):
        digest.update(f"{item.label}/{item.path.name}\n".encode())
        digest.update(hashlib.sha256(item.path.read_bytes()).digest())
    return digest.hexdigest()


def pooled_esf(values: np.ndarray) -> np.ndarray:
    """ESF descriptors (... x 640) with each histogram's bins summed into ESF_BINS."""
    values = np.asarray(values)
    grouped = values.reshape(*values.shape[:-1], 10, ESF_BINS, BINS // ESF_BINS)
    return grouped.sum(axis=-1).reshape(*values.shape[:-1], ESF_COLUMNS)


def describe(points: np.ndarray, settings: EsfSettings) -> np.ndarray:
    """The classifier's input for one object's points: pooled ESF then the shape features."""
    return np.concatenate([pooled_esf(esf(points, settings)), shape_features(points)])


def training_views(
    mesh: Mesh, views: ViewSettings, size_m: float | None = 0.2, stretch: float = 1.0
) -> list[Cloud]:
    """The rendered views of a mesh that show enough of it to describe (50+ points).

    The mesh is first scaled to `size_m` and put in its likeliest resting pose, or
    with `views.poses == "sampled"` each view's pose is drawn by its probability;
    None means the mesh already stands on z = 0 at its real size. A `stretch` other
    than 1 then scales the height of each pose (and `size_m` again its longest side).
    """
    if size_m is None:
        clouds = render_views(_stretched(mesh, stretch, None), views)
    else:
        poses = [(_stretched(m, stretch, size_m), p) for m, p in stable_poses(mesh, size_m)]
        if views.poses == "likeliest":
            poses = [max(poses, key=lambda pose: pose[1])]
        weights = np.array([p for _, p in poses])
        rng = np.random.default_rng(views.seed)
        chosen = rng.choice(len(poses), size=views.views, p=weights / weights.sum())
        clouds = []
        for k in np.unique(chosen):
            seeded = replace(views, views=int(np.sum(chosen == k)), seed=views.seed * 1000 + k)
            clouds += render_views(poses[k][0], seeded)
    clouds = [c for c in clouds if len(c) >= 50]
    if not clouds:
        raise MeshError(f"{mesh.name}: no view shows enough of the mesh to describe")
    return clouds


def _stretched(mesh: Mesh, stretch: float, size_m: float | None) -> Mesh:
    """`mesh` (standing on z = 0) with its height scaled, then its longest side `size_m`."""
    if stretch == 1.0:
        return mesh
    vertices = mesh.vertices * [1.0, 1.0, stretch]
    if size_m is not None:
        vertices *= size_m / np.ptp(vertices[np.unique(mesh.faces)], axis=0).max()
    return Mesh(vertices, mesh.faces, mesh.name)


def view_descriptors(
    mesh: Mesh, views: ViewSettings, settings: EsfSettings, size_m: float | None = 0.2
) -> tuple[np.ndarray, np.ndarray]:
    """`describe` of every training view of a mesh (one row per view) and points per view."""
    clouds = training_views(mesh, views, size_m)
    features = np.stack([describe(c.points, settings) for c in clouds])
    return features, np.array([len(c) for c in clouds])


@dataclass(frozen=True, eq=False)
class Descriptors:
    """Descriptors of every view of every mesh of a data set; `mesh` indexes `items` per row."""

    items: tuple[MeshItem, ...]
    X: np.ndarray
    mesh: np.ndarray
    points: np.ndarray

    @property
    def y(self) -> np.ndarray:
        return np.array([self.items[m].label for m in self.mesh])

    @property
    def families(self) -> np.ndarray:
        return np.array([self.items[m].family for m in self.mesh])

    @property
    def original(self) -> np.ndarray:
        """Rows of views of meshes as they are (not of stretched copies): the ones to test on."""
        return np.array([self.items[m].stretch == 1.0 for m in self.mesh])


def describe_dataset(
    items: list[MeshItem],
    views: ViewSettings,
    settings: EsfSettings,
    cache: str | os.PathLike[str] | None = None,
    workers: int = 1,
    progress: Callable[[int, int, str], None] | None = None,
    skipped: list[str] | None = None,
) -> Descriptors:
    """Descriptors of all meshes; each mesh's views get their own seed (from its position).

    A mesh that cannot be read or shows too little in its views is an error; given
    `skipped`, it is left out with its stretched copies instead, and a message naming it
    and why is added (ModelError when no mesh is left).

    `progress(done, total, "label/file")` before each mesh is rendered (one process only).
    A stretched copy gets a quarter of the views: it widens what the class covers while the
    meshes as they are keep most of the weight (and rendering stays affordable).
    With `cache`, each mesh's rendered views and their ESF (the expensive part) are
    kept in an .npz named by a hash of the file, the stretch and the settings, so
    re-running an evaluation renders nothing twice; the cheap shape features are recomputed
    (and the ESF pooled) as they are read.
    """
    jobs = [
        (
            item.path,
            replace(
                views,
                views=views.views if item.stretch == 1.0 else max(1, views.views // 4),
                seed=views.seed + k,
            ),
            settings,
            cache,
            item.stretch,
        )
        for k, item in enumerate(items)
    ]
    if workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers) as pool:
            results = list(pool.map(_describe_or_error, *zip(*jobs, strict=True)))
    else:
        results = []
        for k, (item, job) in enumerate(zip(items, jobs, strict=True)):
            if progress is not None:
                progress(k, len(items), f"{item.label}/{item.path.name}")
            results.append(_describe_or_error(*job))
            if skipped is None and isinstance(results[-1], MeshError):
                raise results[-1]
    errors: dict[Path, MeshError] = {}  # the first error of each file (a mesh before its copies)
    for item, result in zip(items, results, strict=True):
        if isinstance(result, MeshError):
            errors.setdefault(item.path, result)
    if errors and skipped is None:
        raise next(iter(errors.values()))
    for error in errors.values():
        skipped.append(str(error))
    kept = [(i, r) for i, r in zip(items, results, strict=True) if i.path not in errors]
    if not kept:
        raise ModelError(f"none of the {len(errors)} meshes could be described")
    X = np.concatenate([r[0] for _, r in kept])
    mesh = np.concatenate([np.full(len(r[0]), k) for k, (_, r) in enumerate(kept)])
    points = np.concatenate([r[1] for _, r in kept])
    return Descriptors(tuple(i for i, _ in kept), X, mesh, points)


def _describe_or_error(*job) -> tuple[np.ndarray, np.ndarray] | MeshError:
    """`_describe_cached`, or the MeshError of a mesh it cannot describe, returned so that
    one bad mesh does not stop the other jobs of a process pool."""
    try:
        return _describe_cached(*job)
    except MeshError as error:
        return error


def _describe_cached(path: Path, views: ViewSettings, settings: EsfSettings, cache, stretch: float):
    key = None
    if cache is not None:
        digest = hashlib.sha256(path.read_bytes())
        digest.update(repr((asdict(views), asdict(settings))).encode())
        if stretch != 1.0:  # so a mesh as it is keeps the key it had before stretches existed
            digest.update(f"stretch {stretch!r}".encode())
        key = Path(cache) / f"{digest.hexdigest()[:24]}.npz"
        if key.is_file():
            with np.load(key) as stored:
                lengths, points, values = stored["points"], stored["clouds"], stored["esf"]
            clouds = np.split(points, np.cumsum(lengths)[:-1])
            shapes = np.stack([shape_features(c) for c in clouds])
            return np.hstack([pooled_esf(values), shapes]), lengths
    clouds = training_views(load_mesh(path), views, stretch=stretch)
    values = np.stack([esf(c.points, settings) for c in clouds])
    shapes = np.stack([shape_features(c.points) for c in clouds])
    lengths = np.array([len(c) for c in clouds])
    if key is not None:
        key.parent.mkdir(parents=True, exist_ok=True)
        partial = key.with_suffix(".partial.npz")
        points = np.concatenate([c.points for c in clouds]).astype(np.float32)
        np.savez(partial, esf=values, points=lengths, clouds=points)
        os.replace(partial, key)
    return np.hstack([pooled_esf(values), shapes]), lengths


class ObjectClassifier:
    """Extra-trees forest on descriptors, scikit-learn style: configure, `fit(X, y)`, `predict`.

    Extremely randomised trees (random split thresholds, no bootstrap) generalise to new
    instances better than a random forest on these descriptors (issue #5 experiments).
    """

    def __init__(
        self,
        n_estimators: int = 300,
        max_features: str | float = "sqrt",
        min_samples_leaf: int = 1,
        random_state: int = 0,
        n_jobs: int = 1,
    ):
        self.n_estimators = n_estimators
        self.max_features = max_features
        self.min_samples_leaf = min_samples_leaf
        self.random_state = random_state
        self.n_jobs = n_jobs

    def fit(self, X: np.ndarray, y: np.ndarray) -> ObjectClassifier:
        from sklearn.ensemble import ExtraTreesClassifier  # a second to import: only to train

        X = np.asarray(X, dtype=np.float64)
        labels = np.asarray(y)
        if len(np.unique(labels)) < 2:
            raise ModelError("training needs at least two classes")
        self.forest_ = ExtraTreesClassifier(
            n_estimators=self.n_estimators,
            max_features=self.max_features,
            min_samples_leaf=self.min_samples_leaf,
            random_state=self.random_state,
            n_jobs=self.n_jobs,
        ).fit(X, labels)
        self.classes_ = self.forest_.classes_
        return self

    def predict_proba(self, X: np.ndarray) -> np.ndarray:
        return self.forest_.predict_proba(np.asarray(X, dtype=np.float64))

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]


@dataclass(frozen=True, eq=False)
class ObjectModel:
    """A trained classifier with what it needs to be used and checked later."""

    classifier: ObjectClassifier
    esf: EsfSettings
    views: ViewSettings
    training_hash: str

    @property
    def classes(self) -> tuple[str, ...]:
        return tuple(str(c) for c in self.classifier.classes_)

    def classify(self, points: np.ndarray) -> Prediction:
        """Label and probability for one object's points (N x 3, metres)."""
        p = self.classifier.predict_proba(describe(points, self.esf)[None])[0]
        best = int(np.argmax(p))
        return Prediction(
            self.classes[best], float(p[best]), dict(zip(self.classes, map(float, p), strict=True))
        )


def train_model(
    folder: str | os.PathLike[str],
    views: ViewSettings | None = None,
    settings: EsfSettings | None = None,
    classifier: ObjectClassifier | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    stretches: tuple[float, ...] = STRETCHES,
    skipped: list[str] | None = None,
) -> ObjectModel:
    """Render, describe and learn every mesh under `folder` (one sub-folder per class),
    and its copies stretched in height by each factor of `stretches`. Given `skipped`,
    files and class folders that cannot be used are left out and named there (see
    `mesh_dataset` and `describe_dataset`)."""
    views = views or ViewSettings()
    settings = settings or EsfSettings()
    items = mesh_dataset(folder, skipped)
    if len({i.label for i in items}) < 2:
        raise ModelError(f"{folder}: training needs at least two class folders")
    copies = stretched_copies(items, stretches)
    data = describe_dataset(items + copies, views, settings, progress=progress, skipped=skipped)
    classes = sorted(map(str, set(data.y)))
    if len(classes) < 2:
        raise ModelError(
            f"{folder}: training needs at least two classes with usable meshes"
            f" (only {', '.join(classes)})"
        )
    fitted = (classifier or ObjectClassifier()).fit(data.X, data.y)
    described = [item for item in data.items if item.stretch == 1.0]
    return ObjectModel(fitted, settings, views, dataset_hash(described))
