"""Spoken commands as a session's schedule: a thread listens (microphone or WAV files),
recognises each utterance and hands its words to the chart when they were heard.

Words the recogniser was not sure of are handed on as "" (no command), so the chart
asks again instead of acting on a guess.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from app.schedule import LiveCommands
from speech.audio import Endpointer, chunks, read_wav
from speech.command_file import TimedCommand
from speech.commands import CommandLanguage
from speech.engines import listen
from speech.engines.base import Recognizer, understand

log = logging.getLogger(__name__)

# Silence between WAV files, so the endpointer closes one utterance before the next.
GAP_S = 1.0
SAMPLE_RATE = 16000


def wav_stream(paths: Iterable[str]) -> Iterator[np.ndarray]:
    """The files' audio one after another with silence between, as a microphone would."""
    silence = np.zeros(int(GAP_S * SAMPLE_RATE), dtype=np.int16)
    for path in paths:
        yield from chunks(read_wav(path))
        yield from chunks(silence)


class HeardCommands(LiveCommands):
    """Due as soon as they are heard; exhausted when the audio ends."""

    def __init__(
        self,
        recognizer: Recognizer,
        stream: Iterable[np.ndarray],
        language: CommandLanguage,
        threshold: float = 0.0,
        muted: Callable[[], bool] | None = None,
    ):
        super().__init__("listening")
        self.recognizer = recognizer
        self.language = language
        self.threshold = threshold
        self.heard: list = []  # every utterance, for the report
        self._stream = stream
        self._endpointer = Endpointer(muted=muted)
        self.start()

    def produce(self) -> None:
        for utterance in listen(self.recognizer, self._stream, self._endpointer):
            self.heard.append(utterance)
            intent = understand(utterance, self.language, self.threshold)
            log.info("heard %r (%.2f) -> %s", utterance.text, utterance.confidence, intent)
            self.put(TimedCommand(None, utterance.text if intent is not None else "", 0))
