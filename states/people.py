"""The people Eva knows, as the chart needs them: the face database, the recogniser
trained on it, and a namer for the faces the follow activity tracks."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import cv2
import numpy as np

from facedb import FaceDB, FaceDBError
from perception.geometry import Box
from perception.recognizer import NO_FACE, UNKNOWN, FaceRecognizer
from states.learn_person import Identifier, LearnSettings, train


@dataclass(frozen=True)
class FaceSettings:
    method: str = "lbph"
    learn: LearnSettings = LearnSettings()
    vote_decay: float = 0.8


class People:
    """The enrolled people; the recogniser is retrained when someone is added."""

    def __init__(self, db: FaceDB, settings: FaceSettings | None = None):
        self.db = db
        self.settings = settings or FaceSettings()
        self.recognizer: FaceRecognizer | None = None
        self._lock = threading.Lock()

    def load(self) -> None:
        """Train on everyone in the database (at start; nobody known is no error)."""
        self.recognizer = train(self.db, self.settings.method)

    def names(self) -> list[str]:
        return self.db.names()

    def knows(self, name: str) -> bool:
        return self.known_as(name) is not None

    def known_as(self, name: str) -> str | None:
        """The stored spelling of `name` ("anna" or "ＡＮＮＡ" -> "Anna"), None if nobody has it."""
        try:
            return self.db.find(name)
        except FaceDBError:  # no name at all ("R2D2"): nobody has it
            return None

    def refusal(self, name: str) -> FaceDBError | None:
        """Why `name` cannot be a new person's (no name, or like a known one's); None when
        it can, or when it is a known person's (learning them again is asked first)."""
        if self.knows(name):
            return None
        try:
            self.db.new_name(name)
        except FaceDBError as err:
            return err
        return None

    def learned(self, recognizer: FaceRecognizer | None) -> None:
        if recognizer is not None:
            with self._lock:
                self.recognizer = recognizer

    def namer(self):
        """`name_of(track_id, image, box)` for one follow run: votes per track, None until sure."""
        if self.recognizer is None:
            return None
        identifier = Identifier(self.recognizer, decay=self.settings.vote_decay)

        def name_of(track_id, image: np.ndarray, box: Box) -> str | None:
            gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
            name = identifier.observe(track_id, gray, box)
            return None if name in (UNKNOWN, NO_FACE) else name

        return name_of

    def close(self) -> None:
        self.db.close()
