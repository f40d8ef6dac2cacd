"""Ready-made worlds for tests and demos, the face images they use, and their key times.

Faces come from scikit-image's bundled public-domain NASA portrait
(`skimage.data.astronaut`), which needs no download.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np
from skimage import data

from hardware.image_files import read_image
from hardware.protocols import HeadPose, JointLimits
from hardware.sim.world import FACE_BOX_IN_IMAGE, Person, Waypoint, World

ASTRONAUT = "Astronaut"
# A blue flight suit: clothes of middle brightness (her orange launch suit)
# make Viola-Jones fire on head and shoulders now and then.
ASTRONAUT_SUIT_BGR = (110, 60, 40)
SECOND_PERSON = "Visitor"
SECOND_PERSON_BGR = (50, 55, 60)
# The face box (x1, y1, x2, y2) in the 512x512 portrait, cheek to cheek and
# hairline to chin, chosen so a Viola-Jones box falls well inside it.
_ASTRONAUT_FACE_BOX = (177.0, 48.0, 272.0, 173.0)


@lru_cache(maxsize=1)
def astronaut_face() -> np.ndarray:
    """The astronaut's head (BGR uint8), framed as world.FACE_BOX_IN_IMAGE requires."""
    # read as skimage.data.astronaut() would, without the half second of skimage.io imports
    path = Path(data.data_dir) / "astronaut.png"
    portrait = read_image(path, cv2.IMREAD_COLOR)  # ImageFileError names a damaged file
    x1, y1, x2, y2 = _ASTRONAUT_FACE_BOX
    left, top, right, bottom = FACE_BOX_IN_IMAGE
    width, height = (x2 - x1) / (right - left), (y2 - y1) / (bottom - top)
    x0, y0 = round(x1 - left * width), round(y1 - top * height)
    return _frozen(portrait[y0 : y0 + round(height), x0 : x0 + round(width)].copy())


@lru_cache(maxsize=1)
def astronaut_alpha() -> np.ndarray:
    """Opacity (float32 0..1) of the astronaut's head in astronaut_face(): hair, face, chin."""
    face = astronaut_face()
    h, w = face.shape[:2]
    # Hair stands out from the plain studio backdrop by colour; skin does not, so
    # the face below the hair is an oval.
    lab = cv2.cvtColor(face, cv2.COLOR_BGR2LAB).astype(np.float32)
    backdrop = np.median(np.concatenate([lab[:10, :10], lab[:10, -10:]]).reshape(-1, 3), axis=0)
    hair = (np.linalg.norm(lab - backdrop, axis=2) > 30).astype(np.uint8)
    hair = cv2.morphologyEx(hair, cv2.MORPH_CLOSE, _disc(9))
    hair = cv2.morphologyEx(hair, cv2.MORPH_OPEN, _disc(5))
    head_zone = _oval((h, w), (0.515, 0.40), (0.5, 0.39))  # excludes the collar below
    head = (hair & head_zone) | _oval((h, w), (0.5, 0.6), (0.3, 0.35))
    # The top of the hair is a dome: its convex hull fills highlights the colour test missed.
    dome = np.zeros_like(head)
    points = cv2.findNonZero(head[: h // 2])
    cv2.fillConvexPoly(dome, cv2.convexHull(points), 1)
    head |= dome
    # Keep one solid piece without holes.
    count, labels, stats, _ = cv2.connectedComponentsWithStats(head)
    largest = 1 + int(np.argmax(stats[1:count, cv2.CC_STAT_AREA]))
    head = (labels == largest).astype(np.uint8)
    contours, _ = cv2.findContours(head, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    solid = np.zeros((h, w), np.float32)
    cv2.drawContours(solid, contours, -1, 1.0, -1)
    return _frozen(cv2.GaussianBlur(solid, (0, 0), 1.2))


@lru_cache(maxsize=1)
def second_face() -> np.ndarray:
    """A different-looking head: the astronaut mirrored, with dark hair and a darker skin tone."""
    face = cv2.flip(astronaut_face(), 1).astype(np.float32)
    h, w = face.shape[:2]
    skin = _oval((h, w), (0.5, 0.66), (0.3, 0.28)).astype(np.float32)
    hair = cv2.flip(astronaut_alpha(), 1) * (1.0 - cv2.GaussianBlur(skin, (0, 0), w / 40))
    hair = hair[..., None]
    face = face * (1.0 - hair) + face * np.float32([0.3, 0.3, 0.35]) * hair
    face *= np.float32([0.8, 0.85, 0.95])  # BGR: a warmer, darker skin
    return _frozen(np.clip(face, 0, 255).astype(np.uint8))


def second_alpha() -> np.ndarray:
    """Opacity of the head in second_face()."""
    return _frozen(cv2.flip(astronaut_alpha(), 1))


def _oval(
    shape: tuple[int, int], centre: tuple[float, float], axes: tuple[float, float]
) -> np.ndarray:
    """A filled uint8 ellipse, with centre and semi-axes as fractions of width and height."""
    h, w = shape
    mask = np.zeros(shape, np.uint8)
    cv2.ellipse(
        mask,
        (round(w * centre[0]), round(h * centre[1])),
        (round(w * axes[0]), round(h * axes[1])),
        0,
        0,
        360,
        1,
        -1,
    )
    return mask


def _disc(size: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))


def _frozen(array: np.ndarray) -> np.ndarray:
    # Cached images are shared by every caller: make accidental edits fail loudly.
    array.setflags(write=False)
    return array


def astronaut(
    path: Sequence[Waypoint],
    name: str = ASTRONAUT,
    turned_away: Sequence[tuple[float, float]] = (),
) -> Person:
    """The astronaut, in her blue flight suit, walking path (turned round at those times)."""
    return Person(
        name,
        astronaut_face(),
        path,
        ASTRONAUT_SUIT_BGR,
        face_alpha=astronaut_alpha(),
        turned_away=turned_away,
    )


def second_person(path: Sequence[Waypoint], name: str = SECOND_PERSON) -> Person:
    """Someone else (second_face) in dark grey, walking path."""
    return Person(name, second_face(), path, SECOND_PERSON_BGR, face_alpha=second_alpha())


def azimuth_crossing(path: Sequence[Waypoint], azimuth: float, after: float = -math.inf) -> float:
    """The first time after `after` at which the path's azimuth passes through `azimuth`."""
    for a, b in zip(path, path[1:], strict=False):
        if b.t <= after or a.azimuth == b.azimuth:
            continue
        lo, hi = sorted((a.azimuth, b.azimuth))
        if lo <= azimuth <= hi:
            t = a.t + (azimuth - a.azimuth) / (b.azimuth - a.azimuth) * (b.t - a.t)
            if t > after:
                return t
    raise ValueError(f"the path never crosses azimuth {azimuth} after t={after}")


# walk_scenario: stand, walk left, walk right, leave the head's reach, come back.
WALK_PATH = (
    Waypoint(0.0, 5.0, 2.0, 1.5),
    Waypoint(4.0, 5.0, 2.0, 1.5),
    Waypoint(7.0, -45.0, 0.0, 1.8),
    Waypoint(12.0, 45.0, 5.0, 1.3),
    Waypoint(17.0, 45.0, 5.0, 1.3),
    Waypoint(20.0, 125.0, 3.0, 2.0),
    Waypoint(23.0, 125.0, 3.0, 2.0),
    Waypoint(27.0, 50.0, 2.0, 1.6),
)
WALK_START = WALK_PATH[1].t
WALK_END = WALK_PATH[-1].t
# With the default limits, pan reach is what the person leaves; tilt stays in reach.
LEAVES_REACH = azimuth_crossing(WALK_PATH, JointLimits().pan_max)
RETURNS_TO_REACH = azimuth_crossing(WALK_PATH, JointLimits().pan_max, after=LEAVES_REACH)


def walk_scenario(seed: int = 0) -> World:
    """One person (ASTRONAUT) walking WALK_PATH in the room of this seed."""
    world = World(seed=seed)
    world.add_person(astronaut(WALK_PATH))
    return world


# poster_scenario: a person walks past, and below, a face printed on a poster.
POSTER_NAME = "poster"
POSTER_PLACE = Waypoint(0.0, 20.0, 10.0, 2.5)
POSTER_WALK_PATH = (
    Waypoint(0.0, -30.0, 2.0, 1.6),
    Waypoint(3.0, -30.0, 2.0, 1.6),
    Waypoint(10.0, 40.0, 2.0, 1.6),
    Waypoint(13.0, 40.0, 2.0, 1.6),
    Waypoint(20.0, -30.0, 2.0, 1.6),
)


def poster_scenario(seed: int = 0) -> World:
    """ASTRONAUT walks from azimuth -30 to 40 and back, past a poster of another face."""
    world = World(seed=seed)
    world.add_poster(
        second_face(),
        POSTER_PLACE.azimuth,
        POSTER_PLACE.elevation,
        POSTER_PLACE.distance_m,
        POSTER_NAME,
    )
    world.add_person(astronaut(POSTER_WALK_PATH))
    return world


# turn_scenario: Anna stands before the head alone (long enough to be learnt), a stranger
# comes to stand beside her, then Anna turns round for 3 s (the back of her head to the
# head) while walking a little to her side, and faces the head again.
TURN_NAME = "Anna"
TURN_AWAY = (11.0, 14.0)
TURN_PATH = (
    Waypoint(0.0, 0.0, 2.0, 1.6),
    Waypoint(TURN_AWAY[0], 0.0, 2.0, 1.6),
    Waypoint(TURN_AWAY[1], 10.0, 2.0, 1.7),
)
STRANGER_PATH = (
    Waypoint(0.0, -60.0, 0.0, 2.0),
    Waypoint(6.0, -60.0, 0.0, 2.0),
    Waypoint(8.0, -24.0, 0.0, 2.0),
)


def turn_scenario(seed: int = 0) -> World:
    """Anna (the astronaut) turns away during TURN_AWAY, a stranger (SECOND_PERSON) beside her
    from 8 s on."""
    world = World(seed=seed)
    world.add_person(astronaut(TURN_PATH, TURN_NAME, turned_away=(TURN_AWAY,)))
    world.add_person(second_person(STRANGER_PATH))
    return world


# demo_scenario: the head first faces only a poster; the person comes in from its left,
# walks, turns round for 3 s while followed, leaves the head's reach and comes back to
# stand where WALK_PATH ends (the demo's "look left" and "learn person" find them there).
DEMO_POSTER = Waypoint(0.0, -40.0, 8.0, 2.5)
DEMO_TURN = (13.0, 16.0)
DEMO_PATH = (
    Waypoint(0.0, 40.0, 2.0, 1.8),
    Waypoint(1.0, 40.0, 2.0, 1.8),
    Waypoint(4.0, -20.0, 2.0, 1.6),  # in view of the head at the poster from 3.55 s on
    Waypoint(11.0, 30.0, 5.0, 1.4),
    Waypoint(DEMO_TURN[0], 30.0, 5.0, 1.4),
    Waypoint(DEMO_TURN[1], 40.0, 4.0, 1.5),
    *WALK_PATH[-4:],  # to azimuth 45 by 17 s, out of reach and back
)


def demo_scenario(seed: int = 0) -> World:
    """ASTRONAUT walks DEMO_PATH, turned away during DEMO_TURN; the head starts facing a
    poster of another face, the person not yet in view."""
    world = World(seed=seed, start_pose=HeadPose(DEMO_POSTER.azimuth, DEMO_POSTER.elevation))
    world.add_poster(
        second_face(), DEMO_POSTER.azimuth, DEMO_POSTER.elevation, DEMO_POSTER.distance_m
    )
    world.add_person(astronaut(DEMO_PATH, turned_away=(DEMO_TURN,)))
    return world
