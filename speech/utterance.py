"""What a recogniser heard (Utterance) and what it meant (Intent)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Utterance:
    """One recognised utterance, from any recogniser (typed text, vosk, pocketsphinx).

    `alternatives` are other hypotheses as (text, confidence), best first;
    `start` and `end` are seconds of the session clock, None when unknown.
    """

    text: str
    confidence: float = 1.0
    alternatives: tuple[tuple[str, float], ...] = ()
    start: float | None = None
    end: float | None = None


@dataclass(frozen=True)
class Intent:
    """A command: its name and the slot values it was given, in canonical spelling.

    `text` records what was said; it is provenance, so it takes no part in equality.
    """

    name: str
    slots: dict[str, str] = field(default_factory=dict)
    confidence: float = 1.0
    text: str = field(default="", compare=False)
