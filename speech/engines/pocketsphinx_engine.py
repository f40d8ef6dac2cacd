"""PocketSphinx with the command grammar and a word-loop competitor that rejects non-commands.

A grammar of only the commands always finds some command in any sound (the baseline turned
85 % of non-commands into one). So the JSGF grammar offers a second path beside the
commands: any sequence of words from the grammar's vocabulary and `GARBAGE_WORDS`, each
spelt "garbage_<word>". A lone "apple" or "find" fits that loop and no command, and comes
out as garbage words, which `decode` reports as "" (nothing heard). The loop's weight
decides how much better it must fit; the defaults are a first guess, measured by
benchmarks/bench_speech.py (see its figures: rejection is not yet good enough).
"""

from __future__ import annotations

import functools
import logging
import os
from collections.abc import Iterable

import numpy as np

from speech.commands import COMMON_NAMES, CommandLanguage
from speech.engines.base import EngineError
from speech.grammar import normalise
from speech.utterance import Utterance

log = logging.getLogger(__name__)

# Words the garbage loop may use besides the grammar's own: frequent English words, digits and
# the words of the thesis's vocabulary test (table 7.2). Speech made of them, or near them,
# is then heard as what it is rather than as the nearest command.
GARBAGE_WORDS = tuple(
    """a about after all am an and any at back bad be bed big bird but by can cat come could
    day did do dog down eight eleven five for four from front get give go going got had
    happy has have he her here him his home house i if in into is it just know left let like
    little lot make man many marvin may me more much my nine no not now of off oh ok on one
    or other our out over people right said say see seven she sheila should six so some
    take ten than that the their them then there these they thing think this three time to
    too tree turn two under up us very want was way we what when where which who why will
    with work would wow yeah yes you your zero""".split()
)
_GARBAGE = "garbage_"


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


class PocketsphinxRecognizer:
    """The en-us PocketSphinx model restricted to `language` plus a rejecting phone loop.

    `garbage_weight` is the JSGF weight of the garbage-loop path against 1 for the
    commands (0 leaves the loop out: the grammar alone always finds some command).
    `word_penalty` is pocketsphinx's wip, paid per word; a small one favours the short
    command path, but also makes the search lose the grammar's end on some files
    (pocketsphinx logs "Final result does not match the grammar"). `beam` is narrower than
    pocketsphinx's 1e-48 because the loop multiplies the search. `dither` adds a little
    noise, which helps on the exact-zero silence of synthesized speech.
    """

    name = "pocketsphinx"

    def __init__(
        self,
        language: CommandLanguage | None = None,
        garbage_weight: float = 1e-20,
        word_penalty: float = 1e-3,
        dither: bool = True,
        new_names: Iterable[str] = COMMON_NAMES,
        extra_garbage: Iterable[str] = GARBAGE_WORDS,
        beam: float = 1e-35,
    ) -> None:
        self.language = language
        self.garbage_weight = garbage_weight
        self.word_penalty = word_penalty
        self.dither = dither
        self.new_names = tuple(new_names)
        self.extra_garbage = tuple(extra_garbage)
        self.beam = beam
        self._decoder = None
        self._searches = 0
        self._dict: dict[str, tuple[str, ...]] = {}
        self._garbage: list[str] = []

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
        self._dict = _cmudict(os.path.join(folder, "cmudict-en-us.dict"))
        # No dictionary file: loading all 130k words into the decoder is slow, so set_language
        # adds only the words its grammar and garbage loop use.
        self._decoder = Decoder(
            hmm=os.path.join(folder, "en-us"),
            dict=None,
            lm=None,
            dither=self.dither,
            wip=self.word_penalty,
            beam=self.beam,
            wbeam=self.beam * 1e10,
            pbeam=self.beam,
            loglevel="ERROR",
        )
        language, self.language = self.language, None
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
        garbage = sorted((words | set(self.extra_garbage)) & self._dict.keys())
        entries = [(w, w) for w in sorted(words)] + [(_GARBAGE + w, w) for w in garbage]
        new = [
            (spelling, w) for spelling, w in entries if self._decoder.lookup_word(spelling) is None
        ]
        for i, (spelling, word) in enumerate(new):
            for variant, phones in enumerate(self._dict[word]):
                label = spelling if variant == 0 else f"{spelling}({variant + 1})"
                # Rebuilding the search once, after the last word, keeps this fast.
                self._decoder.add_word(label, phones, i == len(new) - 1 and variant == 0)
        self._garbage = garbage
        self._searches += 1
        name = f"eva{self._searches}"
        self._decoder.add_jsgf_string(name, self.jsgf(grammar_language).encode("utf-8"))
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

    def jsgf(self, language: CommandLanguage) -> str:
        """The grammar searched: the language's commands, or else a loop of any phones."""
        # The command rules stay, but only <utterance> may be public: it is the one searched.
        rules = language.to_jsgf().replace("public <", "<")
        if self.garbage_weight <= 0:
            return rules.replace("<command> =", "public <command> =", 1)
        loop = " | ".join(_GARBAGE + w for w in self._garbage)
        return (
            rules
            + f"public <utterance> = /1/ <command> | /{self.garbage_weight:g}/ <garbage>;\n"
            + "<garbage> = <garbage_word>+;\n"
            + f"<garbage_word> = {loop};\n"
        )

    def decode(self, chunks: Iterable[np.ndarray]) -> Utterance:
        if self._decoder is None:
            self.open()
        decoder = self._decoder
        decoder.start_utt()
        for chunk in chunks:
            decoder.process_raw(np.asarray(chunk, np.int16).tobytes(), False, False)
        decoder.end_utt()
        hypothesis = decoder.hyp()
        text = hypothesis.hypstr if hypothesis is not None else ""
        if not text or _GARBAGE in text:
            # The garbage loop won: what was said is no command.
            return Utterance("", confidence=0.0)
        words = " ".join(normalise(text))
        return Utterance(words, confidence=1.0, alternatives=((words, 1.0),))

    def close(self) -> None:
        self._decoder = None
