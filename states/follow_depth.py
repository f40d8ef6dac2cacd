"""Depth for the follow loop (follow.depth): faces on bodies, and the followed person's body.

A depth frame and its people cost some 20-40 ms (the simulated camera's render included;
more on a busy machine), more than a 30 Hz frame has room for, so one is
taken every `every`-th frame: in the frame loop in the lockstep simulated world (a seed
gives the same session every time), in a worker thread on live cameras (the frames it
takes are not lost). The people of each depth frame are tracked over frames (Starke's
cluster filter, perception/person_tracks.py), and the face followed is tied to the
person track under it (Starke's fusion, alg. III.3): that person is then the one
followed. While their face is turned away or hidden, the head points at their head
region, only a face on their head may become the followed one, and it takes the name
the person's earlier face was given. A person track that ends is reported once (`lost`).

A face is judged against the head regions of the last depth frame, moved by the head's
turn since that frame. A depth camera that fails or gives a frame that is no use (all
NaN, not a grid) is named once in the log, and until a good frame comes every face is
judged on colour alone, as without depth.
"""

from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from geometry import Pinhole
from geometry.head_frame import head_rotation
from hardware.depth_protocol import DepthCamera
from hardware.protocols import DeviceError, HeadPose
from perception.face_body import FaceBody, HeadRegion
from perception.geometry import Box
from perception.people_depth import GroundPrior
from perception.person_tracks import PersonTracks
from perception.pointcloud import CloudError
from perception.tracker import Track

log = logging.getLogger(__name__)

# (head pose at the depth frame, its fusion) or the reason the frame was no use
_Measured = tuple[HeadPose, FaceBody | None, Exception | None]


@dataclass(frozen=True)
class Lost:
    """The followed person's track ended: their name (None: not named)."""

    name: str | None


class BodyCheck:
    """`may_follow(track)`: the tracked face is on a person (MultiTracker's hook);
    `follow(track, tracks, names)` ties the followed face to its person and names the
    people under named faces; `held_head()` is where the followed person's head is while
    no face is followed."""

    def __init__(
        self,
        depth: DepthCamera,
        geometry: Pinhole,
        every: int = 6,
        background: bool = False,
    ):
        self.depth = depth
        self.geometry = geometry
        self.every = every
        self.background = background
        self.person_id: int | None = None  # the followed person's track
        self._now = HeadPose(0.0, 0.0)
        self._held: _Measured | None = None
        self._ids: tuple[int, ...] = ()  # the person track of each of the fusion's people
        self._true: set[int] = set()  # the true (confirmed) person tracks
        self._people = PersonTracks()
        self._heads: dict[int, tuple[HeadPose, HeadRegion]] = {}  # last seen, per true track
        self._names: dict[int, str] = {}  # what the faces on a person track were named
        self._lost: Lost | None = None
        self._warned = False
        self._pool: ThreadPoolExecutor | None = None
        self._job: Future | None = None

    def frame(self, count: int, pose: HeadPose) -> None:
        """The loop's count-th frame, seen from `pose`: take a depth frame when it is due.
        The depth frame is taken as seen from this pose too: the worker does not ask the
        head (a live head's bus is the frame loop's and the goal sender's)."""
        self._now = pose
        due = count % self.every == 0
        if not self.background:
            if due:
                self._hold(self._measure(pose))
            return
        if self._job is not None and self._job.done():
            self._hold(self._job.result())
            self._job = None
        if due and self._job is None:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(1, thread_name_prefix="follow-depth")
            self._job = self._pool.submit(self._measure, pose)

    def may_follow(self, track: Track) -> bool:
        """A face may be followed when it lies on a person's head; while a person is
        followed, only on theirs."""
        if self._held is None:
            return False  # the first depth frame is still being measured
        if self._held[1] is None:
            return True  # no use: colour alone
        person = self._person_under(track.box)
        return person is not None and self.person_id in (None, person)

    def follow(
        self,
        track: Track | None,
        tracks: tuple[Track, ...] = (),
        names: dict[int, str] | None = None,
    ) -> None:
        """This frame's followed face (None: none), every tracked face and the names given
        them: the person under the followed face is the one followed from now on, and each
        person under a named face carries that name (Starke's fusion: a face its body, a
        body its face). While a face is followed, a person track that ended is no loss to
        report (a new one forms under the face)."""
        names = names or {}
        if track is not None:
            self._lost = None
        for face in tracks:
            name = names.get(face.track_id)
            if name is not None and face.detected:
                person = self._person_under(face.box)
                if person in self._true:  # a tentative track may still be a passing false one
                    self._names[person] = name
        if track is None or not track.detected:
            return
        person = self._person_under(track.box)
        if person in self._true:
            self.person_id = person

    def name_on(self, track: Track) -> str | None:
        """The name a face was given earlier on the person under this face (a face that
        comes back after a turn), or None."""
        person = self._person_under(track.box)
        return self._names.get(person) if person is not None else None

    def held_head(self) -> Box | None:
        """The followed person's head region in the image now (None: no one is followed)."""
        if self.person_id not in self._heads:
            return None
        at, region = self._heads[self.person_id]
        return self._now_box(region.box, at)

    def head_regions(self) -> list[Box]:
        """The head regions of every tracked person, in the image now: where faces are
        looked for."""
        return [self._now_box(region.box, at) for at, region in self._heads.values()]

    def lost(self) -> Lost | None:
        """The followed person's track ended since the last call (once), else None."""
        lost, self._lost = self._lost, None
        return lost

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)

    def _person_under(self, box: Box) -> int | None:
        """The person track whose head a face box (seen now) lies on, at that head's
        depth, in the last depth frame."""
        if self._held is None or self._held[1] is None:
            return None
        at, fusion, _ = self._held
        du, dv = self._shift(box.center, self._now, at)
        index = fusion.head_of(box.shifted(du, dv))
        return self._ids[index] if index is not None else None

    def _now_box(self, box: Box, at: HeadPose) -> Box:
        """A box seen from pose `at`, where it is seen from the head's pose now."""
        du, dv = self._shift(box.center, at, self._now)
        return box.shifted(du, dv)

    def _shift(self, centre: tuple[float, float], seen: HeadPose, to: HeadPose):
        u, v = centre
        return self.geometry.shift_for_turn(u, v, to.pan - seen.pan, to.tilt - seen.tilt)

    def _measure(self, pose: HeadPose) -> _Measured:
        fusion = FaceBody(self.geometry)
        try:
            fusion.update(self.depth.read().points, self._prior(pose))
        except (DeviceError, CloudError) as err:
            return pose, None, err
        return pose, fusion, None

    def _prior(self, pose: HeadPose) -> GroundPrior:
        """The floor's normal where the head's pose puts it: the world's up in the sensor's
        frame (a head tilted 30 degrees down sees the floor tilted 30 degrees)."""
        up = head_rotation(pose.pan, pose.tilt) @ np.array([0.0, 0.0, 1.0])
        return GroundPrior(normal=tuple(float(c) for c in up))

    def _hold(self, measured: _Measured) -> None:
        self._held = measured
        at, fusion, err = measured
        if err is not None and not self._warned:
            self._warned = True
            log.warning("%s: following on colour alone until a good depth frame comes", err)
        people = fusion.people_ if fusion is not None else ()
        self._people.step(people, head_rotation(at.pan, at.tilt))
        ids = {id(t.person): t.id for t in self._people.tracks_ if t.seen}
        self._ids = tuple(ids[id(p)] for p in people)
        self._true = true = {t.id for t in self._people.true_tracks()}
        # The followed person's track is kept while it lives, true or not: one missed depth
        # frame drops a track just confirmed below kmin, and that is no loss to report.
        alive = {t.id for t in self._people.tracks_}
        kept = true | ({self.person_id} & alive)
        for person_id, region in zip(self._ids, fusion.regions_ if fusion else (), strict=True):
            self._heads[person_id] = (at, region)
        self._heads = {i: head for i, head in self._heads.items() if i in kept}
        if self.person_id is not None and self.person_id not in alive:
            # A depth camera that failed lost sight of everyone, not the person: the body
            # is let go (colour alone) without telling anyone they are gone.
            if err is None:
                self._lost = Lost(self._names.get(self.person_id))
            self.person_id = None
        self._names = {i: name for i, name in self._names.items() if i in kept}
