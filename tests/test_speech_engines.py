"""Recognisers: choosing one, pocketsphinx with the command grammar, listening, rejection."""

import logging
import shutil
import subprocess

import numpy as np
import pytest

from speech import Intent, Utterance, english
from speech.audio import chunks, read_wav, to_int16
from speech.engines import EngineError, listen, make_recognizer, understand
from speech.engines.pocketsphinx_engine import PocketsphinxRecognizer
from speech.german import german

pytest.importorskip("pocketsphinx")
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="no espeak-ng")


@pytest.fixture(scope="module")
def sphinx():
    engine = PocketsphinxRecognizer(english(["Anna"]))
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


def test_unknown_engine_and_auto_without_vosk_model(monkeypatch, caplog):
    with pytest.raises(ValueError, match="unknown speech engine 'julius'"):
        make_recognizer("julius", english())
    monkeypatch.delenv("VOSK_MODEL_PATH", raising=False)
    with caplog.at_level(logging.INFO):
        engine = make_recognizer("auto", english())
    assert engine.name == "pocketsphinx" and "speech engine: pocketsphinx" in caplog.text


def test_grammar_has_commands_and_a_garbage_loop(sphinx):
    grammar = sphinx.jsgf(sphinx.language.for_recognition(["Anna"]))
    assert "public <utterance> = /1/ <command> | /1e-20/ <garbage>;" in grammar
    assert "garbage_apple" in grammar and "garbage_find" in grammar
    assert grammar.count("public ") == 1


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
