"""Recognisers: choosing one, pocketsphinx with the command grammar, listening, rejection."""

import logging
import shutil
import subprocess

import numpy as np
import pytest

from speech import Intent, Utterance, english
from speech.audio import chunks, read_wav, to_int16
from speech.engines import EngineError, listen, make_recognizer, understand
from speech.engines.pocketsphinx_engine import (
    ADAPTATIONS,
    CONFIDENCE_THRESHOLD,
    LLR_CENTER,
    PHONE_MISMATCH_COST,
    PocketsphinxRecognizer,
    confidence,
    edit_distance,
    garbage_words,
)
from speech.evaluate import evaluate
from speech.german import german

pytest.importorskip("pocketsphinx")
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="no espeak-ng")


@pytest.fixture(scope="module")
def sphinx():
    engine = PocketsphinxRecognizer(english(["Anna"]), adaptation="espeak")  # espeak speech
    engine.open()
    return engine


def say(tmp_path, text, voice="en-us"):
    path = tmp_path / "say.wav"
    subprocess.run(["espeak-ng", "-v", voice, "-s", "150", "-w", str(path), text], check=True)
    speech = np.concatenate([np.zeros(8000), read_wav(path) / 32768.0, np.zeros(8000)])
    # A real microphone has a noise floor; espeak-ng's exact zeros would be unlike it.
    return to_int16(speech + np.random.default_rng(0).normal(0, 0.002, len(speech)))


def test_understand_rejects_unsure_and_unknown_text():
    language = english()
    heard = understand(Utterance("look left", 0.9), language)
    assert heard == Intent("look", {"direction": "left"}, confidence=0.9)
    assert understand(Utterance("look left", 0.4), language, threshold=0.5) is None
    assert understand(Utterance("", 0.0), language) is None
    assert understand(Utterance("apple", 1.0), language) is None


def test_unknown_engine_and_pocketsphinx_by_name(monkeypatch):
    with pytest.raises(ValueError, match="unknown speech engine 'julius'"):
        make_recognizer("julius", english())
    monkeypatch.delenv("VOSK_MODEL_PATH", raising=False)
    assert make_recognizer("pocketsphinx", english()).name == "pocketsphinx"


def test_grammar_searches_the_commands_or_one_of_their_words_alone(sphinx):
    language = sphinx.language.for_recognition(["Anna"])
    garbage = garbage_words(english(["Anna"]))
    assert {"look", "find", "left", "anna", "eva"} <= set(garbage)
    assert not {"stop", "hello", "bye", "sleep"} & set(garbage)  # commands alone
    assert not any(w.startswith("<") for w in garbage)  # no open slot's placeholder
    grammar = sphinx.jsgf(language, garbage)
    assert grammar.count("public ") == 1 and "public <utterance> =" in grammar
    assert f"<garbage> = {' | '.join(garbage)};" in grammar.splitlines()
    assert sphinx.jsgf(language).count("public <command> =") == 1  # no garbage: commands only


def test_confidence_is_a_rising_curve_in_0_1_centred_on_the_tuned_llr():
    values = [confidence(llr) for llr in (-1e9, -50.0, LLR_CENTER, 50.0, 1e9)]
    assert values == sorted(values) and 0.0 <= values[0] and values[-1] <= 1.0
    assert values[2] == pytest.approx(CONFIDENCE_THRESHOLD)
    assert confidence(LLR_CENTER - 1) < CONFIDENCE_THRESHOLD < confidence(LLR_CENTER + 1)


def test_phone_mismatch_costs_confidence_at_its_tuned_rate():
    assert confidence(LLR_CENTER, mismatch=0.0) == pytest.approx(CONFIDENCE_THRESHOLD)
    assert confidence(LLR_CENTER + PHONE_MISMATCH_COST * 0.5, 0.5) == pytest.approx(0.5)
    assert confidence(LLR_CENTER, 0.3) < CONFIDENCE_THRESHOLD


def test_edit_distance_counts_insertions_deletions_and_substitutions():
    stop = "S T AA P".split()
    assert edit_distance(stop, stop) == 0
    assert edit_distance(stop, "S T AA HH".split()) == 1
    assert edit_distance(stop, "T AA P".split()) == 1
    assert edit_distance(stop, "S T AA P S".split()) == 1
    assert edit_distance(stop, []) == 4 and edit_distance([], stop) == 4
    assert edit_distance("HH AO L T".split(), "AO P".split()) == 3


def test_unknown_or_missing_adaptation_is_a_clear_error(monkeypatch, tmp_path):
    with pytest.raises(EngineError, match="unknown adaptation 'klingon'"):
        PocketsphinxRecognizer(english(), adaptation="klingon").open()
    monkeypatch.setitem(ADAPTATIONS, "espeak", str(tmp_path / "gone"))
    with pytest.raises(EngineError, match="espeak adaptation .* is missing"):
        PocketsphinxRecognizer(english(), adaptation="espeak").open()


def test_pocketsphinx_speaks_english_only():
    engine = PocketsphinxRecognizer(german())
    with pytest.raises(EngineError, match="English only"):
        engine.open()


def test_unpronounceable_names_are_left_out_and_grammar_follows_the_language(sphinx, caplog):
    with caplog.at_level(logging.WARNING):
        sphinx.set_language(english(["Robert", "Xqzzt"]))
    try:
        assert "xqzzt" in caplog.text.lower()
        grammar = sphinx.jsgf(sphinx._speakable(sphinx.language.for_recognition([])))
        assert "<slot_name> = robert;" in grammar.splitlines()
    finally:
        sphinx.set_language(english(["Anna"]))


@needs_espeak
def test_decodes_a_synthesized_command_in_a_stream(sphinx, tmp_path):
    stream = say(tmp_path, "find the banana")
    (utterance,) = listen(sphinx, chunks(stream))
    assert utterance.start is not None and utterance.end > utterance.start
    # Whatever it heard is a phrase of the grammar, or nothing (rejected by the garbage loop).
    assert utterance.text == "" or sphinx.language.parse(utterance.text) is not None


@needs_espeak
def test_a_spoken_command_is_heard_sure_and_a_sentence_is_rejected(sphinx, tmp_path):
    heard = sphinx.decode(chunks(say(tmp_path, "what is this")))
    assert heard.text == "what is this" and heard.confidence >= sphinx.threshold
    assert heard.alternatives[0] == (heard.text, heard.confidence)
    other = sphinx.decode(chunks(say(tmp_path, "the weather is nice today")))
    assert other.confidence < sphinx.threshold
    assert understand(other, sphinx.language, sphinx.threshold) is None


@needs_espeak
@pytest.mark.parametrize("word", ["look", "find", "start", "banana", "window"])
def test_a_lone_word_is_no_command(sphinx, tmp_path, word):
    # Without the garbage path, "look" alone came out as "look up" with confidence 0.6-0.7.
    heard = sphinx.decode(chunks(say(tmp_path, word)))
    assert understand(heard, sphinx.language, sphinx.threshold) is None
    if word in garbage_words(sphinx.language):
        assert heard.text in ("", word)


@needs_espeak
@pytest.mark.parametrize("word", ["stop", "goodbye", "again"])
def test_one_word_commands_are_heard_sure(sphinx, tmp_path, word):
    # llr alone left these unsure (stop: 0.11); the free phones spell them as the grammar does.
    heard = sphinx.decode(chunks(say(tmp_path, word)))
    assert heard.text == word and heard.confidence >= sphinx.threshold
    assert sphinx.mismatch() < 0.3


@needs_espeak
def test_evaluate_applies_the_recognisers_own_threshold(sphinx, tmp_path):
    import wave

    rows = ["file,transcript"]
    for i, text in enumerate(("what is this", "open the window")):
        with wave.open(str(tmp_path / f"{i}.wav"), "wb") as file:
            file.setnchannels(1)
            file.setsampwidth(2)
            file.setframerate(16000)
            file.writeframes(say(tmp_path, text).tobytes())
        rows.append(f"{i}.wav,{text}")
    (tmp_path / "manifest.csv").write_text("\n".join(rows) + "\n")
    scores = evaluate(tmp_path / "manifest.csv", sphinx, english(["Anna"]))
    assert (scores.commands, scores.intent_accuracy, scores.false_commands) == (1, 1.0, 0)
    assert scores.heard_right == 1 and scores.non_commands == 1
    assert 0 < scores.rtf < 1
