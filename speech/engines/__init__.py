"""Speech recognisers behind one protocol, chosen by name, and the loop that listens with one.

`make_recognizer("auto", language)` picks vosk when a vosk model is configured or in
$VOSK_MODEL_PATH; else Whisper (the bundled tiny.en for English, a configured multilingual
model for other languages); else, where Whisper cannot load, pocketsphinx, saying why. It
logs which one runs. `listen` cuts a stream of audio chunks into utterances (see
`speech.audio.Endpointer`) and decodes each.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from speech.audio import Endpointer, chunks
from speech.commands import CommandLanguage
from speech.engines.base import MAX_ALTERNATIVES, EngineError, Recognizer, understand
from speech.utterance import Utterance

log = logging.getLogger(__name__)

ENGINES = ("auto", "whisper", "vosk", "pocketsphinx")


def make_recognizer(
    kind: str,
    language: CommandLanguage,
    vosk_model: str | os.PathLike[str] | None = None,
    adaptation: str = "none",
    whisper_model: str | os.PathLike[str] | None = None,
    code: str = "en",
) -> Recognizer:
    """The recogniser for a config word, opened; raises EngineError saying why it cannot run.

    `adaptation` chooses pocketsphinx's acoustic model: "none" as shipped (human voices) or
    one of its adaptations ("espeak", for synthesized speech). `code` is the language
    spoken ("en", "de"), which Whisper needs to know.
    """
    from speech.engines.pocketsphinx_engine import PocketsphinxRecognizer
    from speech.engines.vosk_engine import VoskRecognizer, vosk_model_path
    from speech.engines.whisper_engine import WhisperRecognizer

    if kind not in ENGINES:
        raise ValueError(f"unknown speech engine {kind!r}; choose one of {', '.join(ENGINES)}")
    if kind == "auto":
        path = vosk_model_path(vosk_model)
        if path is not None and path.is_dir():
            log.info("speech engine: vosk (%s)", path)
            kind = "vosk"
        else:
            whisper = WhisperRecognizer(language, whisper_model, code)
            try:
                whisper.open()
            except EngineError as err:
                log.warning("speech engine: pocketsphinx, since Whisper cannot run: %s", err)
                kind = "pocketsphinx"
            else:
                log.info("speech engine: whisper")
                return whisper
    if kind == "whisper":
        recognizer: Recognizer = WhisperRecognizer(language, whisper_model, code)
    elif kind == "vosk":
        recognizer = VoskRecognizer(vosk_model, language)
    else:
        recognizer = PocketsphinxRecognizer(
            language, adaptation=None if adaptation == "none" else adaptation
        )
    recognizer.open()
    return recognizer


def listen(
    recognizer: Recognizer,
    stream: Iterable[np.ndarray],
    endpointer: Endpointer | None = None,
    offset: float = 0.0,
    before_decode: Callable[[], None] | None = None,
) -> Iterator[Utterance]:
    """Every utterance in `stream`, with start and end in seconds from `offset`.

    `before_decode` runs before each utterance is decoded, in this thread: the moment a
    new grammar can be given to the recogniser.
    """
    for segment in (endpointer or Endpointer()).segments(stream):
        if before_decode is not None:
            before_decode()
        heard = recognizer.decode(chunks(segment.samples))
        yield Utterance(
            heard.text,
            heard.confidence,
            heard.alternatives,
            offset + segment.start,
            offset + segment.end,
        )


def timed_decode(recognizer: Recognizer, samples: np.ndarray) -> tuple[Utterance, float]:
    """(utterance, seconds from the last chunk fed to the result): the decoder's latency."""
    fed = [0.0]

    def feed() -> Iterator[np.ndarray]:
        for chunk in chunks(samples):
            fed[0] = time.perf_counter()
            yield chunk

    utterance = recognizer.decode(feed())
    return utterance, time.perf_counter() - fed[0]


__all__ = [
    "ENGINES",
    "MAX_ALTERNATIVES",
    "EngineError",
    "Recognizer",
    "listen",
    "make_recognizer",
    "timed_decode",
    "understand",
]
