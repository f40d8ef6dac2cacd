"""Spoken commands reach the chart: WAV files through the real recogniser (pocketsphinx)."""

import shutil
import subprocess

import numpy as np
import pytest
from eva_cli import run_eva

from app.listening import wav_stream


def tone(seconds, rate=16000):
    t = np.arange(int(seconds * rate)) / rate
    return (8000 * np.sin(2 * np.pi * 440 * t)).astype(np.int16)


def noise_burst(seconds, rate=16000):
    rng = np.random.default_rng(0)
    return rng.normal(0, 3000, int(seconds * rate)).astype(np.int16)


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_spoken_wavs_drive_a_simulated_session(tmp_path):
    import json
    import wave

    wavs = []
    for i, words in enumerate(["follow me", None, "goodbye"]):
        path = tmp_path / f"{i}.wav"
        if words is None:  # a burst of noise between the commands: no words, so no answer
            with wave.open(str(path), "wb") as w:
                w.setnchannels(1)
                w.setsampwidth(2)
                w.setframerate(16000)
                w.writeframes(noise_burst(0.6).tobytes())
        else:
            subprocess.run(["espeak-ng", "-w", str(path), words], check=True)
        wavs += ["--wav", str(path)]
    config = tmp_path / "eva.toml"
    config.write_text(
        '[speaker]\nkind = "transcript"\n[objects]\ndepth = "none"\n'
        '[speech]\nengine = "pocketsphinx"\nadaptation = "espeak"\n'
    )
    report = tmp_path / "r.json"
    result = run_eva("run", "--sim", "--config", str(config), "--report", str(report), *wavs)
    assert result.returncode == 0, result.stderr
    report = json.loads(report.read_text())
    assert [h["heard"] for h in report["heard"]] == ["follow me", "", "goodbye"]
    assert [c["intent"] for c in report["commands"]] == ["follow", "goodbye"]
    assert report["exit"] == "end" and "follow_face" in report["states"]


def test_wav_stream_puts_silence_between_files(tmp_path):
    import wave

    path = tmp_path / "a.wav"
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(tone(0.2).tobytes())
    samples = np.concatenate(list(wav_stream([str(path), str(path)])))
    assert len(samples) == 2 * (3200 + 16000)
    assert not samples[3200:19200].any()
