"""`eva listen`, `eva eval speech`, `eva audio devices`: output, JSON and bad input."""

import json
import shutil
import subprocess

import pytest

from app.cli import main

pytest.importorskip("pocketsphinx")
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="no espeak-ng")


@pytest.fixture
def wavs(tmp_path):
    for name, text in [("stop.wav", "stop"), ("apple.wav", "apple")]:
        subprocess.run(["espeak-ng", "-w", str(tmp_path / name), text], check=True)
    (tmp_path / "manifest.csv").write_text(
        "file,transcript,voice\nstop.wav,STOP,en\napple.wav,APPLE,en\n", encoding="utf-8"
    )
    return tmp_path


@needs_espeak
def test_eval_speech_writes_the_issue_json(wavs, capsys):
    out = wavs / "scores.json"
    code = main(
        [
            "eval",
            "speech",
            "--manifest",
            str(wavs / "manifest.csv"),
            "--engine",
            "pocketsphinx",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    scores = json.loads(out.read_text())
    assert set(scores) == {
        "utterances",
        "commands",
        "intent_accuracy",
        "false_commands",
        "rtf",
        "latency_ms_p95",
    }
    assert scores["utterances"] == 2 and scores["commands"] == 1
    assert 0 <= scores["false_commands"] <= 1 and scores["rtf"] > 0
    assert json.loads(capsys.readouterr().out) == scores


@needs_espeak
def test_listen_reads_files_and_survives_a_bad_one(wavs, tmp_path, capsys):
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"not audio")
    code = main(
        ["listen", "--engine", "pocketsphinx", "--wav", str(bad), "--wav", str(wavs / "stop.wav")]
    )
    captured = capsys.readouterr()
    assert code == 2 and "not a PCM WAV file" in captured.err
    assert "stop.wav:" in captured.out and "->" in captured.out


def test_eval_speech_rejects_a_manifest_without_transcripts(tmp_path, capsys):
    manifest = tmp_path / "m.csv"
    manifest.write_text("file\na.wav\n", encoding="utf-8")
    assert main(["eval", "speech", "--manifest", str(manifest), "--engine", "pocketsphinx"]) == 2
    assert "lacks the column(s) transcript" in capsys.readouterr().err


def test_vosk_without_a_model_is_reported(monkeypatch, capsys):
    monkeypatch.delenv("VOSK_MODEL_PATH", raising=False)
    assert main(["listen", "--engine", "vosk", "--wav", "x.wav"]) == 2
    assert "no model configured" in capsys.readouterr().err


def test_audio_devices_lists_inputs_or_says_why_not(capsys):
    code = main(["audio", "devices"])
    captured = capsys.readouterr()
    assert (code == 0 and captured.out) or (code == 2 and "microphone:" in captured.err)
