"""PocketSphinx with the command grammar, scored against a free phone loop for its confidence.

A grammar of only the commands always finds some command in any sound (the baseline turned
85 % of non-commands into one). So every utterance is decoded twice, side by side as the
audio arrives: once by the JSGF grammar of the commands, once by pocketsphinx's allphone
search (any phone sequence, weighted by the wheel's phone language model). Speech that is
a command fits the grammar nearly as well as the free phones; anything else fits it much
worse. The log-likelihood ratio per frame of speech,

    llr = (log P(audio | best command) - log P(audio | best phones)) / speech frames,

is the first evidence. It alone left one-word commands ("stop", "hello") unsure: a short
word fits the grammar little better than the free phones. The second evidence is whether the
free phones spell what the grammar heard: `mismatch` is the edit distance between the
hypothesis' dictionary phones and the phone loop's phones, over the longer of the two (0:
the same phones, 1: nothing alike). "stop" spoken comes out of the phone loop as S T AA P,
"up" taken for "halt" does not. Both go into one logistic curve,

    confidence = sigmoid((llr - PHONE_MISMATCH_COST * mismatch - LLR_CENTER) / LLR_SCALE),

chosen on the tuning set (its own espeak-ng set, never the shared ones); `bench_speech.py
--tune` chooses it again and prints how accuracy and false commands trade along the curve.
`CONFIDENCE_THRESHOLD` (0.5) is where the curve crosses LLR_CENTER. Below `REJECT_BELOW` the
utterance is reported as "" (nothing of the grammar was said); between the two the app asks
again.

Words of the commands said alone ("look", "find", "start", "left") are what the phone loop
separates worst: they fit a command that begins with them nearly as well as free phones do.
So the grammar has them as a path of their own (`<garbage>`, weighted `GARBAGE_WEIGHT`
against the commands); the engine reports such a word as heard, and it is no command.

The wheel's acoustic model knows human voices only; `adaptation="espeak"` swaps in Gaussian
means MAP-adapted to espeak-ng speech (benchmarks/speech_adapt.py, on voices of its own), so
Eva understands the synthetic voice her demo speaks with.
"""

from __future__ import annotations

import functools
import logging
import math
import os
from collections.abc import Iterable, Sequence

import numpy as np

from speech.commands import COMMON_NAMES, CommandLanguage
from speech.engines.base import EngineError
from speech.grammar import normalise
from speech.utterance import Utterance

log = logging.getLogger(__name__)

# Acoustic adaptations by name: the model's means file as benchmarks/speech_adapt.py made it.
ADAPTATIONS = {"espeak": os.path.join(os.path.dirname(__file__), "espeak_means")}

# The confidence curve, in pocketsphinx's log units (base 1.0001, scaled as its scores are)
# per 10 ms frame of speech. Mismatch cost and centre are the pair that kept the most commands
# of the tuning set (benchmarks/speech_devset.py, `bench_speech.py --tune`) at <= 2 % false
# commands: 0.891 right at 1.6 % false; the scale is a logistic fit of "right" along it.
LLR_CENTER = -40.0
LLR_SCALE = 24.2
PHONE_MISMATCH_COST = 50.0  # llr units per unit of phone mismatch
CONFIDENCE_THRESHOLD = 0.5  # at or above: act on the command
# Prior of a lone word of the grammar against a whole command; 0.1, 0.3 and 1 kept 0.89-0.90
# of the tuning set's commands at 1.6 % false.
GARBAGE_WEIGHT = 0.1
# Below: nothing of the grammar was said (a beep, a knock): "" and no answer, rather than
# "please say that again". On the tuning set 15 of 192 non-commands fall below it and none
# of the commands heard right.
REJECT_BELOW = 0.05

_FILLERS = {"<sil>", "<s>", "</s>", "(NULL)", "[NOISE]", "SIL", "+NSN+", "+SPN+"}


def model_dir() -> str:
    """The en-us model that ships inside the pocketsphinx wheel."""
    try:
        from pocketsphinx import get_model_path
    except ImportError:
        raise EngineError("pocketsphinx is not installed (pip install pocketsphinx)") from None
    return os.path.join(get_model_path(), "en-us")


@functools.cache
def _cmudict(path: str) -> dict[str, tuple[str, ...]]:
    """word -> its pronunciations (phone strings) from the wheel's CMU dictionary."""
    pronunciations: dict[str, list[str]] = {}
    with open(path, encoding="utf-8") as file:
        for line in file:
            word, *phones = line.split()
            pronunciations.setdefault(word.split("(")[0], []).append(" ".join(phones))
    return {word: tuple(p) for word, p in pronunciations.items()}


def confidence(
    llr: float,
    mismatch: float = 0.0,
    center: float = LLR_CENTER,
    scale: float = LLR_SCALE,
    mismatch_cost: float = PHONE_MISMATCH_COST,
) -> float:
    """The llr per speech frame and the phone mismatch mapped to [0, 1] (a logistic curve)."""
    z = (llr - mismatch_cost * mismatch - center) / scale
    return 1.0 / (1.0 + math.exp(-max(-50.0, min(50.0, z))))


def edit_distance(a: Sequence[str], b: Sequence[str]) -> int:
    """Levenshtein distance: insertions, deletions and substitutions turning `a` into `b`."""
    row = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        diagonal, row[0] = row[0], i
        for j, y in enumerate(b, 1):
            diagonal, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, diagonal + (x != y))
    return row[-1]


def garbage_words(language: CommandLanguage) -> list[str]:
    """The language's words that are no command alone ("look", "find", "left", "anna").

    Said alone, such a word fits a command that begins with it ("look up") better than any
    other command. Open slots' placeholders are left out: the list of names a new person may
    have is no part of what Eva says or hears every day.
    """
    phrases = language.phrases()
    words = {w for phrase in phrases for w in phrase.split() if not w.startswith("<")}
    words |= set(language.around_words())
    # Only a one-word phrase can be a command alone; parse says whether it is (not without
    # the wake word, when one is required). Parsing every word made set_language 2x slower.
    alone = {p for p in phrases if " " not in p}
    return sorted(w for w in words if w not in alone or language.parse(w) is None)


class PocketsphinxRecognizer:
    """The en-us PocketSphinx model restricted to `language`, confidence from a phone loop.

    `adaptation` names adapted means of `ADAPTATIONS` (None: the model as shipped).
    `threshold` is the confidence the app should demand (`CONFIDENCE_THRESHOLD`; the
    evaluation uses it); below `reject_below` the text is "". `llr_center`, `llr_scale`
    and `mismatch_cost` shape the confidence curve (module docstring). `dither` adds a little
    noise, which the exact-zero silence of synthesized speech needs. pocketsphinx's
    bestpath (a lattice search after the grammar search) is off: on short commands it
    costs two thirds of the time and was no better on the tuning set.
    """

    name = "pocketsphinx"

    def __init__(
        self,
        language: CommandLanguage | None = None,
        adaptation: str | None = None,
        threshold: float = CONFIDENCE_THRESHOLD,
        reject_below: float = REJECT_BELOW,
        llr_center: float = LLR_CENTER,
        llr_scale: float = LLR_SCALE,
        dither: bool = True,
        new_names: Iterable[str] = COMMON_NAMES,
        mismatch_cost: float = PHONE_MISMATCH_COST,
        garbage_weight: float = GARBAGE_WEIGHT,
    ) -> None:
        self.language = language
        self.adaptation = adaptation
        self.threshold = threshold
        self.reject_below = reject_below
        self.llr_center = llr_center
        self.llr_scale = llr_scale
        self.dither = dither
        self.new_names = tuple(new_names)
        self.mismatch_cost = mismatch_cost
        self.garbage_weight = garbage_weight
        self._decoder = None
        self._phones = None
        self._searches = 0
        self._dict: dict[str, tuple[str, ...]] = {}

    def _config(self) -> dict:
        folder = model_dir()
        config = dict(
            hmm=os.path.join(folder, "en-us"), lm=None, dither=self.dither, bestpath=False
        )
        if self.adaptation is not None:
            if self.adaptation not in ADAPTATIONS:
                raise EngineError(
                    f"pocketsphinx: unknown adaptation {self.adaptation!r}; "
                    f"choose one of {', '.join(ADAPTATIONS)} or None"
                )
            path = ADAPTATIONS[self.adaptation]
            if not os.path.isfile(path):
                raise EngineError(
                    f"pocketsphinx: the {self.adaptation} adaptation {path!r} is missing; "
                    "make it with benchmarks/speech_adapt.py"
                )
            config["mean"] = path
        return config

    def open(self) -> None:
        if self._decoder is not None:
            return
        if self.language is None:
            raise EngineError("pocketsphinx: no command language set (call set_language first)")
        try:
            from pocketsphinx import Decoder
        except ImportError:
            raise EngineError("pocketsphinx is not installed (pip install pocketsphinx)") from None
        folder = model_dir()
        config = self._config()
        self._dict = _cmudict(os.path.join(folder, "cmudict-en-us.dict"))
        # No dictionary file: loading all 130k words into the decoder is slow, so set_language
        # adds only the words its grammar uses.
        self._decoder = Decoder(dict=None, loglevel="ERROR", **config)
        phones = Decoder(
            allphone=os.path.join(folder, "en-us-phone.lm.bin"), loglevel="ERROR", **config
        )
        language, self.language = self.language, None
        self._phones = phones
        self.set_language(language)

    def set_language(self, language: CommandLanguage) -> None:
        """Listen for `language`'s phrases from the next utterance on."""
        if self._decoder is None:
            self.language = language
            return
        grammar_language = self._speakable(language.for_recognition(self.new_names))
        words = {w for phrase in grammar_language.phrases() for w in phrase.split()}
        words |= set(language.around_words())
        missing = sorted(w for w in words if w not in self._dict)
        if missing:
            raise EngineError(
                f"pocketsphinx: the en-us dictionary has no words {', '.join(missing)}; "
                "this engine speaks English only"
            )
        new = [w for w in sorted(words) if self._decoder.lookup_word(w) is None]
        for i, word in enumerate(new):
            for variant, phones in enumerate(self._dict[word]):
                label = word if variant == 0 else f"{word}({variant + 1})"
                # Rebuilding the search once, after the last word, keeps this fast.
                self._decoder.add_word(label, phones, i == len(new) - 1 and variant == 0)
        self._searches += 1
        name = f"eva{self._searches}"
        garbage = [w for w in garbage_words(language) if self._decoder.lookup_word(w)]
        grammar = self.jsgf(grammar_language, garbage)
        self._decoder.add_jsgf_string(name, grammar.encode("utf-8"))
        self._decoder.activate_search(name)
        if self._searches > 1:
            self._decoder.remove_search(f"eva{self._searches - 1}")
        self.language = language

    def _speakable(self, language: CommandLanguage) -> CommandLanguage:
        """`language` without slot values the dictionary cannot pronounce (e.g. "José")."""
        for slot_name, slot in language.slots.items():
            keep = {
                " ".join(words): canonical
                for words, canonical in slot.values
                if all(w in self._dict for w in words)
            }
            if len(keep) < len(slot.values):
                dropped = [" ".join(w) for w, _ in slot.values if " ".join(w) not in keep]
                log.warning("pocketsphinx cannot say <%s> values %s", slot_name, dropped)
                language = language.with_slot_values(slot_name, keep)
        return language

    def jsgf(self, language: CommandLanguage, garbage: Iterable[str] = ()) -> str:
        """The grammar searched: the language's commands, or one `garbage` word alone."""
        rules = language.to_jsgf().replace("public <", "<")
        if not garbage or self.garbage_weight <= 0:
            return rules.replace("<command> =", "public <command> =", 1)
        return (
            f"{rules}<garbage> = {' | '.join(garbage)};\n"
            f"public <utterance> = /1/ <command> | /{self.garbage_weight:g}/ <garbage>;\n"
        )

    def decode(self, chunks: Iterable[np.ndarray]) -> Utterance:
        if self._decoder is None:
            self.open()
        searches = (self._decoder, self._phones)
        for decoder in searches:
            decoder.start_utt()
        for chunk in chunks:
            raw = np.asarray(chunk, np.int16).tobytes()
            for decoder in searches:
                decoder.process_raw(raw, False, False)
        for decoder in searches:
            decoder.end_utt()
        llr, text = self.evidence()
        if llr is None:
            return Utterance("", confidence=0.0)
        sure = confidence(llr, self.mismatch(), self.llr_center, self.llr_scale, self.mismatch_cost)
        if sure < self.reject_below:
            return Utterance("", confidence=sure)
        return Utterance(text, confidence=sure, alternatives=((text, sure),))

    def evidence(self) -> tuple[float | None, str]:
        """(llr per speech frame, command words) of the last utterance; None: no command."""
        best = self._decoder.hyp()
        phones = self._phones.hyp()
        if best is None or not best.hypstr or phones is None:
            return None, ""
        segments = list(self._decoder.seg())
        speech = sum(s.end_frame - s.start_frame + 1 for s in segments if s.word not in _FILLERS)
        if speech <= 0:
            return None, ""
        # hyp().best_score comes as logmath.exp(score); logmath.log gives the score back.
        logmath = self._decoder.get_logmath()
        llr = (logmath.log(best.best_score) - logmath.log(phones.best_score)) / speech
        return llr, " ".join(normalise(best.hypstr))

    def mismatch(self) -> float | None:
        """How unlike the free phones are the last hypothesis' phones: 0 alike ... 1; None: none."""
        if self._decoder.hyp() is None or self._phones.hyp() is None:
            return None
        said = [
            phone
            for segment in self._decoder.seg()
            if segment.word not in _FILLERS
            for phone in self._decoder.lookup_word(segment.word).split()
        ]
        heard = [s.word for s in self._phones.seg() if s.word not in _FILLERS]
        if not said:
            return None
        return edit_distance(said, heard) / max(len(said), len(heard))

    def close(self) -> None:
        self._decoder = None
        self._phones = None
