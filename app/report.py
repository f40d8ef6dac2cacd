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

    def add(
        self,
        t: float,
        center: tuple[float, float] | None,
        in_view: bool,
        in_reach: bool,
        facing: bool = True,
    ):
        """One following frame: the true face centre (px), whether it is in view and in
        reach, and whether it faces the head (a face turned away is in view, not visible)."""
        self.frames += 1
        self.frames_face_visible += int(in_view and facing)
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


# A face box grown by this about its centre covers the head and a little more: where the
# head aims while it follows a person whose face is turned away.
HEAD_GROW = 2.5
# A followed person is the same one after a turn when, this long after facing the head
# again, the head follows them (and, with depth, as the same person track).
SAME_AFTER_S = 1.0


def aims_at(point, truth: dict, truths: list[dict], grow: float = 1.0) -> bool:
    """Whether an image point lies on this true face's box (grown about its centre) and
    nearer this face than any other in view. A recording older than the box key has no
    box: nothing lies on it."""
    box = truth.get("box")
    if point is None or box is None or not truth["in_view"] or not all(map(math.isfinite, box)):
        return False
    x1, y1, x2, y2 = box
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    if abs(point[0] - cx) > grow * (x2 - x1) / 2 or abs(point[1] - cy) > grow * (y2 - y1) / 2:
        return False
    near = min(
        (t for t in truths if t["in_view"]),
        key=lambda t: math.hypot(point[0] - t["center"][0], point[1] - t["center"][1]),
    )
    return near["name"] == truth["name"]


@dataclass
class PeopleMeter:
    """Over the frames spent following: on how many the head aimed at a poster, and for
    each turn of a followed person (their face away from the head), how long the head
    kept aiming at them and whether it followed them again afterwards."""

    poster_frames: int = 0
    turns: list[dict] = field(default_factory=list)
    _open: dict[str, dict] = field(default_factory=dict)  # turns going on, by name
    _closing: list[dict] = field(default_factory=list)  # ended, waiting for SAME_AFTER_S
    _on: set[str] = field(default_factory=set)  # whom the head aimed at on the last frame
    _t: float = 0.0  # the last frame's time

    def add(self, t: float, step, truths: list[dict]) -> None:
        """One following frame: the follow step (None: none came) and the true faces."""
        self._t = t
        aim = None
        if step is not None:
            aim = step.track.box.center if step.track is not None else None
            aim = aim or (step.body.center if step.body is not None else None)
        person_id = step.person_id if step is not None else None
        on = {x["name"] for x in truths if aims_at(aim, x, truths, HEAD_GROW)}
        if any(x["is_poster"] and aims_at(aim, x, truths) for x in truths):
            self.poster_frames += 1
        for truth in truths:
            name = truth["name"]
            if truth["is_poster"]:
                continue
            turn = self._open.get(name)
            if not truth.get("facing", True):
                if turn is None and name in self._on:
                    turn = self._open[name] = {"start": t, "frames": 0, "kept": 0, "id": person_id}
                if turn is not None:
                    turn["frames"] += 1
                    turn["kept"] += name in on
            elif turn is not None:
                turn["end"] = t
                self._closing.append({"name": name, **self._open.pop(name)})
        for turn in [c for c in self._closing if t >= c["end"] + SAME_AFTER_S]:
            self._closing.remove(turn)
            truth = next(x for x in truths if x["name"] == turn["name"])
            same = aims_at(aim, truth, truths) and person_id == turn["id"]
            self._record(turn, same)
        self._on = on

    def pause(self) -> None:
        """Following stopped: a turn going on is measured up to here, not followed after."""
        for name, turn in list(self._open.items()):
            self._closing.append({"name": name, **turn, "end": self._t})
        self._open.clear()
        for turn in self._closing:
            self._record(turn, False)
        self._closing, self._on = [], set()

    def summary(self) -> dict:
        self.pause()
        return {"poster_frames": self.poster_frames, "turns": self.turns}

    def _record(self, turn: dict, same: bool) -> None:
        turned = turn["end"] - turn["start"]
        kept = turned * turn["kept"] / turn["frames"] if turn["frames"] else 0.0
        self.turns.append(
            {
                "person": turn["name"],
                "at_s": round(turn["start"], 2),
                "turned_s": round(turned, 2),
                "kept_s": round(kept, 2),
                "same_person_after": same,
            }
        )
