"""From a decoder's N-best transcriptions to a command and how sure it is.

A neural recogniser writes free text ("Stop!", "Lock up.", "Find the mug. Find the mug."),
not grammar phrases. `Interpreter` reads each hypothesis as the command language allows
now: the words as written; a whole repeated phrase once; else the allowed phrase it nearly
spells (letters compared without spaces, so "lock up" and "lockup" are "look up" and
"class if I object" is "classify object"). The N-best scores become a posterior over what
was meant (`posterior`): a command is only as sure as the share of the decoder's
probability that says it, so "Bye." for a spoken "five" is sure only when "Five." is not
close behind.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from speech.commands import CommandLanguage
from speech.grammar import normalise
from speech.utterance import Intent

# Letters that may differ between a hypothesis and the phrase it is taken for, as a share
# of the longer one (chosen on data of our own with `bench_speech.py --tune-whisper`).
SNAP_DISTANCE = 0.25


@dataclass(frozen=True)
class Hypothesis:
    """One decoded text and its total log-probability (natural log)."""

    text: str
    logprob: float


@dataclass(frozen=True)
class Reading:
    """What one hypothesis means: its words as a command phrase (or as heard), the intent."""

    text: str
    intent: Intent | None

    @property
    def key(self) -> tuple | None:
        """Equal for the same command whatever the spelling of its slots; None: no command."""
        if self.intent is None:
            return None
        slots = tuple(sorted((k, v.casefold()) for k, v in self.intent.slots.items()))
        return (self.intent.name, slots)


def without_repeats(words: Sequence[str]) -> tuple[str, ...]:
    """`words` once if they are one phrase said over and over ("stop stop stop": "stop")."""
    for n in range(1, len(words) // 2 + 1):
        if len(words) % n == 0 and tuple(words[:n]) * (len(words) // n) == tuple(words):
            return tuple(words[:n])
    return tuple(words)


def _letters(words: Iterable[str]) -> str:
    return "".join(c for word in words for c in word if c.isalpha())


class Interpreter:
    """Reads hypotheses as commands of one language (see the module docstring)."""

    def __init__(self, language: CommandLanguage, snap_distance: float = SNAP_DISTANCE):
        self.language = language
        self.snap_distance = snap_distance
        self._around = set(language.around_words())
        # Closed phrases only: an open slot (a new person's name) takes any words already.
        phrases = [p for p in language.phrases() if "<" not in p]
        self._phrases = phrases
        self._spelled = [_letters(p.split()) for p in phrases]
        self.vocabulary = {w for p in language.phrases() for w in p.split()} | self._around

    def read(self, text: str) -> Reading:
        words = without_repeats(normalise(text))
        said = " ".join(words)
        intent = self.language.parse(said) if words else None
        if intent is not None or not words:
            return Reading(said, intent)
        snapped = self.snap(words)
        if snapped is not None:
            intent = self.language.parse(snapped)
            if intent is not None:
                return Reading(snapped, intent)
        return Reading(said, None)

    def snap(self, words: Sequence[str]) -> str | None:
        """The allowed phrase `words` nearly spell (around words kept as said), or None."""
        from rapidfuzz import process
        from rapidfuzz.distance import Levenshtein

        lead = 0
        while lead < len(words) and words[lead] in self._around:
            lead += 1
        trail = len(words)
        while trail > lead and words[trail - 1] in self._around:
            trail -= 1
        core = _letters(words[lead:trail])
        if not core or not self._spelled:
            return None
        found = process.extractOne(
            core,
            self._spelled,
            scorer=Levenshtein.normalized_distance,
            score_cutoff=self.snap_distance,
        )
        if found is None:
            return None
        return " ".join([*words[:lead], self._phrases[found[2]], *words[trail:]])

    def hears_grammar(self, text: str) -> bool:
        """Whether `text` holds any word of the commands (else it is no speech for Eva)."""
        return bool(set(normalise(text)) & self.vocabulary)


def posterior(readings: Sequence[Reading], logprobs: Sequence[float]) -> dict:
    """Share of the N-best's probability per meaning (Reading.key; None: no command)."""
    if not readings:
        return {None: 1.0}
    top = max(logprobs)
    weights = [math.exp(lp - top) for lp in logprobs]
    total = sum(weights)
    shares: dict = {}
    for reading, weight in zip(readings, weights, strict=True):
        shares[reading.key] = shares.get(reading.key, 0.0) + weight / total
    return shares
