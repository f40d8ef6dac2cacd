"""Speakers: the transcript, espeak-ng writing real WAVs, and stand-in programs for failures."""

from __future__ import annotations

import io
import logging
import shutil
import stat
import time
import wave
from pathlib import Path

import pytest

from hardware.protocols import DeviceError, Speaker
from hardware.speaker import EspeakSpeaker, TranscriptSpeaker, make_speaker

ESPEAK = shutil.which("espeak-ng")
needs_espeak = pytest.mark.skipif(
    ESPEAK is None, reason="espeak-ng is not installed (apt-get install espeak-ng)"
)


def fake_program(folder: Path, body: str, name: str = "espeak-ng") -> Path:
    """A shell script standing in for espeak-ng, to make timing and failures deterministic."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IEXEC)
    return path


def wav_seconds(path: Path) -> float:
    with wave.open(str(path)) as wav:
        assert wav.getnchannels() == 1
        assert wav.getframerate() == 22050
        return wav.getnframes() / wav.getframerate()


def test_speakers_follow_the_protocol():
    assert isinstance(TranscriptSpeaker(), Speaker)
    assert isinstance(EspeakSpeaker(), Speaker)


def test_transcript_prints_and_keeps_lines_in_order():
    stream = io.StringIO()
    speaker = TranscriptSpeaker(stream=stream)
    speaker.open()
    speaker.say("Hello.")
    speaker.say("I am Eva.")
    speaker.close()
    assert speaker.transcript == ["Hello.", "I am Eva."]
    assert stream.getvalue() == "Eva: Hello.\nEva: I am Eva.\n"


def test_transcript_prefixes_the_clock_time():
    stream = io.StringIO()
    speaker = TranscriptSpeaker(stream=stream, clock=lambda: 12.5)
    speaker.say("Hi")
    assert stream.getvalue() == "[12.50] Eva: Hi\n"


def test_transcript_defaults_to_current_stdout(capsys):
    TranscriptSpeaker().say("Hello there")
    assert capsys.readouterr().out == "Eva: Hello there\n"


@needs_espeak
def test_espeak_writes_one_wav_per_sentence_in_order(tmp_path):
    sentences = [
        "Hello.",
        "I am Eva, a robot head, and I would like to learn your name today.",
        "Nice to meet you.",
    ]
    speaker = EspeakSpeaker(wav_dir=tmp_path / "wavs")
    speaker.open()
    for sentence in sentences:
        speaker.say(sentence)
    speaker.close()

    files = sorted((tmp_path / "wavs").iterdir())
    assert [f.name for f in files] == ["0000.wav", "0001.wav", "0002.wav"]
    short, long, medium = (wav_seconds(f) for f in files)
    assert 0.3 < short < medium < long  # longer text, longer speech: the order is kept
    assert speaker.transcript == sentences


@needs_espeak
def test_espeak_says_text_that_looks_like_an_option(tmp_path):
    # Passed as an argument, "--help" would print usage and write no file at all.
    speaker = EspeakSpeaker(wav_dir=tmp_path)
    speaker.open()
    speaker.say("--help")
    speaker.close()
    assert wav_seconds(tmp_path / "0000.wav") > 0.3


@needs_espeak
def test_espeak_say_returns_before_synthesis(tmp_path):
    # The stand-in waits for a gate file before running the real espeak-ng, so the
    # WAV cannot exist when say() returns unless say() itself did the synthesis.
    gate = tmp_path / "gate"
    program = fake_program(
        tmp_path / "bin",
        f'case " $* " in *" -w "*)\n'
        f"  i=0; while [ ! -e {gate} ] && [ $i -lt 2000 ]; do sleep 0.01; i=$((i+1)); done;;\n"
        f"esac\n"
        f'exec {ESPEAK} "$@"\n',
    )
    speaker = EspeakSpeaker(wav_dir=tmp_path / "wavs", executable=str(program))
    speaker.open()
    speaker.say("A sentence that takes a while to say.")
    assert not (tmp_path / "wavs" / "0000.wav").exists()
    gate.touch()
    speaker.close()
    assert wav_seconds(tmp_path / "wavs" / "0000.wav") > 0.5


def test_espeak_gets_text_on_stdin_not_in_arguments(tmp_path):
    program = fake_program(
        tmp_path / "bin", f'echo "$@" >> {tmp_path}/argv\ncat >> {tmp_path}/stdin\n'
    )
    speaker = EspeakSpeaker(voice="en-gb", rate=120, executable=str(program))
    speaker.open()
    speaker.say("-v xx José")
    speaker.close()
    spoken_argv = (tmp_path / "argv").read_text().splitlines()[-1]
    assert "José" not in spoken_argv
    assert "-v en-gb" in spoken_argv and "-s 120" in spoken_argv
    assert (tmp_path / "stdin").read_text(encoding="utf-8") == "-v xx José"


def test_espeak_failure_is_logged_once_and_speaking_goes_on(tmp_path, caplog, capsys):
    # Like espeak-ng without a sound card: exit status 0, complaint on stderr.
    program = fake_program(
        tmp_path / "bin",
        'case " $* " in *" -q "*) exit 0;; esac\n'
        f"cat >> {tmp_path}/heard\n"
        "echo 'ALSA lib pcm.c: Unknown PCM default' >&2\n"
        "echo 'error: No such file or directory' >&2\n",
    )
    speaker = EspeakSpeaker(executable=str(program))
    speaker.open()
    with caplog.at_level(logging.ERROR, logger="hardware.speaker"):
        speaker.say("One.")
        speaker.say("Two.")
        speaker.close()
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1
    assert "No such file or directory" in errors[0].getMessage()
    assert (tmp_path / "heard").read_text() == "One.Two."
    assert speaker.transcript == ["One.", "Two."]
    # Not said, so printed: on a machine without sound the answers were lost.
    assert capsys.readouterr().out == "Eva: One.\nEva: Two.\n"


def test_espeak_nonzero_exit_is_logged(tmp_path, caplog):
    program = fake_program(
        tmp_path / "bin", 'case " $* " in *" -q "*) exit 0;; esac\necho broken >&2\nexit 3\n'
    )
    speaker = EspeakSpeaker(executable=str(program))
    speaker.open()
    with caplog.at_level(logging.ERROR, logger="hardware.speaker"):
        speaker.say("Hello")
        speaker.close()
    assert any("broken" in r.getMessage() for r in caplog.records)


def test_espeak_close_gives_up_after_its_timeout(tmp_path, caplog):
    program = fake_program(
        tmp_path / "bin", 'case " $* " in *" -q "*) exit 0;; esac\nexec sleep 30\n'
    )
    speaker = EspeakSpeaker(executable=str(program))
    speaker.open()
    speaker.say("This never ends.")
    speaker.say("Nor is this said.")
    start = time.monotonic()
    with caplog.at_level(logging.WARNING, logger="hardware.speaker"):
        speaker.close(timeout=0.2)
    assert time.monotonic() - start < 10  # far below the 30 s sleep: the program was killed
    assert [r.levelno for r in caplog.records] == [logging.WARNING]


def test_espeak_missing_program_fails_at_open(tmp_path):
    speaker = EspeakSpeaker(executable=str(tmp_path / "espeak-ng"))
    with pytest.raises(DeviceError) as error:
        speaker.open()
    assert error.value.device == "speaker"
    assert error.value.cause == "espeak-ng is not installed"
    assert "apt-get install espeak-ng" in error.value.fix


@needs_espeak
def test_espeak_unknown_voice_fails_at_open():
    with pytest.raises(DeviceError, match="no voice 'klingon-xx'"):
        EspeakSpeaker(voice="klingon-xx").open()


def test_espeak_say_before_open_fails():
    with pytest.raises(DeviceError, match="not open"):
        EspeakSpeaker().say("Hello")


def test_make_speaker_by_kind(tmp_path):
    assert isinstance(make_speaker("transcript"), TranscriptSpeaker)
    speaker = make_speaker("espeak", voice="en-us", rate=140, wav_dir=tmp_path)
    assert isinstance(speaker, EspeakSpeaker)
    assert (speaker.voice, speaker.rate, speaker.wav_dir) == ("en-us", 140, tmp_path)


def test_make_speaker_auto_follows_path(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    fallback = make_speaker("auto", voice="en", stream=io.StringIO())
    assert isinstance(fallback, TranscriptSpeaker)  # the espeak-only voice was dropped

    fake_program(tmp_path / "bin", "exit 0\n")
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    chosen = make_speaker("auto", voice="en-gb", stream=io.StringIO())
    assert isinstance(chosen, EspeakSpeaker) and chosen.voice == "en-gb"


def test_make_speaker_rejects_unknown_kind_and_options():
    with pytest.raises(ValueError, match="'festival'.*auto, espeak, transcript"):
        make_speaker("festival")
    with pytest.raises(TypeError):
        make_speaker("auto", volume=3)
