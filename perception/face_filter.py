"""Spatio-temporal face filter (Starke et al., alg. III.2): only faces seen again and again count.

A detection is matched to a tracked face when their intersection covers at least
`overlap` of the tracked box and the area ratio is within 1 +- `size_tolerance`;
matches raise a track's count k (up to k_max), misses lower it, and a track that
misses while k < k_min is dropped. A face is confirmed while k >= k_min, so a
false detection that flickers for a frame or two never reaches enrollment.
"""

from __future__ import annotations

from dataclasses import dataclass

from perception.geometry import Box, Detection


@dataclass(frozen=True)
class FilteredFace:
    """A tracked face candidate: its latest box, its count k, and whether it is confirmed."""

    id: int
    box: Box
    k: int
    confirmed: bool
    detected: bool  # this frame's detection matched it


class FaceFilter:
    """Confirms faces over frames; parameters from Starke et al. (oA, sA, kmin, kmax)."""

    def __init__(
        self, overlap: float = 0.5, size_tolerance: float = 0.2, k_min: int = 3, k_max: int = 6
    ):
        self.overlap = overlap
        self.size_tolerance = size_tolerance
        self.k_min = k_min
        self.k_max = k_max
        self._tracks: dict[int, tuple[Box, int]] = {}
        self._next_id = 0

    def reset(self) -> None:
        self._tracks = {}

    def matches(self, tracked: Box, candidate: Box) -> bool:
        if tracked.area <= 0:
            return False
        covered = tracked.intersection(candidate) / tracked.area
        ratio = candidate.area / tracked.area
        return covered >= self.overlap and abs(ratio - 1.0) <= self.size_tolerance

    def update(self, detections: list[Detection]) -> list[FilteredFace]:
        """Fold in one frame's detections; every live candidate, confirmed or not."""
        unmatched = list(detections)
        faces = []
        for track_id, (box, k) in list(self._tracks.items()):
            match = next((d for d in unmatched if self.matches(box, d.box)), None)
            if match is not None:
                unmatched.remove(match)
                box, k = match.box, min(k + 1, self.k_max)
            elif k < self.k_min:
                del self._tracks[track_id]
                continue
            else:
                k -= 1
            self._tracks[track_id] = (box, k)
            faces.append(FilteredFace(track_id, box, k, k >= self.k_min, match is not None))
        for det in unmatched:
            track_id, self._next_id = self._next_id, self._next_id + 1
            self._tracks[track_id] = (det.box, 1)
            faces.append(FilteredFace(track_id, det.box, 1, 1 >= self.k_min, True))
        return faces

    def confirmed(self, detections: list[Detection]) -> list[FilteredFace]:
        """`update`, keeping only the confirmed faces."""
        return [face for face in self.update(detections) if face.confirmed]
