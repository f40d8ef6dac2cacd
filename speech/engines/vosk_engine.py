"""vosk (Kaldi) restricted to the command phrases, with its best 4 alternatives and word times.

The model folder comes from the caller (config `speech.vosk_model`) or `VOSK_MODEL_PATH`.
vosk ends the process with `sys.exit` when it cannot find or fetch a model; that never
reaches the app: it becomes an `EngineError` that says what was missing.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from speech.audio import SAMPLE_RATE
from speech.commands import COMMON_NAMES, CommandLanguage
from speech.engines.base import MAX_ALTERNATIVES, EngineError
from speech.utterance import Utterance

log = logging.getLogger(__name__)

UNKNOWN = "[unk]"  # vosk's garbage word, in the models built with it


def vosk_model_path(configured: str | os.PathLike[str] | None = None) -> Path | None:
    """The model folder: `configured`, else $VOSK_MODEL_PATH, else None."""
    value = configured or os.environ.get("VOSK_MODEL_PATH")
    return Path(value).expanduser() if value else None


def load_model(path: str | os.PathLike[str]):
    """A vosk.Model from `path`, or EngineError naming the folder and what is wrong."""
    try:
        import vosk
    except ImportError:
        raise EngineError("vosk is not installed (pip install vosk)") from None
    folder = Path(path)
    if not (folder / "am").is_dir() and not (folder / "final.mdl").is_file():
        raise EngineError(
            f"vosk model {str(folder)!r} is missing or no vosk model folder (no am/); "
            "get one with `eva models download vosk LANG` or set speech.vosk_model"
        )
    vosk.SetLogLevel(-1)
    try:
        return vosk.Model(str(folder))
    except SystemExit as stop:  # vosk's own failure path: never let it end the app
        raise EngineError(
            f"vosk could not load the model {str(folder)!r} (exit {stop.code})"
        ) from None
    except Exception as error:
        raise EngineError(f"vosk could not load the model {str(folder)!r}: {error}") from None


class VoskRecognizer:
    """A vosk model listening only for `language`'s phrases (plus [unk] where it has one).

    `model` is a folder or an already loaded vosk.Model (models are large; share one).
    """

    name = "vosk"

    def __init__(
        self,
        model: str | os.PathLike[str] | object | None = None,
        language: CommandLanguage | None = None,
        new_names: Iterable[str] = COMMON_NAMES,
        max_alternatives: int = MAX_ALTERNATIVES,
    ) -> None:
        self.model = model
        self.language = language
        self.new_names = tuple(new_names)
        self.max_alternatives = max_alternatives
        self._model = None
        self._grammar: list[str] = []
        self.missing_words_: tuple[str, ...] = ()

    def open(self) -> None:
        if self._model is not None:
            return
        if self.language is None:
            raise EngineError("vosk: no command language set (call set_language first)")
        if self.model is None or isinstance(self.model, (str, os.PathLike)):
            path = vosk_model_path(self.model)
            if path is None:
                raise EngineError(
                    "vosk: no model configured (set speech.vosk_model or VOSK_MODEL_PATH, "
                    "or run `eva models download vosk LANG`)"
                )
            self._model = load_model(path)
        else:
            self._model = self.model
        self.set_language(self.language)

    def set_language(self, language: CommandLanguage) -> None:
        """Listen for `language`'s phrases from the next utterance on."""
        self.language = language
        if self._model is None:
            return
        phrases = language.for_recognition(self.new_names).phrases()
        find = self._model.vosk_model_find_word
        # vosk ignores a phrase with a word outside its vocabulary; say which, once.
        missing = sorted({w for p in phrases for w in p.split() if find(w) < 0})
        if missing:
            log.warning("vosk model lacks the words %s; phrases with them are left out", missing)
        self.missing_words_ = tuple(missing)
        grammar = [p for p in phrases if not set(p.split()) & set(missing)]
        if not grammar:
            raise EngineError(
                "vosk: the model knows none of the command words; is it the right language?"
            )
        if find(UNKNOWN) >= 0:
            grammar.append(UNKNOWN)
        self._grammar = grammar

    @property
    def grammar(self) -> tuple[str, ...]:
        """The phrase list handed to vosk."""
        return tuple(self._grammar)

    def decode(self, chunks: Iterable[np.ndarray]) -> Utterance:
        if self._model is None:
            self.open()
        import vosk

        recognizer = vosk.KaldiRecognizer(
            self._model, SAMPLE_RATE, json.dumps(self._grammar, ensure_ascii=False)
        )
        recognizer.SetMaxAlternatives(self.max_alternatives)
        recognizer.SetWords(True)
        results = []
        for chunk in chunks:
            if recognizer.AcceptWaveform(np.asarray(chunk, np.int16).tobytes()):
                results.append(recognizer.Result())
        results.append(recognizer.FinalResult())
        return parse_result(results)


def parse_result(results: Iterable[str]) -> Utterance:
    """One Utterance from vosk's JSON results for one stretch of audio.

    vosk may end a result early at a pause; the pieces are joined. With alternatives, each
    has a `confidence` (a log-likelihood, larger is better); the best's share of their
    softmax is the utterance's confidence. "[unk]" words mean no command and make it "".
    """
    texts, scores, spans = [], [], []
    alternatives: list[tuple[str, float]] = []
    for raw in results:
        result = json.loads(raw)
        options = result.get("alternatives") or [result]
        best = options[0]
        text = best.get("text", "").strip()
        if not text:
            continue
        texts.append(text)
        words = best.get("result") or []
        if words:
            spans.append((words[0]["start"], words[-1]["end"]))
        raw_scores = np.array([float(o.get("confidence", 0.0)) for o in options])
        if "alternatives" in result:
            weights = np.exp(raw_scores - raw_scores.max())
            shares = weights / weights.sum()
            alternatives = [
                (o.get("text", "").strip(), float(s)) for o, s in zip(options, shares, strict=True)
            ]
            scores.append(float(shares[0]))
        else:
            confidences = [float(w.get("conf", 1.0)) for w in words] or [1.0]
            scores.append(min(confidences))
            alternatives = [(text, scores[-1])]
    text = " ".join(texts)
    if not text or UNKNOWN in text.split():
        return Utterance("", 0.0, tuple(alternatives))
    start = spans[0][0] if spans else None
    end = spans[-1][1] if spans else None
    return Utterance(text, min(scores), tuple(alternatives), start, end)
