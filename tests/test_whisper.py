"""Whisper: the bundled model loads and hears commands, reads free text as the grammar allows,
rejects what is no command, hears a name added at run time, and survives bad input."""

import json
import logging
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from speech import english
from speech.audio import AudioError, chunks, read_wav, to_int16
from speech.engines import EngineError, make_recognizer, understand
from speech.engines.nbest import Interpreter, Reading, posterior, without_repeats
from speech.engines.whisper_engine import (
    MAX_S,
    WhisperRecognizer,
    _first_seconds,
    prompt_text,
    whisper_model_path,
)

pytest.importorskip("faster_whisper")
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="no espeak-ng")
REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "speech" / "real"
needs_real = pytest.mark.skipif(not REAL.is_dir(), reason=f"no real recordings at {REAL}")


@pytest.fixture(scope="module")
def whisper():
    engine = WhisperRecognizer(english(["Anna"]))
    engine.open()
    return engine


def say(tmp_path, text, voice="en-us", rate=150):
    path = tmp_path / "say.wav"
    subprocess.run(["espeak-ng", "-v", voice, "-s", str(rate), "-w", str(path), text], check=True)
    speech = np.concatenate([np.zeros(4000), read_wav(path) / 32768.0, np.zeros(8000)])
    return to_int16(speech + np.random.default_rng(0).normal(0, 0.002, len(speech)))


def heard(engine, samples, language=None):
    utterance = engine.decode(chunks(samples))
    return understand(utterance, language or engine.language, engine.threshold), utterance


def test_free_text_is_read_as_the_phrase_it_means():
    reader = Interpreter(english(["Anna"]))
    assert reader.read(" Stop!").intent.name == "stop"
    assert reader.read("Stop. Stop. Stop.").text == "stop"  # a phrase said over and over
    assert reader.read("Lock up.").intent.slots == {"direction": "up"}  # nearly spelt
    assert reader.read("Class if I object.").intent.name == "classify_object"
    assert reader.read("Eva, lockdown").text == "eva look down"  # around words kept
    assert reader.read("Five.").intent is None and reader.read("Start.").intent is None
    assert reader.read("Look.").intent is None  # a word of a command is no command
    assert without_repeats(("stop", "it")) == ("stop", "it")


def test_posterior_shares_the_nbest_probability_by_meaning():
    stop, bye = Reading("stop", english().parse("stop")), Reading("bye", None)
    five = Reading("five", None)
    shares = posterior([stop, stop, five], [-1.0, -1.0, -1.0])
    assert shares[stop.key] == pytest.approx(2 / 3) and shares[None] == pytest.approx(1 / 3)
    assert posterior([bye, five], [0.0, -50.0])[None] == pytest.approx(1.0)
    assert posterior([], []) == {None: 1.0}


def test_prompt_names_what_may_be_said_now():
    text = prompt_text(english(["Siobhan"]))
    assert "Follow Siobhan." in text and "Stop." in text and "banana" in text
    only = prompt_text(english().restricted_to(["stop", "goodbye"]))
    assert "Stop." in only and "Follow" not in only and "Who am I" not in only


def test_auto_picks_whisper_and_falls_back_to_pocketsphinx_saying_why(
    monkeypatch, caplog, tmp_path
):
    monkeypatch.delenv("VOSK_MODEL_PATH", raising=False)
    with caplog.at_level(logging.INFO):
        assert make_recognizer("auto", english()).name == "whisper"
        fallback = make_recognizer("auto", english(), whisper_model=str(tmp_path))
    assert fallback.name == "pocketsphinx"
    assert "Whisper cannot run" in caplog.text and "no CTranslate2 Whisper model" in caplog.text


def test_english_model_refuses_german_and_bad_folders(tmp_path):
    from speech.german import german

    with pytest.raises(EngineError, match="English only"):
        WhisperRecognizer(german(), code="de").open()
    (tmp_path / "model.bin").write_bytes(b"not a model")
    (tmp_path / "tokenizer.json").write_text("{}")
    with pytest.raises(EngineError, match="could not load"):
        WhisperRecognizer(english(), model=tmp_path).open()
    assert whisper_model_path(None).is_dir()  # the bundled model


@needs_real
def test_real_stop_is_heard_and_a_real_number_is_no_command(whisper):
    stop = read_wav(REAL / "vinsis__stop__stop_6a27a9bf_nohash_0.wav")
    intent, _ = heard(whisper, stop)
    assert intent is not None and intent.name == "stop"
    nine = read_wav(REAL / "vinsis__nine__nine_6a27a9bf_nohash_0.wav")
    intent, _ = heard(whisper, nine)
    assert intent is None


@needs_espeak
def test_espeak_commands_are_heard(whisper, tmp_path):
    for text, name, slots in (
        ("look left", "look", {"direction": "left"}),
        ("who am i", "who_am_i", {}),
        ("follow me", "follow", {}),
    ):
        intent, utterance = heard(whisper, say(tmp_path, text))
        assert intent is not None, f"{text!r} heard as {utterance}"
        assert (intent.name, intent.slots) == (name, slots)


@needs_espeak
def test_lone_words_and_words_not_allowed_now_are_no_command(whisper, tmp_path):
    intent, _ = heard(whisper, say(tmp_path, "look"))
    assert intent is None
    answering = english(["Anna"], answers=True).restricted_to(["yes", "no", "stop"])
    whisper.set_language(answering)
    try:
        intent, _ = heard(whisper, say(tmp_path, "look left"))
        assert intent is None
        intent, _ = heard(whisper, say(tmp_path, "yes"))
        assert intent is not None and intent.name == "yes"
    finally:
        whisper.set_language(english(["Anna"]))


@needs_espeak
def test_a_one_word_command_of_three_tokens_can_pass_its_check(whisper, tmp_path):
    """ " Pardon." is 3 tokens; its forced score was -inf, so the free transcription
    ("Power them.") always beat it and Eva never heard it. Unpadded, this take's free
    transcription is not "pardon", so the check is made."""
    path = tmp_path / "pardon.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(path), "pardon"], check=True)
    intent, _ = heard(whisper, read_wav(path))
    assert np.isfinite(whisper.last_["margin"]) and whisper.last_["margin"] != 0.0
    assert intent is not None and intent.name == "again"


@needs_espeak
def test_a_name_enrolled_at_run_time_is_heard(whisper, tmp_path):
    samples = say(tmp_path, "follow Kasimir")
    whisper.set_language(english(["Anna", "Kasimir"]))
    try:
        intent, utterance = heard(whisper, samples)
        assert intent is not None, utterance
        assert intent.name == "follow" and intent.slots == {"name": "Kasimir"}
    finally:
        whisper.set_language(english(["Anna"]))


def test_bad_input_is_bounded_and_answered(whisper, tmp_path):
    assert whisper.decode([]).text == ""  # empty
    assert whisper.decode([np.zeros(100, np.int16)]).text == ""  # too short to be speech
    noise = np.random.default_rng(1).integers(-3000, 3000, 16000 * 2).astype(np.int16)
    assert understand(whisper.decode(chunks(noise)), whisper.language) is None

    read = [0]

    def hour_of_silence():
        for _ in range(3600 * 10):
            read[0] += 1
            yield np.zeros(1600, np.int16)

    kept = _first_seconds(hour_of_silence(), MAX_S)
    assert len(kept) == MAX_S * 16000 and read[0] == 3600 * 10  # all read, 30 s kept
    assert whisper.decode(hour_of_silence()).text == ""
    junk = tmp_path / "junk.wav"
    junk.write_bytes(b"RIFF not audio at all")
    with pytest.raises(AudioError, match="junk.wav"):
        read_wav(junk)


@needs_espeak
def test_stereo_44k_wav_is_heard_after_conversion(whisper, tmp_path):
    import wave

    from speech.audio import resample

    mono = say(tmp_path, "stop") / 32768.0
    stereo = to_int16(np.repeat(resample(mono, 16000, 44100)[:, None], 2, axis=1))
    path = tmp_path / "stereo.wav"
    with wave.open(str(path), "wb") as wav:
        wav.setnchannels(2), wav.setsampwidth(2), wav.setframerate(44100)
        wav.writeframes(stereo.tobytes())
    intent, utterance = heard(whisper, read_wav(path))
    assert intent is not None and intent.name == "stop", utterance


@needs_real
def test_eval_and_listen_use_whisper_on_real_recordings(tmp_path, capsys):
    from app.cli import main

    manifest = tmp_path / "manifest.csv"
    manifest.write_text(
        "file,transcript\n"
        f"{REAL / 'vinsis__stop__stop_6a27a9bf_nohash_0.wav'},STOP\n"
        f"{REAL / 'vinsis__nine__nine_6a27a9bf_nohash_0.wav'},NINE\n",
        encoding="utf-8",
    )
    out = tmp_path / "scores.json"
    args = ["eval", "speech", "--manifest", str(manifest), "--engine", "whisper"]
    assert main([*args, "--json", str(out)]) == 0
    scores = json.loads(out.read_text())
    assert scores["commands"] == 1 and scores["intent_accuracy"] == 1.0
    assert scores["false_commands"] == 0
    capsys.readouterr()
    # listen decodes the endpointer's segment, not the whole file: the speaker above is a
    # borderline "stop" there (its 0.72 s segment unprompted reads "start"); this one is clear
    wav = REAL / "ros__stop__audio_05-08-23-41-15-171d24pj_kx.wav"
    assert main(["listen", "--engine", "whisper", "--wav", str(wav)]) == 0
    assert "-> stop {}" in capsys.readouterr().out


@needs_espeak
def test_decoding_alongside_reports_each_decode():
    import threading

    from app.speech_load import DecodeEvery, command_audio

    load = DecodeEvery(command_audio(text="look left"), every_s=0.2)
    stop = threading.Event()
    threading.Timer(3.0, stop.set).start()
    figures = load(stop)
    assert figures["speech_engine"] == "whisper" and figures["decodes"] >= 2
    assert figures["heard"] == ["look"] and figures["decode_ms_p95"] > 0


def test_a_one_word_command_is_checked_against_the_free_decoding(whisper):
    from speech.engines.nbest import Hypothesis

    prompted = [Hypothesis(" Sleep.", -1.0), Hypothesis(" Sleep!", -1.5)]
    alone = whisper._decide(prompted, 0.0)
    assert alone.text == "sleep" and alone.confidence == pytest.approx(1.0)
    assert whisper._decide(prompted, 0.0, lambda key, text: 0.0).confidence == pytest.approx(1.0)
    beaten = whisper._decide(prompted, 0.0, lambda key, text: whisper.one_word_margin + 1)
    assert understand(beaten, whisper.language, whisper.threshold) is None

    def never(key, text):
        raise AssertionError("a longer command needs no free decoding")

    longer = whisper._decide([Hypothesis(" Look left.", -1.0)], 0.0, never)
    assert longer.text == "look left" and longer.confidence == pytest.approx(1.0)


@needs_real
def test_forced_scores_rank_what_was_said_first(whisper):
    states, seconds = whisper.encoded(read_wav(REAL / "vinsis__stop__stop_6a27a9bf_nohash_0.wav"))
    stop, hammer = whisper._forced(states, "stop"), whisper._forced(states, "find the hammer")
    assert np.isfinite(hammer) and stop > hammer + 10
    # From 3 tokens on (" Halt.", " Pardon."), the old length gave -inf: a one-word command
    # of 3 tokens was always beaten by the free transcription.
    for said in ("halt", "pardon", "follow me", "learn person anna"):
        assert -200.0 < whisper._forced(states, said) < stop, said
    free = whisper._nbest(states, seconds)[0]
    assert abs(free[0].logprob - stop) < 2.0  # the free decoding wrote about this
    key = whisper._interpreter.read("stop").key
    assert whisper._margin(states, seconds, key, "stop") == 0.0  # free says stop too


def test_a_bad_wav_with_the_model_loaded_and_never_used_exits_cleanly(tmp_path):
    """The model's background encoding of silence was still running when `eva listen`
    exited after naming the bad file: the process died (segmentation fault, or "terminate
    called without an active exception") instead of exiting 2."""
    from eva_cli import run_eva

    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    for _ in range(2):  # it crashed in most runs, not all
        done = run_eva("listen", "--engine", "whisper", "--wav", empty)
        assert done.returncode == 2, done.stderr
        assert "is empty" in done.stderr and "terminate called" not in done.stderr
