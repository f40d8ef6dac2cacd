"""Spoken commands as a session's schedule: a thread listens (microphone or WAV files),
recognises each utterance and hands its words to the chart when they were heard.

Words the recogniser was not sure of are handed on as "" (no command), so the chart
asks again instead of acting on a guess.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable, Iterable, Iterator

import numpy as np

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


class HeardCommands:
    """Due as soon as they are heard; exhausted when the audio ends."""

    def __init__(
        self,
        recognizer: Recognizer,
        stream: Iterable[np.ndarray],
        language: CommandLanguage,
        threshold: float = 0.0,
        muted: Callable[[], bool] | None = None,
    ):
        self.recognizer = recognizer
        self.language = language
        self.threshold = threshold
        self.heard: list = []  # every utterance, for the report
        self.last_t = 0.0
        self._queue: queue.Queue[TimedCommand | None] = queue.Queue()
        self._done = False
        endpointer = Endpointer(muted=muted)
        self._thread = threading.Thread(
            target=self._listen, args=(stream, endpointer), name="listening", daemon=True
        )
        self._thread.start()

    def _listen(self, stream: Iterable[np.ndarray], endpointer: Endpointer) -> None:
        try:
            for utterance in listen(self.recognizer, stream, endpointer):
                self.heard.append(utterance)
                intent = understand(utterance, self.language, self.threshold)
                text = utterance.text if intent is not None else ""
                log.info("heard %r (%.2f) -> %s", utterance.text, utterance.confidence, intent)
                self._queue.put(TimedCommand(None, text, 0))
        except Exception as err:  # a device or engine that fails ends listening, not Eva
            log.error("listening stopped: %s", err)
        finally:
            self._queue.put(None)

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        while not self._done:
            try:
                command = self._queue.get_nowait()
            except queue.Empty:
                return
            if command is None:
                self._done = True
                return
            self.last_t = now
            yield now, command

    @property
    def exhausted(self) -> bool:
        return self._done
