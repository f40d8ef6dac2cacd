"""Several faces at once: one track each, Hungarian assignment, and which one the head follows.

Every frame each track predicts; detections are assigned to tracks by the
Hungarian method (scipy's linear_sum_assignment) on squared Mahalanobis
distance, with pairs forbidden that lie outside the chi-square gate or do not
look like the track's face (its size and colour: BoxTracker.accepts). Unassigned
detections start new tracks. The followed target is the named person when a
`name_of` callback names one, else the largest (closest) confirmed face, and
it does not switch while that face is still tracked. A `may_follow` hook (a face on a
person's body: states/follow_depth.py) can keep a face from becoming the target; it
is not asked again about the target while it is tracked. A `name_carried` hook names a
new face before the recogniser is asked (the name its body's earlier face was given).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from perception.geometry import Box, Detection
from perception.lk_tracker import LKTracker
from perception.particle_tracker import ParticleTracker
from perception.tracker import BoxTracker, Track

TRACKERS: dict[str, type[BoxTracker]] = {
    "kalman": BoxTracker,
    "lk": LKTracker,
    "particle": ParticleTracker,
}

# name_of(track_id, frame, box) -> the person's name, or None when not recognised.
NameOf = Callable[[int, np.ndarray, Box], "str | None"]

_FORBIDDEN = 1e9


def make_tracker(kind: str, **settings) -> BoxTracker:
    """A single-face tracker by name: kalman, lk or particle."""
    if kind not in TRACKERS:
        raise ValueError(f"tracker {kind!r} is unknown (known: {', '.join(TRACKERS)})")
    return TRACKERS[kind](**settings)


class MultiTracker:
    """One tracker per face; `step` returns the followed track (or None) and keeps the rest."""

    def __init__(
        self,
        kind: str = "kalman",
        settings: dict | None = None,
        confirm_hits: int = 3,
        max_tracks: int = 8,
        name_of: NameOf | None = None,
        target_name: str | None = None,
    ):
        """`confirm_hits`: detections a new track needs before it may become the target
        (the spatio-temporal confirmation). `target_name`: follow this person when
        `name_of` recognises them."""
        make_tracker(kind)  # fail now on an unknown kind, not on the first face
        self.kind = kind
        self.settings = dict(settings or {})
        self.confirm_hits = confirm_hits
        self.max_tracks = max_tracks
        self.name_of = name_of
        self.target_name = target_name
        # may_follow(track): whether this face may become the target (None: any may)
        self.may_follow: Callable[[Track], bool] | None = None
        # name_carried(track): a name known for this face without recognising it, or None
        self.name_carried: Callable[[Track], str | None] | None = None
        self._trackers: dict[int, BoxTracker] = {}
        self._names: dict[int, str | None] = {}
        self._next_id = 1
        self.target_id: int | None = None
        self.tracks_: list[Track] = []

    @property
    def active(self) -> bool:
        return bool(self._trackers)

    @property
    def names_(self) -> dict[int, str]:
        """The tracks named so far, by the recogniser or by the body they are on (the
        name_carried hook): track id -> name."""
        return {i: name for i, name in self._names.items() if name is not None}

    def reset(self) -> None:
        self._trackers, self._names, self.target_id, self.tracks_ = {}, {}, None, []

    def shift(self, dx: float, dy: float) -> None:
        """The head turned: every face moves in the image by the same amount."""
        for tracker in self._trackers.values():
            tracker.shift(dx, dy)

    def search_region(self, grow: float = 2.2) -> Box | None:
        """Around the followed face's prediction (None while nothing is followed)."""
        tracker = self._trackers.get(self.target_id)
        return tracker.search_region(grow) if tracker is not None else None

    def search_regions(self, grow: float = 2.2) -> list[Box]:
        """Around every tracked face's prediction: where to look on the next frame."""
        return [t.search_region(grow) for t in self._trackers.values()]

    def step(
        self, t: float, detections: list[Detection], image: np.ndarray | None = None
    ) -> Track | None:
        """Predict every track to t, assign detections, start and drop tracks, pick the target."""
        ids = list(self._trackers)
        predicted = {i: self._trackers[i].predict(t) for i in ids}
        assigned = self._assign(ids, detections, image)
        tracks = []
        for i in ids:
            det = assigned.get(i)
            track = self._trackers[i].update(t, det, image, predicted[i])
            if track is None:
                del self._trackers[i]
                self._names.pop(i, None)
                continue
            tracks.append(replace(track, track_id=i))
        taken = {id(d) for d in assigned.values()}
        for det in detections:
            if id(det) in taken or len(self._trackers) >= self.max_tracks:
                continue
            tracker = make_tracker(self.kind, **self.settings)
            i, self._next_id = self._next_id, self._next_id + 1
            self._trackers[i] = tracker
            tracks.append(replace(tracker.start(t, det.box, image), track_id=i))
        self.tracks_ = tracks
        self._name_new(tracks, image)
        return self._select(tracks)

    def _assign(
        self, ids: list[int], detections: list[Detection], image: np.ndarray | None
    ) -> dict[int, Detection]:
        if not ids or not detections:
            return {}
        # imported at the first assignment, not at every start of Eva (SciPy's optimize
        # and linalg take a third of a second)
        from scipy.optimize import linear_sum_assignment

        cost = np.full((len(ids), len(detections)), _FORBIDDEN)
        for r, i in enumerate(ids):
            tracker = self._trackers[i]
            for c, det in enumerate(detections):
                if tracker.accepts(det.box, image):
                    cost[r, c] = tracker.distance2(det.box)
        rows, cols = linear_sum_assignment(cost)
        return {
            ids[r]: detections[c]
            for r, c in zip(rows, cols, strict=True)
            if cost[r, c] < _FORBIDDEN
        }

    def _name_new(self, tracks: list[Track], image: np.ndarray | None) -> None:
        """Name the tracks not named yet (new or still uncertain): the name carried, else
        the recogniser's."""
        for track in tracks:
            if self._names.get(track.track_id) is not None or not track.detected:
                continue
            name = self.name_carried(track) if self.name_carried is not None else None
            if name is None and self.name_of is not None and image is not None:
                name = self.name_of(track.track_id, image, track.box)
            self._names[track.track_id] = name

    def _select(self, tracks: list[Track]) -> Track | None:
        by_id = {track.track_id: track for track in tracks}
        if self.target_name is not None:
            named = [
                i
                for i, n in self._names.items()
                if n == self.target_name
                and i in by_id
                and (i == self.target_id or self._may_follow(by_id[i]))
            ]
            if named:
                # the one followed so far, if it is still among them (a face that came back
                # on the same body may carry the same name meanwhile)
                self.target_id = self.target_id if self.target_id in named else named[0]
                return by_id[self.target_id]
            # Following someone by name: any other face is ignored, however large.
            self.target_id = None
            return None
        if self.target_id in by_id:
            return by_id[self.target_id]  # no switching while the target is tracked
        candidates = [t for t in tracks if t.hits >= self.confirm_hits and self._may_follow(t)]
        if not candidates:
            self.target_id = None
            return None
        best = max(candidates, key=lambda t: t.box.area)
        self.target_id = best.track_id
        return best

    def _may_follow(self, track: Track) -> bool:
        return self.may_follow is None or self.may_follow(track)
