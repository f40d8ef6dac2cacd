"""Spoken commands as a session's schedule: a thread listens (microphone or WAV files),
recognises each utterance and hands its words to the chart when they were heard; or a
script is said aloud by espeak-ng into the recogniser at its times (`SpokenScript`).

Words the recogniser was not sure of, or that are no command, are handed on as "", so the
chart asks again instead of acting on a guess; a sound with no words of the grammar at all
(the recogniser's "": a knock, a burst of noise) is not handed on, so it gets no answer.
Either schedule takes `listen_for(language)` from the session whenever the words allowed
change (the chart's state, a new name).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from app.schedule import CommandSchedule, LiveCommands
from hardware.speaker import synthesize
from speech.audio import SAMPLE_RATE, Endpointer, chunks, read_wav, resample, to_int16
from speech.command_file import TimedCommand
from speech.commands import CommandLanguage
from speech.engines import listen
from speech.engines.base import EngineError, Recognizer, understand
from speech.utterance import Utterance

log = logging.getLogger(__name__)

# Silence between WAV files, so the endpointer closes one utterance before the next.
GAP_S = 1.0


def wav_stream(paths: Iterable[str]) -> Iterator[np.ndarray]:
    """The files' audio one after another with silence between, as a microphone would."""
    silence = np.zeros(int(GAP_S * SAMPLE_RATE), dtype=np.int16)
    for path in paths:
        yield from chunks(read_wav(path))
        yield from chunks(silence)


class Grammar:
    """The recogniser's language, replaced between utterances when the session says so.

    `listen_for` may come from any thread; `apply` runs in the one that decodes.
    """

    def __init__(self, recognizer: Recognizer, language: CommandLanguage, wake_word: bool):
        self.recognizer = recognizer
        self.wake_word = wake_word
        self.language = language.waking() if wake_word else language
        self._next: CommandLanguage | None = None
        self._lock = threading.Lock()

    def listen_for(self, language: CommandLanguage) -> None:
        """From the next utterance on, recognise `language` (the words allowed now)."""
        with self._lock:
            self._next = language.waking() if self.wake_word else language

    def apply(self) -> None:
        with self._lock:
            language, self._next = self._next, None
        if language is None:
            return
        try:
            self.recognizer.set_language(language)
        except (EngineError, ValueError) as err:  # keep listening with the grammar it had
            log.error("the new grammar was refused (%s); listening as before", err)
            return
        self.language = language


class HeardCommands(LiveCommands):
    """Due as soon as they are heard; exhausted when the audio ends."""

    def __init__(
        self,
        recognizer: Recognizer,
        stream: Iterable[np.ndarray],
        language: CommandLanguage,
        threshold: float = 0.0,
        muted: Callable[[], bool] | None = None,
        wake_word: bool = False,
    ):
        """`wake_word`: only utterances that begin with "Eva" are commands."""
        super().__init__("listening")
        self.grammar = Grammar(recognizer, language, wake_word)
        self.listen_for = self.grammar.listen_for
        self.threshold = threshold
        self.heard: list[dict] = []  # every utterance, for the report
        self._stream = stream
        self._endpointer = Endpointer(muted=muted)
        self.start()

    def produce(self) -> None:
        grammar = self.grammar
        for utterance in listen(
            grammar.recognizer, self._stream, self._endpointer, 0.0, grammar.apply
        ):
            intent = understand(utterance, grammar.language, self.threshold)
            self.heard.append(
                {
                    "heard": utterance.text,
                    "confidence": round(utterance.confidence, 3),
                    "command": intent is not None,
                }
            )
            log.info("heard %r (%.2f) -> %s", utterance.text, utterance.confidence, intent)
            if utterance.text:  # "": no words of the grammar at all (a cough, a door): no answer
                self.put(TimedCommand(None, utterance.text if intent is not None else "", 0))


class SpokenScript:
    """A script said aloud: each line is spoken by espeak-ng at its time and reaches the chart
    as the recogniser heard it, so a scripted (lockstep, repeatable) session exercises the
    real speech path: synthesis, endpointing, the grammar of the moment, rejection."""

    # Silence around each line, as between two sentences of a person.
    LEAD_S, TAIL_S = 0.3, 0.8
    # Words per minute of each try: asked to say it again, a person says it more slowly.
    RATES = (160, 130)

    def __init__(
        self,
        script: CommandSchedule,
        recognizer: Recognizer,
        language: CommandLanguage,
        threshold: float = 0.0,
        voice: str = "en",
        wake_word: bool = False,
    ):
        self.script = script
        self.grammar = Grammar(recognizer, language, wake_word)
        self.listen_for = self.grammar.listen_for
        self.threshold = threshold
        self.voice = voice
        self.heard: list[dict] = []  # said -> heard, for the report

    @property
    def last_t(self) -> float:
        return self.script.last_t

    @property
    def exhausted(self) -> bool:
        return self.script.exhausted

    def due(self, now: float) -> Iterator[tuple[float, TimedCommand]]:
        """Each due line as heard; a line not understood is said again, once, more slowly
        (after Eva's "please say that again", which the empty command makes her say)."""
        for t, command in self.script.due(now):
            for attempt, rate in enumerate(self.RATES):
                utterance = self.hear(command.text, rate)
                intent = understand(utterance, self.grammar.language, self.threshold)
                text = utterance.text if intent is not None else ""
                self.heard.append(
                    {
                        "said": command.text,
                        "heard": text,
                        "confidence": round(utterance.confidence, 3),
                        "attempt": attempt + 1,
                    }
                )
                yield t, TimedCommand(command.t, text, command.line)
                if text:
                    break

    def hear(self, text: str, rate: int = RATES[0]) -> Utterance:
        """What the recogniser makes of `text` said by espeak-ng (all its utterances joined)."""
        samples, rate = synthesize(text, self.voice, rate)
        speech = to_int16(resample(samples / 32768.0, rate, SAMPLE_RATE))
        lead, tail = (np.zeros(int(s * SAMPLE_RATE), np.int16) for s in (self.LEAD_S, self.TAIL_S))
        stream = chunks(np.concatenate([lead, speech, tail]))
        heard = list(listen(self.grammar.recognizer, stream, Endpointer(), 0.0, self.grammar.apply))
        words = " ".join(u.text for u in heard if u.text)
        confidence = min((u.confidence for u in heard if u.text), default=0.0)
        return Utterance(words, confidence)
