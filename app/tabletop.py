"""The depth side of Eva's world: the simulated table with the built-in objects, and
point-cloud files read as depth frames."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hardware.depth_protocol import DepthFrame
from hardware.sim.depth import TableObject, TableScene
from perception.pointcloud import read_cloud
from perception.procedural_objects import make_object
from perception.render_views import sample_oriented_surface


def load_depth_frame(path: Path) -> DepthFrame:
    """The loader hardware.pcd_camera.PcdCamera needs: a cloud file as one organised frame."""
    cloud = read_cloud(path)
    shape = (cloud.height, cloud.width, 3)
    colors = None if cloud.colors is None else cloud.colors.reshape(shape)
    return DepthFrame(time.monotonic(), cloud.points.reshape(shape), colors)


# the built-in objects on the simulated table: (class, instance, x forward, y left, yaw, rgb)
TABLE_LAYOUT = (
    ("mug", 0, 0.75, 0.0, 30.0, (200, 40, 40)),
    ("bottle", 0, 0.8, 0.35, 0.0, (40, 140, 60)),
    ("bowl", 0, 0.75, -0.35, 0.0, (230, 220, 200)),
    ("banana", 0, 0.65, 0.6, 60.0, (230, 200, 40)),
    ("box", 0, 0.8, -0.7, 20.0, (120, 80, 160)),
)


def make_table_scene(samples: int = 40_000, seed: int = 0) -> TableScene:
    """The simulated table with built-in objects for the demo and tests."""
    rng = np.random.default_rng(seed)
    objects = tuple(
        TableObject(
            kind, *sample_oriented_surface(make_object(kind, i), samples, rng), x, y, yaw, rgb
        )
        for kind, i, x, y, yaw, rgb in TABLE_LAYOUT
    )
    return TableScene(objects)
