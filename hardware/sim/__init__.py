"""Simulated devices and the world they sense: a head, a camera, a room and people in it."""

from hardware.sim.camera import SimulatedCamera
from hardware.sim.head import AX12_STEP_DEG, SimulatedHead
from hardware.sim.panorama import Panorama, make_panorama
from hardware.sim.scenarios import (
    ASTRONAUT,
    LEAVES_REACH,
    POSTER_NAME,
    RETURNS_TO_REACH,
    WALK_END,
    WALK_PATH,
    WALK_START,
    astronaut_face,
    poster_scenario,
    second_face,
    walk_scenario,
)
from hardware.sim.world import (
    FACE_HEIGHT_M,
    FACE_WIDTH_M,
    FaceTruth,
    Person,
    Pinhole,
    Waypoint,
    World,
    poster,
)

__all__ = [
    "ASTRONAUT",
    "AX12_STEP_DEG",
    "FACE_HEIGHT_M",
    "FACE_WIDTH_M",
    "LEAVES_REACH",
    "POSTER_NAME",
    "RETURNS_TO_REACH",
    "WALK_END",
    "WALK_PATH",
    "WALK_START",
    "FaceTruth",
    "Panorama",
    "Person",
    "Pinhole",
    "SimulatedCamera",
    "SimulatedHead",
    "Waypoint",
    "World",
    "astronaut_face",
    "make_panorama",
    "poster",
    "poster_scenario",
    "second_face",
    "walk_scenario",
]
