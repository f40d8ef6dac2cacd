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


@needs_espeak
def test_eval_speech_names_each_file_it_left_out_and_scores_the_rest(wavs, capsys):
    stop = (wavs / "stop.wav").read_bytes()
    (wavs / "cut.wav").write_bytes(stop[:30])  # the header cut off
    (wavs / "text.wav").write_text("stop\n")
    manifest = wavs / "manifest.csv"
    with manifest.open("a", encoding="utf-8") as rows:
        rows.write("cut.wav,STOP,en\ntext.wav,STOP,en\ngone.wav,STOP,en\n")
    argv = ["eval", "speech", "--manifest", str(manifest), "--engine", "pocketsphinx"]
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert json.loads(captured.out)["utterances"] == 2
    left_out = [line for line in captured.err.splitlines() if line.startswith("left out ")]
    assert len(left_out) == 3
    for line, name, why in zip(
        left_out,
        ("cut.wav", "text.wav", "gone.wav"),
        ("is not a PCM WAV file", "is not a PCM WAV file", "does not exist"),
        strict=True,
    ):
        assert line.startswith(f"left out audio file {str(wavs / name)!r} {why}")
    assert f"3 left out of {manifest}" in captured.err
    assert f"decoding {manifest}" in captured.err and "5/5" in captured.err  # the bar, filled


def test_eval_speech_with_no_usable_file_names_them_and_fails(tmp_path, capsys):
    (tmp_path / "a.wav").write_bytes(b"")
    (tmp_path / "m.csv").write_text("file,transcript\na.wav,STOP\nb.wav,GO\n", encoding="utf-8")
    manifest = str(tmp_path / "m.csv")
    assert main(["eval", "speech", "--manifest", manifest, "--engine", "pocketsphinx"]) == 2
    err = capsys.readouterr().err
    assert f"'{tmp_path / 'a.wav'}' is empty" in err and "b.wav' does not exist" in err
    assert f"2 left out of {manifest}" in err
    last = err.splitlines()[-1]
    assert last == f"eva: manifest {manifest!r}: none of its 2 audio files is usable"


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
