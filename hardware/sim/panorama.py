"""A procedural room seen from the head: a full-circle panorama, the same for the same seed.

The room is a box with the head inside it; every panorama pixel is a ray that
hits a wall, the floor or the ceiling, and walls are painted in wall
coordinates (metres along the wall, metres above the floor), so doors, windows,
shelves and furniture keep their real proportions and perspective.
The panorama is linear in direction: column x is azimuth 180 - (x + 0.5)/ppd
(azimuth grows to the left, as in a camera image) and row y is elevation
EL_MAX - (y + 0.5)/ppd.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from hardware.sim.bodies import Room, room_rng

PX_PER_DEG = 11.0
EL_MAX = 60.0  # the panorama covers elevations -EL_MAX..EL_MAX

BGR = tuple[float, float, float]


@dataclass(frozen=True)
class Panorama:
    """A BGR uint8 image covering azimuth 180..-180 left to right and elevation EL_MAX..-EL_MAX."""

    image: np.ndarray
    px_per_deg: float = PX_PER_DEG
    el_max: float = EL_MAX

    def x_of(self, azimuth: np.ndarray | float) -> np.ndarray | float:
        """Column coordinate (pixel centres at integers) of an azimuth in -180..180."""
        return (180.0 - azimuth) * self.px_per_deg - 0.5

    def y_of(self, elevation: np.ndarray | float) -> np.ndarray | float:
        """Row coordinate (pixel centres at integers) of an elevation."""
        return (self.el_max - elevation) * self.px_per_deg - 0.5


@lru_cache(maxsize=4)
def make_panorama(seed: int = 0) -> Panorama:
    """Build the room for this seed; cached, and the image is read-only, so share it freely."""
    image = _RoomPainter(room_rng(seed)).paint()
    image.setflags(write=False)
    return Panorama(image)


@dataclass(frozen=True)
class _Wall:
    """One wall: its distance from the head along its normal and its length."""

    distance: float
    length: float


class _RoomPainter:
    """Casts a ray per panorama pixel and paints the room it hits."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        width, height = round(360 * PX_PER_DEG), round(2 * EL_MAX * PX_PER_DEG)
        az = np.radians(180.0 - (np.arange(width) + 0.5) / PX_PER_DEG)
        el = np.radians(EL_MAX - (np.arange(height) + 0.5) / PX_PER_DEG)
        self.tan_el = np.tan(el).astype(np.float32)
        room = Room.draw(rng)
        front, back, left, right = room.front_m, room.back_m, room.left_m, room.right_m
        self.eye, self.ceiling = room.floor_below_m, room.ceiling_m
        cos, sin = np.cos(az), np.sin(az)
        # Walls in counter-clockwise order (front, left, back, right); s runs counter-clockwise.
        with np.errstate(divide="ignore"):
            hits = np.stack(
                [
                    np.where(cos > 0, front / cos, np.inf),
                    np.where(sin > 0, left / sin, np.inf),
                    np.where(cos < 0, -back / cos, np.inf),
                    np.where(sin < 0, -right / sin, np.inf),
                ]
            )
        self.wall_of = np.argmin(hits, axis=0)
        self.r = hits[self.wall_of, np.arange(width)].astype(np.float32)
        x, y = self.r * cos, self.r * sin
        self.s = np.choose(self.wall_of, [y + right, front - x, left - y, x + back])
        self.walls = [
            _Wall(front, left + right),
            _Wall(left, front + back),
            _Wall(back, left + right),
            _Wall(right, front + back),
        ]
        self.x, self.y = (self.r * cos).astype(np.float32), (self.r * sin).astype(np.float32)
        self.image = np.zeros((height, width, 3), np.float32)

    def paint(self) -> np.ndarray:
        self._paint_walls()
        self._paint_floor()
        self._paint_ceiling()
        self._furnish()
        self._texture()
        return np.clip(self.image, 0, 255).astype(np.uint8)

    # Surfaces -----------------------------------------------------------

    def _z(self) -> np.ndarray:
        """Height above the floor where each pixel's ray meets the wall."""
        return self.eye + self.tan_el[:, None] * self.r[None, :]

    def _paint_walls(self) -> None:
        rng = self.rng
        paints = [_muted(rng, 170, 215) for _ in self.walls]
        colour = np.asarray(paints, np.float32)[self.wall_of]  # per column
        # One wall gets striped wallpaper, so walls differ in texture as well as colour.
        striped = int(rng.integers(len(self.walls)))
        period = rng.uniform(0.12, 0.25)
        stripe = (self.wall_of == striped) & (np.mod(self.s, period) < period / 2)
        colour[stripe] *= 0.94
        # Light falls off toward the corners (grazing angle, distance) and the floor.
        facing = np.asarray([w.distance for w in self.walls], np.float32)[self.wall_of] / self.r
        colour *= (0.72 + 0.28 * facing)[:, None]
        z = self._z()
        on_wall = (z >= 0.0) & (z <= self.ceiling)
        height_shade = 0.9 + 0.1 * np.clip(z / self.ceiling, 0.0, 1.0)
        np.copyto(
            self.image, colour[None, :, :] * height_shade[..., None], where=on_wall[..., None]
        )

    def _paint_floor(self) -> None:
        below = slice(int(np.searchsorted(-self.tan_el, 0.0, side="right")), None)
        ground = self.eye / -self.tan_el[below, None]  # distance to where the ray meets the floor
        on_floor = ground <= self.r[None, :]
        scale = ground / self.r[None, :]
        gx, gy = self.x[None, :] * scale, self.y[None, :] * scale
        rng = self.rng
        wood = np.asarray(_muted(rng, 70, 130, warm=True), np.float32)
        tones = rng.uniform(0.9, 1.1, 64).astype(np.float32)
        plank_width = np.float32(rng.uniform(0.12, 0.2))
        plank = np.floor(gy / plank_width).astype(np.int32)
        # Boards are staggered and differ a little in tone; only the long seams
        # are dark, as dark end joints between long ones look like eyes to Viola-Jones.
        board = np.floor((gx + (plank % 7) * np.float32(0.37)) / np.float32(1.4)).astype(np.int32)
        tone = tones[(plank * 31 + board * 17) % tones.size]
        tone[gy - plank * plank_width < 0.012] = 0.7
        # The floor darkens with distance, as it is lit from above.
        tone *= 0.75 + 0.25 * np.exp(-ground / 4.0)
        floor = wood * tone[..., None]
        # A rug under the middle of the room.
        rx0, ry0 = rng.uniform(-1.5, -0.5), rng.uniform(-1.5, -0.5)
        rug = (gx > rx0) & (gx < rx0 + 2.0) & (gy > ry0) & (gy < ry0 + 1.4)
        border = rug & ~(
            (gx > rx0 + 0.15) & (gx < rx0 + 1.85) & (gy > ry0 + 0.15) & (gy < ry0 + 1.25)
        )
        floor[rug] = _muted(rng, 90, 150)
        floor[border] = _muted(rng, 50, 90)
        np.copyto(self.image[below], floor, where=on_floor[..., None])

    def _paint_ceiling(self) -> None:
        above = slice(0, int(np.searchsorted(-self.tan_el, 0.0)))
        ground = (self.ceiling - self.eye) / self.tan_el[above, None]
        on_ceiling = ground <= self.r[None, :]
        white = np.asarray(_muted(self.rng, 215, 240), np.float32)
        ceiling = white * (0.85 + 0.15 * np.exp(-ground / 3.0))[..., None]
        np.copyto(self.image[above], ceiling, where=on_ceiling[..., None])

    # Furniture ----------------------------------------------------------

    def rect(
        self,
        wall: int,
        s0: float,
        s1: float,
        z0: float,
        z1: float,
        colour: BGR | Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        """Paint a wall rectangle, or call colour(s, z) for a patterned one."""
        cols = np.flatnonzero((self.wall_of == wall) & (self.s >= s0) & (self.s < s1))
        # s is monotonic along a wall, so the columns are one run, or two where
        # the back wall crosses the panorama's seam at azimuth 180.
        for run in np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1):
            if run.size:
                self._rect_columns(run[0], run[-1] + 1, s0, z0, z1, colour)

    def _rect_columns(
        self,
        c0: int,
        c1: int,
        s0: float,
        z0: float,
        z1: float,
        colour: BGR | Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        r = self.r[c0:c1]
        # Rows whose rays can meet the rectangle: tan(el) within its z span at some column.
        lo = (z0 - self.eye) / r.max() if z0 >= self.eye else (z0 - self.eye) / r.min()
        hi = (z1 - self.eye) / r.min() if z1 >= self.eye else (z1 - self.eye) / r.max()
        r0 = int(np.searchsorted(-self.tan_el, -hi))
        r1 = int(np.searchsorted(-self.tan_el, -lo, side="right"))
        if r1 <= r0:
            return
        z = self.eye + self.tan_el[r0:r1, None] * r[None, :]
        inside = (z >= z0) & (z < z1)
        block = self.image[r0:r1, c0:c1]
        if callable(colour):
            s = np.broadcast_to(self.s[None, c0:c1], z.shape)
            block[inside] = colour(s[inside] - s0, z[inside] - z0)
        else:
            block[inside] = colour

    def _furnish(self) -> None:
        rng = self.rng
        for wall in range(len(self.walls)):
            self.rect(wall, -1.0, 99.0, 0.0, 0.09, _muted(rng, 200, 235))  # skirting board
        occupied: list[list[tuple[float, float, bool]]] = [[] for _ in self.walls]
        # A door and a window always, then whatever else fits.
        pieces = [_door, _window] + [
            [_shelf, _sofa, _cabinet, _window, _table][int(i)] for i in rng.integers(0, 5, 5)
        ]
        for piece in pieces:
            width = piece.width(rng)
            spot = self._free_spot(occupied, width)
            if spot is None:
                continue
            wall, s0 = spot
            occupied[wall].append((s0, s0 + width, piece.tall))
            piece.paint(self, rng, wall, s0, width)
        for _ in range(int(rng.integers(2, 5))):
            wall = int(rng.integers(len(self.walls)))
            width, height = rng.uniform(0.4, 0.9), rng.uniform(0.3, 0.6)
            s0 = rng.uniform(0.3, self.walls[wall].length - width - 0.3)
            if not any(tall and a < s0 + width and s0 < b for a, b, tall in occupied[wall]):
                _picture(self, rng, wall, s0, width, rng.uniform(1.35, 1.8), height)

    def _free_spot(
        self, occupied: list[list[tuple[float, float, bool]]], width: float
    ) -> tuple[int, float] | None:
        for _ in range(40):
            wall = int(self.rng.integers(len(self.walls)))
            room = self.walls[wall].length - width - 0.2
            if room <= 0.2:
                continue
            s0 = self.rng.uniform(0.2, room)
            if all(s0 + width + 0.15 < a or b + 0.15 < s0 for a, b, _ in occupied[wall]):
                return wall, s0
        return None

    def _texture(self) -> None:
        """Low-frequency blotches and fine grain, so surfaces are not flat colour."""
        height, width = self.image.shape[:2]
        coarse = self.rng.normal(0.0, 1.0, (24, 72)).astype(np.float32)
        coarse = np.pad(coarse, ((0, 0), (2, 2)), mode="wrap")
        pad = round(width * 2 / 72)
        blotch = cv2.resize(coarse, (width + 2 * pad, height), interpolation=cv2.INTER_CUBIC)
        self.image *= (1.0 + 0.025 * blotch[:, pad : pad + width])[..., None]
        self.image += 2.0 * self.rng.standard_normal((height, width, 1), dtype=np.float32)
        # Hard painted edges would alias; real surfaces are a little soft.
        self.image[:] = cv2.GaussianBlur(self.image, (0, 0), 0.7)


def _muted(rng: np.random.Generator, low: float, high: float, warm: bool = False) -> BGR:
    """A random unsaturated colour with brightness between low and high."""
    base = rng.uniform(low, high)
    tint = rng.normal(0.0, 0.08, 3)
    if warm:
        tint = np.asarray([-0.25, -0.05, 0.15]) + 0.3 * tint
    b, g, r = np.clip(base * (1.0 + tint), 0, 255)
    return float(b), float(g), float(r)


@dataclass(frozen=True)
class _Piece:
    """A kind of furniture: how wide it comes and how to paint it at s0 on a wall."""

    widths: tuple[float, float]
    paint: Callable[[_RoomPainter, np.random.Generator, int, float, float], None]
    tall: bool  # whether it leaves no room for a picture above it

    def width(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(*self.widths))


def _paint_door(p: _RoomPainter, rng: np.random.Generator, wall: int, s0: float, w: float) -> None:
    frame = _muted(rng, 200, 240)
    leaf = _muted(rng, 90, 200, warm=bool(rng.integers(2)))
    p.rect(wall, s0 - 0.07, s0 + w + 0.07, 0.0, 2.12, frame)
    p.rect(wall, s0, s0 + w, 0.0, 2.05, leaf)
    darker = tuple(0.85 * c for c in leaf)
    for z0, z1 in ((0.2, 0.95), (1.15, 1.9)):  # two recessed panels
        p.rect(wall, s0 + 0.12, s0 + w - 0.12, z0, z1, darker)
    p.rect(wall, s0 + w - 0.14, s0 + w - 0.05, 1.0, 1.04, (60.0, 60.0, 65.0))  # handle


def _paint_window(
    p: _RoomPainter, rng: np.random.Generator, wall: int, s0: float, w: float
) -> None:
    z0, z1 = 0.9, 2.15
    p.rect(wall, s0 - 0.08, s0 + w + 0.08, z0 - 0.1, z1 + 0.06, _muted(rng, 215, 240))
    horizon = rng.uniform(0.25, 0.45)  # fraction of the glass below the skyline

    def view(s: np.ndarray, z: np.ndarray) -> np.ndarray:
        up = z / (z1 - z0)
        sky = np.stack([255 - 40 * up, 230 - 45 * up, 205 - 60 * up], axis=-1)
        trees = np.stack([70 + 0 * up, 120 + 10 * np.sin(s * 9.0), 80 + 0 * up], axis=-1)
        skyline = horizon + 0.08 * np.sin(s * 5.0 + 1.3) + 0.04 * np.sin(s * 13.0)
        return np.where((up < skyline)[:, None], trees, sky)

    p.rect(wall, s0, s0 + w, z0, z1, view)
    bar = _muted(rng, 225, 245)
    p.rect(wall, s0 + w / 2 - 0.03, s0 + w / 2 + 0.03, z0, z1, bar)
    p.rect(wall, s0, s0 + w, z0 - 0.1, z0, tuple(0.9 * c for c in bar))  # sill


def _paint_shelf(p: _RoomPainter, rng: np.random.Generator, wall: int, s0: float, w: float) -> None:
    wood = _muted(rng, 190, 230)  # a white-painted shelf
    top = rng.uniform(1.7, 2.1)
    spacing = rng.uniform(0.3, 0.36)
    # Books nearly fill each shelf and differ in hue more than in brightness: a
    # dark gap over a bright row of books is what Viola-Jones takes for eyes.
    p.rect(wall, s0, s0 + w, 0.0, top, tuple(0.8 * c for c in wood))  # back panel
    for z in np.arange(0.05, top - spacing, spacing):
        s = s0 + 0.04
        while s < s0 + w - 0.1:  # books of random width, height and colour
            book = rng.uniform(0.025, 0.06)
            height = spacing * rng.uniform(0.75, 0.95)
            if rng.random() < 0.92:
                brightness = rng.uniform(80, 140)
                colour = tuple(float(c) for c in brightness * rng.uniform(0.6, 1.4, 3))
                p.rect(wall, s, s + book, z + 0.03, z + 0.03 + height, colour)
            s += book + rng.uniform(0.0, 0.004)
        p.rect(wall, s0, s0 + w, z, z + 0.03, wood)
    p.rect(wall, s0, s0 + 0.04, 0.0, top, wood)
    p.rect(wall, s0 + w - 0.04, s0 + w, 0.0, top, wood)
    p.rect(wall, s0, s0 + w, top - 0.03, top, wood)


def _paint_sofa(p: _RoomPainter, rng: np.random.Generator, wall: int, s0: float, w: float) -> None:
    fabric = tuple(float(c) for c in rng.uniform(50, 170, 3))
    shadow = tuple(0.75 * c for c in fabric)
    p.rect(wall, s0, s0 + w, 0.12, 0.85, shadow)  # back
    p.rect(wall, s0 + 0.18, s0 + w - 0.18, 0.12, 0.45, fabric)  # seat
    seats = int(w // 0.7) or 1
    for i in range(1, seats):
        s = s0 + 0.18 + i * (w - 0.36) / seats
        p.rect(wall, s - 0.01, s + 0.01, 0.15, 0.8, tuple(0.65 * c for c in fabric))
    for s in (s0, s0 + w - 0.18):
        p.rect(wall, s, s + 0.18, 0.12, 0.62, fabric)  # arms
        p.rect(wall, s + 0.05, s + 0.09, 0.0, 0.12, (40.0, 40.0, 45.0))  # legs


def _paint_cabinet(
    p: _RoomPainter, rng: np.random.Generator, wall: int, s0: float, w: float
) -> None:
    body = _muted(rng, 80, 220, warm=bool(rng.integers(2)))
    height = rng.uniform(0.7, 1.0)
    p.rect(wall, s0, s0 + w, 0.0, height, body)
    drawers = int(rng.integers(2, 5))
    for i in range(1, drawers):
        z = height * i / drawers
        p.rect(wall, s0 + 0.02, s0 + w - 0.02, z - 0.008, z + 0.008, tuple(0.6 * c for c in body))
    for i in range(drawers):  # one wide handle per drawer, so drawers read as drawers
        z = height * (i + 0.5) / drawers
        p.rect(wall, s0 + w * 0.35, s0 + w * 0.65, z - 0.012, z + 0.012, (70.0, 70.0, 75.0))
    p.rect(wall, s0 + 0.1, s0 + 0.35, height, height + 0.3, _muted(rng, 100, 200))  # a box on top


def _paint_table(p: _RoomPainter, rng: np.random.Generator, wall: int, s0: float, w: float) -> None:
    wood = _muted(rng, 60, 140, warm=True)
    p.rect(wall, s0, s0 + w, 0.7, 0.76, wood)
    for s in (s0 + 0.05, s0 + w - 0.1):
        p.rect(wall, s, s + 0.05, 0.0, 0.7, tuple(0.8 * c for c in wood))
    lamp = s0 + rng.uniform(0.1, w - 0.4)
    p.rect(wall, lamp + 0.13, lamp + 0.17, 0.76, 1.05, (60.0, 60.0, 60.0))  # lamp stem
    p.rect(wall, lamp, lamp + 0.3, 1.05, 1.3, _muted(rng, 200, 240, warm=True))  # shade


def _picture(
    p: _RoomPainter,
    rng: np.random.Generator,
    wall: int,
    s0: float,
    w: float,
    z_mid: float,
    h: float,
) -> None:
    """A framed landscape in horizontal colour bands: pictures, but nothing like a face."""
    z0 = z_mid - h / 2
    p.rect(wall, s0 - 0.03, s0 + w + 0.03, z0 - 0.03, z0 + h + 0.03, _muted(rng, 30, 90))
    bands = np.sort(rng.uniform(0.15, 0.85, 2))
    colours = np.asarray([rng.uniform(40, 230, 3) for _ in range(3)], np.float32)
    phase = rng.uniform(0, 6.28)

    def landscape(s: np.ndarray, z: np.ndarray) -> np.ndarray:
        up = z / h + 0.05 * np.sin(s / w * 6.0 + phase)
        return colours[np.searchsorted(bands, up)]

    p.rect(wall, s0, s0 + w, z0, z0 + h, landscape)


_door = _Piece((0.8, 0.95), _paint_door, tall=True)
_window = _Piece((0.9, 1.6), _paint_window, tall=True)
_shelf = _Piece((0.9, 1.8), _paint_shelf, tall=True)
_sofa = _Piece((1.5, 2.2), _paint_sofa, tall=False)
_cabinet = _Piece((0.7, 1.4), _paint_cabinet, tall=False)
_table = _Piece((0.9, 1.4), _paint_table, tall=False)
