"""Person tracks over frames with ids: Starke et al.'s cluster filter (their alg. III.1).

The reference gives the filter's parameters (kmin = 5, kmax = 10, v = 2.5, v' = 1.5,
c = -1.5, c' = -3.0); this is our reading of how they act, parallel to their face filter
(alg. III.2, perception/face_filter.py):

- each frame's people are matched to the tracks one to one by the Hungarian method on the
  distance between their head centres, within `gate_m` (in the head's world frame when
  the frame's rotation is given: a head that turns moves everyone in the sensor's frame).
  Heads, not ground points: a ground point is the centroid dropped onto the fitted
  floor, and that fit can jump from one frame to the next (in the simulated walk the
  ground point jumped by over a metre, and one person got three track ids); the top of
  a person is measured directly;
- a matched track's count k rises by v when the detection was confirmed by the classifier
  (HOG) and by v' when depth alone vouched for it (no colour); it is capped at kmax;
- a track that misses falls by c while it is true (k >= kmin: a person hidden for a few
  frames is kept) and by c' while it is still tentative, so a passing false detection dies
  fast; a track at k <= 0 is dropped;
- an unmatched detection starts a track with k = v (or v');
- a track is reported (`true_tracks`) while k >= kmin: two HOG-confirmed frames in a
  row, or four vouched for by depth alone (as while following).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.people_depth import Person


@dataclass(frozen=True)
class ClusterFilterSettings:
    kmin: float = 5.0
    kmax: float = 10.0
    v: float = 2.5
    v_depth_only: float = 1.5  # v'
    c: float = -1.5
    c_tentative: float = -3.0  # c'
    gate_m: float = 0.6  # a walking person moves 5 cm a frame at 30 Hz


@dataclass(frozen=True)
class PersonTrack:
    """A tracked person: a stable id, the count k, the latest detection (kept on a miss,
    `seen` False) and where its head was (in the tracking frame)."""

    id: int
    k: float
    person: Person
    seen: bool
    place: tuple[float, float, float]


class PersonTracks:
    """The cluster filter. `step(people)` once a frame; `tracks_` are all live tracks,
    `true_tracks()` the reported ones."""

    def __init__(self, settings: ClusterFilterSettings | None = None) -> None:
        self.settings = settings or ClusterFilterSettings()
        self.tracks_: list[PersonTrack] = []
        self._next_id = 1

    def step(
        self, people: tuple[Person, ...] | list[Person], rotation: np.ndarray | None = None
    ) -> list[PersonTrack]:
        """Update with one frame's people; returns the true tracks. `rotation`: the
        frame's world-to-sensor rotation (geometry.head_frame.head_rotation), so people
        are tracked where they stand in the room; None tracks in the sensor's frame."""
        s = self.settings
        places = np.array([p.head_centre for p in people], float).reshape(-1, 3)
        if rotation is not None:
            places = places @ rotation  # R^T p, row by row
        pairs = self._assign(places)
        matched = {t: d for t, d in pairs}
        kept = []
        for t, track in enumerate(self.tracks_):
            if t in matched:
                d = matched[t]
                k = min(track.k + self._gain(people[d]), s.kmax)
                kept.append(PersonTrack(track.id, k, people[d], True, tuple(places[d])))
                continue
            k = track.k + (s.c if track.k >= s.kmin else s.c_tentative)
            if k > 0:
                kept.append(PersonTrack(track.id, k, track.person, False, track.place))
        used = set(matched.values())
        for d, person in enumerate(people):
            if d not in used:
                place = tuple(places[d])
                kept.append(PersonTrack(self._next_id, self._gain(person), person, True, place))
                self._next_id += 1
        self.tracks_ = kept
        return self.true_tracks()

    def true_tracks(self) -> list[PersonTrack]:
        return [t for t in self.tracks_ if t.k >= self.settings.kmin]

    def _gain(self, person: Person) -> float:
        return self.settings.v if person.hog_score is not None else self.settings.v_depth_only

    def _assign(self, new: np.ndarray) -> list[tuple[int, int]]:
        if not self.tracks_ or not len(new):
            return []
        from scipy.optimize import linear_sum_assignment

        old = np.array([t.place for t in self.tracks_])
        distance = np.linalg.norm(old[:, None] - new[None], axis=2)
        cost = np.where(distance <= self.settings.gate_m, distance, 1e6)
        rows, cols = linear_sum_assignment(cost)
        return [
            (int(r), int(c))
            for r, c in zip(rows, cols, strict=True)
            if distance[r, c] <= self.settings.gate_m
        ]
