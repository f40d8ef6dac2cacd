"""3D meshes (OBJ, OFF, PLY) of any scale and up axis, placed in a resting pose on a table.

Model collections mix units (0.07 to 10^8) and up axes, so every mesh is centred,
scaled to a tabletop size and turned onto its most probable stable face (trimesh's
stable poses of the convex hull) before it is rendered.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl")


class MeshError(ValueError):
    """A mesh file that cannot be used; the message names it and why."""


@dataclass(frozen=True, eq=False)
class Mesh:
    """Triangles: vertices (V x 3 float64) and faces (F x 3 int64), with the file it came from."""

    vertices: np.ndarray
    faces: np.ndarray
    name: str = ""

    def to_trimesh(self):  # -> trimesh.Trimesh (imported lazily: trimesh is slow to import)
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def load_mesh(path: str | os.PathLike[str]) -> Mesh:
    """Read a triangle mesh; polygon soups and several parts are merged into one mesh."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such mesh file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{path}: unknown mesh format {path.suffix!r} ({', '.join(MESH_SUFFIXES)})")
    if path.suffix.lower() == ".off":
        return _read_off(path)
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as err:
        raise MeshError(f"{path}: not a readable mesh ({type(err).__name__}: {err})") from err
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64)
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64)
    return _checked(Mesh(vertices, faces, path.name), path)


def _read_off(path: Path) -> Mesh:
    """OFF, including ModelNet's quirk of counts glued to the keyword ('OFF1234 5678 0')."""
    try:
        text = "\n".join(
            line.split("#")[0] for line in path.read_text(errors="replace").splitlines()
        )
        tokens = text.split()
        if not tokens or not tokens[0].startswith("OFF"):
            raise MeshError(f"{path}: OFF file does not start with 'OFF'")
        if tokens[0] != "OFF":
            tokens = [tokens[0][3:], *tokens[1:]]
        else:
            tokens = tokens[1:]
        n_vertices, n_faces = int(tokens[0]), int(tokens[1])
        values = tokens[3:]
        vertices = np.array(values[: 3 * n_vertices], dtype=np.float64).reshape(-1, 3)
        rest = values[3 * n_vertices :]
        faces: list[list[int]] = []
        i = 0
        for _ in range(n_faces):
            k = int(rest[i])
            polygon = [int(v) for v in rest[i + 1 : i + 1 + k]]
            i += 1 + k
            # fan-triangulate polygons
            faces.extend([polygon[0], polygon[j], polygon[j + 1]] for j in range(1, k - 1))
    except MeshError:
        raise
    except (IndexError, ValueError) as err:
        raise MeshError(f"{path}: malformed OFF file ({err})") from err
    if len(vertices) != n_vertices:
        raise MeshError(f"{path}: OFF file is truncated ({len(vertices)} of {n_vertices} vertices)")
    return _checked(Mesh(vertices, np.array(faces, dtype=np.int64).reshape(-1, 3), path.name), path)


def _checked(mesh: Mesh, path: Path) -> Mesh:
    if len(mesh.faces) == 0:
        raise MeshError(f"{path}: mesh has no faces")
    if mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices):
        raise MeshError(f"{path}: mesh faces index vertices that do not exist")
    if not np.isfinite(mesh.vertices).all():
        raise MeshError(f"{path}: mesh has non-finite vertex coordinates")
    extent = np.ptp(mesh.vertices[np.unique(mesh.faces)], axis=0)
    if extent.max() <= 0:
        raise MeshError(f"{path}: mesh is a single point")
    return mesh


def resting_pose(mesh: Mesh, size: float = 0.2) -> Mesh:
    """`mesh` scaled so its longest side is `size` metres, standing on z = 0, centred in x, y.

    The pose is the most probable stable pose of the convex hull (the face it would
    settle on if dropped), which needs no up axis from the file.
    """
    return max(stable_poses(mesh, size), key=lambda pose: pose[1])[0]


def stable_poses(
    mesh: Mesh, size: float = 0.2, min_probability: float = 0.01
) -> list[tuple[Mesh, float]]:
    """Every pose `mesh` can rest in on a table, with the probability that it lands in it.

    The mesh is scaled so its longest side is `size` metres; each pose stands on
    z = 0, centred in x, y. Poses come from the convex hull (trimesh's stable poses:
    where a dropped hull settles), so no up axis is needed from the file; those less
    likely than `min_probability` are left out, and the rest are renormalised.
    """
    used = np.unique(mesh.faces)
    vertices = mesh.vertices - mesh.vertices[used].mean(axis=0)
    vertices *= size / np.ptp(vertices[used], axis=0).max()
    transforms, probabilities = _stable_transforms(Mesh(vertices, mesh.faces, mesh.name))
    keep = probabilities >= min(min_probability, probabilities.max())
    poses = []
    for transform, probability in zip(transforms[keep], probabilities[keep], strict=True):
        moved = vertices @ transform[:3, :3].T + transform[:3, 3]
        lo, hi = moved[used].min(axis=0), moved[used].max(axis=0)
        moved -= [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]
        poses.append((Mesh(moved, mesh.faces, mesh.name), float(probability)))
    total = sum(p for _, p in poses)
    return [(m, p / total) for m, p in poses]


def _stable_transforms(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    try:
        hull = mesh.to_trimesh().convex_hull
        transforms, probabilities = hull.compute_stable_poses(n_samples=1, threshold=0.0)
    except Exception:  # degenerate (flat) hulls: keep the file's orientation
        transforms, probabilities = [], []
    probabilities = np.nan_to_num(np.asarray(probabilities, dtype=np.float64))
    if len(transforms) == 0 or probabilities.max() <= 0:
        return np.eye(4)[None], np.ones(1)
    return np.asarray(transforms), probabilities


def mesh_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The mesh files directly in `folder`, sorted by name."""
    return sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in MESH_SUFFIXES)
