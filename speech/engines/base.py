"""What every recogniser offers, and how its Utterance becomes an Intent (or a rejection)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np

from speech.commands import CommandLanguage
from speech.utterance import Intent, Utterance

MAX_ALTERNATIVES = 4  # the thesis's recogniser showed its best 4


class EngineError(RuntimeError):
    """A recogniser that cannot run: the message says which, why, and what to do about it."""


class Recognizer(Protocol):
    """A speech recogniser restricted to a command language's phrases.

    `decode` takes one utterance's audio (16 kHz mono int16 chunks, fed as they arrive) and
    returns what was heard; text "" means nothing of the grammar was said.
    """

    name: str

    def open(self) -> None: ...

    def set_language(self, language: CommandLanguage) -> None: ...

    def decode(self, chunks: Iterable[np.ndarray]) -> Utterance: ...

    def close(self) -> None: ...


def understand(
    utterance: Utterance, language: CommandLanguage, threshold: float = 0.0
) -> Intent | None:
    """The intent of the best hypothesis, or None if it is no command or not sure enough.

    Nothing is executed on a guess: below `threshold` the answer is None, never the
    runner-up alternative.
    """
    if utterance.confidence < threshold:
        return None
    intent = language.parse(utterance.text)
    if intent is None:
        return None
    return Intent(intent.name, intent.slots, confidence=utterance.confidence, text=utterance.text)
