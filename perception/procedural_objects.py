"""Built-in object meshes (mug, bowl, bottle, box, ball, banana) that Eva generates itself.

They give a default object model that works out of the box: each class has a few
instances with different proportions (seeded), so the forest learns the class,
not one mesh. Sizes are real tabletop sizes in metres, standing on z = 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict

import numpy as np

from perception.esf import EsfSettings
from perception.meshes import Mesh

CLASSES = ("mug", "bowl", "bottle", "box", "ball", "banana")
VERSION = "procedural-objects/1"  # part of the default model's training hash


def lathe(profile: list[tuple[float, float]], segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a surface of revolution of (radius, height) points about z."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    r = np.array([p[0] for p in profile])[:, None]
    z = np.array([p[1] for p in profile])[:, None]
    ring = [r * np.cos(angle), r * np.sin(angle), z * np.ones_like(angle)]
    vertices = np.stack(ring, axis=-1).reshape(-1, 3)
    return vertices, _grid_faces(len(profile), segments)


def _grid_faces(rows: int, columns: int) -> np.ndarray:
    """Two triangles per cell of a rows x columns vertex grid that wraps around in columns."""
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(columns), indexing="ij")
    a = i * columns + j
    b = i * columns + (j + 1) % columns
    c = a + columns
    d = b + columns
    return np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)


def tube(path: np.ndarray, radius: np.ndarray, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A closed-ring tube of varying radius along a 3D polyline."""
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    helper = np.where(np.abs(tangent[:, 2:3]) < 0.9, [[0, 0, 1.0]], [[1.0, 0, 0]])
    u = np.cross(tangent, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(tangent, u)
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.cos(angle)[None, :, None] * u[:, None] + np.sin(angle)[None, :, None] * v[:, None]
    vertices = path[:, None] + radius[:, None, None] * ring
    return vertices.reshape(-1, 3), _grid_faces(len(path), segments)


def _merge(*parts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(faces)


def make_object(kind: str, instance: int = 0) -> Mesh:
    """Instance `instance` of a built-in class; instance 0 has the typical proportions."""
    if kind not in CLASSES:
        raise ValueError(f"unknown built-in object {kind!r} (one of {', '.join(CLASSES)})")
    rng = np.random.default_rng(instance)
    jitter = (lambda: 1.0) if instance == 0 else (lambda: rng.uniform(0.85, 1.15))
    if kind == "mug":
        r, h = 0.04 * jitter(), 0.095 * jitter()
        body = lathe([(0.0, 0.0), (r, 0.0), (r, h), (r - 0.004, h), (r - 0.004, 0.006), (0, 0.006)])
        t = np.linspace(-np.pi / 2, np.pi / 2, 24)
        reach = 0.028 * jitter()
        handle_path = np.stack(
            [r + reach * np.cos(t) - 0.004, np.zeros_like(t), h / 2 + 0.032 * np.sin(t)], axis=1
        )
        parts = _merge(body, tube(handle_path, np.full(len(t), 0.006)))
    elif kind == "bowl":
        r, h = 0.075 * jitter(), 0.055 * jitter()
        t = np.linspace(0, np.pi / 2, 12)
        outer = [(r * np.sin(a), h * (1 - np.cos(a))) for a in t]
        inner = [(0.93 * r * np.sin(a), h * (1 - 0.85 * np.cos(a))) for a in t[::-1]]
        parts = lathe([(0.0, 0.0), *outer[1:], *inner[:-1], (0.0, 0.15 * h)])
    elif kind == "bottle":
        r, h = 0.035 * jitter(), 0.24 * jitter()
        neck = 0.012 * jitter()
        parts = lathe(
            [
                (0, 0),
                (r, 0),
                (r, 0.6 * h),
                (neck * 1.1, 0.8 * h),
                (neck, 0.97 * h),
                (neck, h),
                (0, h),
            ]
        )
    elif kind == "box":
        size = np.array([0.16, 0.11, 0.07]) * [jitter(), jitter(), jitter()]
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 2)]) / 2
        faces = np.array(
            [
                [0, 2, 3],
                [0, 3, 1],
                [4, 5, 7],
                [4, 7, 6],
                [0, 1, 5],
                [0, 5, 4],
                [2, 6, 7],
                [2, 7, 3],
                [0, 4, 6],
                [0, 6, 2],
                [1, 3, 7],
                [1, 7, 5],
            ]
        )
        parts = (corners * size, faces)
    elif kind == "ball":
        r = 0.035 * jitter()
        t = np.linspace(0, np.pi, 16)
        parts = lathe([(r * np.sin(a), r * (1 - np.cos(a))) for a in t])
    else:  # banana: a tapering tube bent along an arc, resting on its side
        length, bend = 0.19 * jitter(), 0.9 * jitter()
        t = np.linspace(-bend / 2, bend / 2, 28)
        arc = length / bend
        path = np.stack([arc * np.sin(t), arc * (1 - np.cos(t)), np.zeros_like(t)], axis=1)
        radius = 0.018 * np.sqrt(np.clip(np.cos(np.pi * t / bend), 0.05, 1))
        vertices, faces = tube(path, radius)
        vertices[:, 2] += radius.max()
        parts = (vertices, faces)
    return Mesh(parts[0].astype(np.float64), parts[1].astype(np.int64), f"{kind}-{instance}")


def builtin_meshes(instances: int = 3) -> list[tuple[str, Mesh]]:
    """(label, mesh) for `instances` instances of every built-in class."""
    return [(kind, make_object(kind, i)) for kind in CLASSES for i in range(instances)]


def builtin_training_hash(instances: int = 3, views: int = 24) -> str:
    """What a model of the built-in meshes is trained from: it names a cached model's origin."""
    import hashlib

    from perception.render_views import ViewSettings

    spec = repr((VERSION, instances, asdict(ViewSettings(views=views)), asdict(EsfSettings())))
    return hashlib.sha256(spec.encode()).hexdigest()


def builtin_model(
    instances: int = 3, views: int = 24, progress: Callable[[int, int, str], None] | None = None
):
    """The built-in classes' model: `views` rendered views of `instances` meshes per class.

    `progress(done, total, what)` before each mesh's views are rendered and before the
    forest is fitted (the last of `total` steps)."""
    from perception.object_classifier import ObjectClassifier, ObjectModel, view_descriptors
    from perception.render_views import ViewSettings

    view_settings = ViewSettings(views=views)
    esf_settings = EsfSettings()
    X, y = [], []
    meshes = builtin_meshes(instances)
    for k, (label, mesh) in enumerate(meshes):
        if progress is not None:
            progress(k, len(meshes) + 1, mesh.name)
        seeded = ViewSettings(**{**asdict(view_settings), "seed": k})
        features, _ = view_descriptors(mesh, seeded, esf_settings, size_m=None)
        X.append(features)
        y += [label] * len(features)
    if progress is not None:
        progress(len(meshes), len(meshes) + 1, "fitting the forest")
    classifier = ObjectClassifier().fit(np.concatenate(X), np.array(y))
    training_hash = builtin_training_hash(instances, views)
    return ObjectModel(classifier, esf_settings, view_settings, training_hash)
