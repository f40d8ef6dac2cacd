"""Measures a simulated session against the world's ground truth, for `--report`.

The truth comes from the simulation (where the face really is), never from the
detector, so a report cannot flatter the tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# A face counts as centred within this share of the image width from the centre.
CENTRED_FRACTION_OF_WIDTH = 0.10
# After the person comes back into reach, the face must be centred again this soon.
REACQUIRE_WITHIN_S = 3.0


@dataclass
class FollowMeter:
    """Counts, over the frames spent in follow_face, how well the true face was centred."""

    width: int
    height: int
    frames: int = 0
    frames_face_visible: int = 0
    frames_in_reach: int = 0
    frames_centred: int = 0
    errors: list[float] = field(default_factory=list)
    _was_in_reach: bool | None = None
    _returned_at: list[float] = field(default_factory=list)
    _reacquired: list[bool] = field(default_factory=list)

    def add(self, t: float, center: tuple[float, float] | None, in_view: bool, in_reach: bool):
        """One following frame: the true face centre (px) and whether it is visible/reachable."""
        self.frames += 1
        self.frames_face_visible += int(in_view)
        centred = False
        if in_reach and center is not None:
            error = math.hypot(center[0] - self.width / 2.0, center[1] - self.height / 2.0)
            centred = error <= CENTRED_FRACTION_OF_WIDTH * self.width
            self.frames_in_reach += 1
            self.frames_centred += int(centred)
            if in_view:  # out of view the pixel error has no meaning (it runs to infinity)
                self.errors.append(error)
        if self._was_in_reach is False and in_reach:
            self._returned_at.append(t)
            self._reacquired.append(False)
        if self._returned_at and centred and not self._reacquired[-1]:
            self._reacquired[-1] = t - self._returned_at[-1] <= REACQUIRE_WITHIN_S
        self._was_in_reach = in_reach

    def pause(self) -> None:
        """Following stopped; a later follow does not count as coming back into reach."""
        self._was_in_reach = None

    def summary(self) -> dict:
        """The figures; one that no frame defined is None (null in JSON), not 0.0: a
        session that never saw a face in reach did not centre it 0 % of the time."""
        return {
            "frames": self.frames,
            "frames_face_visible": self.frames_face_visible,
            "frames_in_reach": self.frames_in_reach,
            "centred_fraction": round(self.frames_centred / self.frames_in_reach, 4)
            if self.frames_in_reach
            else None,
            "mean_error_px": round(sum(self.errors) / len(self.errors), 2) if self.errors else None,
            # None when the person never left the head's reach while it was following.
            "reacquired": all(self._reacquired) if self._reacquired else None,
            "times_left_reach": len(self._returned_at),
        }
