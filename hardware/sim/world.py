"""The simulated world: time, the head, the room, the table and the people, and where faces appear.

People move along paths that are pure functions of time, so the world's only
state that integrates is the head. `World.truth` is the ground truth a
perception test compares against; the cameras render from the same geometry: a
face's waypoint is the 3D centre of the person's head (`World.face_position`), and
the person stands on the room's floor below it (`World.body`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from geometry import Pinhole
from hardware.protocols import HeadPose
from hardware.sim.bodies import Body, Room, body
from hardware.sim.depth import TableScene
from hardware.sim.head import SimulatedHead
from hardware.sim.panorama import Panorama, make_panorama

FACE_WIDTH_M = 0.16
FACE_HEIGHT_M = 0.21
# Where the physical face box lies inside every face image (left, top, right,
# bottom as fractions of its width and height); the rest is hair and margin.
FACE_BOX_IN_IMAGE = (0.19, 0.22, 0.81, 0.93)


@dataclass(frozen=True)
class Waypoint:
    """Where a face is at time t: direction seen from the head (degrees) and distance (metres)."""

    t: float
    azimuth: float
    elevation: float
    distance_m: float


@dataclass(eq=False)  # it holds images: people are equal only to themselves
class Person:
    """A face on a body, moving along a path of waypoints (linear between them, held outside)."""

    name: str
    face_bgr: np.ndarray  # framed as FACE_BOX_IN_IMAGE says
    path: Sequence[Waypoint]
    clothing_bgr: tuple[int, int, int] = (60, 70, 150)
    is_poster: bool = False  # a flat picture on the wall: no body, a paper frame
    # Opacity of the head in face_bgr (HxW float 0..1); None: an oval for a
    # person, the whole rectangle for a poster.
    face_alpha: np.ndarray | None = None
    # (start, end) times when the person has turned round: the camera sees the back of
    # their head, no face; their body stands where it stood.
    turned_away: Sequence[tuple[float, float]] = ()
    _times: np.ndarray = field(init=False, repr=False)
    _places: np.ndarray = field(init=False, repr=False)  # azimuth, elevation, distance per row

    def __post_init__(self) -> None:
        self.path = tuple(self.path)
        if not self.path:
            raise ValueError(f"{self.name}: a path needs at least one waypoint")
        self._times = np.asarray([w.t for w in self.path], float)
        self._places = np.asarray([(w.azimuth, w.elevation, w.distance_m) for w in self.path])
        if np.any(np.diff(self._times) < 0):
            raise ValueError(f"{self.name}: waypoint times must not decrease")
        if (
            self.face_bgr.ndim != 3
            or self.face_bgr.shape[2] != 3
            or self.face_bgr.dtype != np.uint8
        ):
            raise ValueError(f"{self.name}: face_bgr must be an HxWx3 uint8 BGR image")
        if self.face_alpha is not None and self.face_alpha.shape != self.face_bgr.shape[:2]:
            raise ValueError(f"{self.name}: face_alpha must be HxW like face_bgr")
        self.turned_away = tuple((float(a), float(b)) for a, b in self.turned_away)
        if any(b < a for a, b in self.turned_away):
            raise ValueError(f"{self.name}: a turn must end after it starts")
        if self.turned_away and self.is_poster:
            raise ValueError(f"{self.name}: a poster cannot turn round")

    def facing(self, t: float) -> bool:
        """Whether the person's face is towards the head at time t."""
        return not any(a <= t < b for a, b in self.turned_away)

    def at(self, t: float) -> Waypoint:
        """The interpolated waypoint at time t."""
        azimuth, elevation, distance = (
            float(np.interp(t, self._times, column)) for column in self._places.T
        )
        return Waypoint(t, azimuth, elevation, distance)


def poster(
    face_bgr: np.ndarray, azimuth: float, elevation: float, distance_m: float, name: str = "poster"
) -> Person:
    """A printed face fixed on the wall: it never moves, but a face detector sees it."""
    return Person(name, face_bgr, [Waypoint(0.0, azimuth, elevation, distance_m)], is_poster=True)


@dataclass(frozen=True)
class FaceTruth:
    """Where a face is in the image from a given head pose, in pixels (origin top-left).

    A face behind the camera plane (90 degrees or more off the optical axis)
    has infinite coordinates on the side it lies on.
    """

    name: str
    center: tuple[float, float]
    box: tuple[float, float, float, float]  # x1, y1, x2, y2
    in_view: bool  # the face centre is inside the image
    in_reach: bool  # the face direction lies within the head's joint limits
    is_poster: bool = False
    distance_m: float = 0.0
    facing: bool = True  # False while the person has turned round: no face to see


def face_box(
    pinhole: Pinhole, daz: float, delev: float, distance_m: float
) -> tuple[float, float, float, float]:
    """The box of a face whose centre is at (daz, delev) relative to the optical axis."""
    half_w = math.degrees(math.atan(FACE_WIDTH_M / 2 / distance_m))
    half_h = math.degrees(math.atan(FACE_HEIGHT_M / 2 / distance_m))
    return (
        pinhole.u_of(daz + half_w),
        pinhole.v_of(delev + half_h),
        pinhole.u_of(daz - half_w),
        pinhole.v_of(delev - half_h),
    )


class World:
    """Simulated time, the head, the room (its panorama and its box), the people and the
    table below the head (None: no table; the depth camera looks at the same one); `step`
    advances it all."""

    def __init__(
        self,
        head: SimulatedHead | None = None,
        panorama: Panorama | None = None,
        people: Sequence[Person] = (),
        seed: int = 0,
        table: TableScene | None = None,
        room: Room | None = None,
        start_pose: HeadPose | None = None,
    ):
        """`start_pose`: where a session's head first looks (None: straight ahead)."""
        self.seed = seed
        self.start_pose = start_pose
        self.t = 0.0
        self.head = head or SimulatedHead(start=start_pose)
        self.panorama = panorama or make_panorama(seed)
        self.room = room or Room.of_seed(seed)
        self.people: list[Person] = list(people)
        self.table = table

    def step(self, dt: float) -> None:
        """Advance simulated time by dt seconds; the head moves, people are functions of t."""
        self.head.step(dt)
        self.t += dt

    def add_person(self, person: Person) -> Person:
        self.people.append(person)
        return person

    def add_poster(
        self,
        face_bgr: np.ndarray,
        azimuth: float,
        elevation: float,
        distance_m: float,
        name: str = "poster",
    ) -> Person:
        return self.add_person(poster(face_bgr, azimuth, elevation, distance_m, name))

    def face_position(self, person: Person) -> np.ndarray:
        """The centre of the person's face now, in the head's world frame (x forward,
        y left, z up, metres)."""
        place = person.at(self.t)
        az, el = math.radians(place.azimuth), math.radians(place.elevation)
        return place.distance_m * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )

    def body(self, person: Person) -> Body | None:
        """The person's solids now, standing on the floor; None for a poster (it is
        part of its wall)."""
        if person.is_poster:
            return None
        return body(self.face_position(person), self.room.floor_z, person.clothing_bgr[::-1])

    def truth(
        self, pose: HeadPose, width: int, height: int, fov_deg: tuple[float, float]
    ) -> list[FaceTruth]:
        """Every face at the current time as seen from pose, in the order of `people`."""
        pinhole = Pinhole.from_fov(width, height, fov_deg)
        limits = self.head.limits
        faces = []
        for person in self.people:
            place = person.at(self.t)
            az = wrap_degrees(place.azimuth)
            daz = wrap_degrees(az - pose.pan)
            delev = place.elevation - pose.tilt
            u, v = pinhole.u_of(daz), pinhole.v_of(delev)
            faces.append(
                FaceTruth(
                    name=person.name,
                    center=(u, v),
                    box=face_box(pinhole, daz, delev, place.distance_m),
                    in_view=0.0 <= u < width and 0.0 <= v < height,
                    in_reach=limits.pan_min <= az <= limits.pan_max
                    and limits.tilt_min <= place.elevation <= limits.tilt_max,
                    is_poster=person.is_poster,
                    distance_m=place.distance_m,
                    facing=person.facing(self.t),
                )
            )
        return faces


def wrap_degrees(angle: float) -> float:
    """The same direction expressed in -180..180."""
    return (angle + 180.0) % 360.0 - 180.0
