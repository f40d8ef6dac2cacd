"""What the video and the dashboard draw at "what is this" and "find the banana": the
object's outline where the object truly is in the colour image, with the label Eva says."""

from __future__ import annotations

import math
import re

import cv2
import numpy as np

from app.config import Config, set_value
from app.devices import build, session_language
from app.schedule import CommandSchedule
from app.session import SimulatedSession
from app.status import StatusBoard
from speech.command_file import TimedCommand


class KeepingBoard(StatusBoard):
    """A status board that keeps every frame's sighting with the head's pose."""

    def __init__(self):
        super().__init__()
        self.sightings = []

    def frame(self, frame, state, head=None, sighting=None):
        super().frame(frame, state, head, sighting)
        if sighting is not None:
            self.sightings.append((head, sighting))


def _session(tmp_path, data_dir_with_models, script):
    config = Config()
    set_value(config, "speaker.kind", "transcript")
    built = build(config, simulated=True, data=data_dir_with_models)
    board = KeepingBoard()
    schedule = CommandSchedule([TimedCommand(t, text, i + 1) for i, (t, text) in enumerate(script)])
    session = SimulatedSession(
        built.robot, built.world, session_language(config), schedule, status=board
    )
    session.run()
    return built.robot, board


def _true_pixel(robot, label, head):
    """Where the object's middle appears in the colour image for the head's pose."""
    scene = robot.depth.scene
    obj = next(o for o in scene.objects if o.label == label)
    middle = obj.surface.mean(axis=0)
    x, y, z = obj.x + middle[0], obj.y + middle[1], -scene.table_below_m + middle[2]
    azimuth = math.degrees(math.atan2(y, x))
    elevation = math.degrees(math.atan2(z, math.hypot(x, y)))
    return robot.geometry.pixel_of(azimuth - head.pan, elevation - head.tilt)


def test_what_is_this_outlines_the_object_where_it_is_and_labels_it_as_said(
    tmp_path, data_dir_with_models
):
    script = [(0.5, "look down"), (2.0, "what is this"), (5.0, "goodbye")]
    robot, board = _session(tmp_path, data_dir_with_models, script)
    said = next(line for line in robot.speaker.transcript if line.startswith("This is a"))
    label, percent = re.match(r"This is a (\w+), I am (\d+) % sure", said).groups()
    finals = [(head, s) for head, s in board.sightings if s.final]
    assert finals and all(s.label == f"{label} {percent} %" for _, s in finals)
    head, sighting = finals[0]
    u, v = _true_pixel(robot, label, head)
    outline = sighting.outline.astype(np.float32).reshape(-1, 1, 2)
    assert cv2.pointPolygonTest(outline, (float(u), float(v)), False) >= 0
    width = np.ptp(sighting.outline[:, 0])
    assert 10 < width < 200  # an object's outline, not the table's


def test_find_shows_each_look_of_the_scan_then_the_object_found(tmp_path, data_dir_with_models):
    script = [(0.5, "find the banana"), (25.0, "goodbye")]
    robot, board = _session(tmp_path, data_dir_with_models, script)
    assert "Here is the banana." in robot.speaker.transcript
    looks = [(head, s) for head, s in board.sightings if not s.final]
    assert len({round(head.pan) for head, _ in looks}) >= 2  # looks from several poses
    finals = [(head, s) for head, s in board.sightings if s.final]
    assert finals and all(s.label.startswith("banana ") for _, s in finals)
    head, sighting = finals[-1]  # the head has turned to the banana by now
    u, v = _true_pixel(robot, "banana", head)
    outline = sighting.outline.astype(np.float32).reshape(-1, 1, 2)
    assert cv2.pointPolygonTest(outline, (float(u), float(v)), True) > -15


def test_the_page_names_the_object_looked_at_and_whether_it_is_the_answer():
    from app.dashboard import page_json
    from app.overlay import Sighting
    from hardware.protocols import Frame

    board = StatusBoard()
    image = np.zeros((48, 64, 3), np.uint8)
    outline = np.array([(10, 10), (30, 10), (30, 30)], float)
    board.frame(
        Frame(0.0, image, 1), "classify_object", sighting=Sighting(outline, "bowl 40 %", False)
    )
    assert page_json(board.snapshot())["seen"] == {"label": "bowl 40 %", "final": False}
    board.frame(
        Frame(0.1, image, 2), "classify_object", sighting=Sighting(outline, "mug 94 %", True)
    )
    assert page_json(board.snapshot())["seen"] == {"label": "mug 94 %", "final": True}
    board.frame(Frame(0.2, image, 3), "main")
    assert page_json(board.snapshot())["seen"] is None
