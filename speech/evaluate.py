"""Scores a recogniser on a manifest of WAV files: intents right, false commands, speed.

The manifest is CSV with at least the columns `file,transcript` (more are ignored); files
are relative to the manifest's folder. The expected intent is the command language applied
to the transcript; a transcript that is no command must yield no intent.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from speech.audio import SAMPLE_RATE, AudioError, read_wav
from speech.commands import CommandLanguage
from speech.engines import Recognizer, timed_decode, understand
from speech.utterance import Intent


@dataclass(frozen=True)
class SpeechScores:
    """The figures of one evaluation (see `evaluate`); `as_json` is the CLI's JSON."""

    utterances: int
    commands: int
    intent_accuracy: float
    false_commands: int
    rtf: float
    latency_ms_p95: float
    non_commands: int = 0
    heard_right: int = 0  # commands heard as the right one, whatever the confidence
    errors: tuple[str, ...] = field(default=(), compare=False)

    def as_json(self) -> dict:
        """The figures for JSON: null for one no file defined (an accuracy without commands,
        a speed without audio), as NaN is no JSON."""
        scores = asdict(self)
        return {
            key: None if isinstance(scores[key], float) and math.isnan(scores[key]) else scores[key]
            for key in (
                "utterances",
                "commands",
                "intent_accuracy",
                "false_commands",
                "rtf",
                "latency_ms_p95",
            )
        }


def read_manifest(path: str | Path) -> list[tuple[Path, str]]:
    """(audio file, transcript) rows of a manifest; ValueError naming what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"manifest {str(path)!r} does not exist")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")  # -sig: the byte-order mark spreadsheets write
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise ValueError(
            f"manifest {str(path)!r} line {line}: is not UTF-8 text "
            f"(byte 0x{data[err.start]:02x}); save it as UTF-8"
        ) from None
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        missing = {"file", "transcript"} - set(reader.fieldnames or ())
        if missing:
            raise ValueError(
                f"manifest {str(path)!r} lacks the column(s) {', '.join(sorted(missing))}"
            )
        return [(path.parent / row["file"], row["transcript"] or "") for row in reader]
    except csv.Error as err:  # a NUL byte, a quote left open: not a ValueError
        raise ValueError(f"manifest {str(path)!r} line {reader.line_num}: {err}") from None


def same_intent(a: Intent | None, b: Intent | None) -> bool:
    """Equal name and slots; slot values compared without case, which speech does not have."""
    if a is None or b is None:
        return a is b
    fold = lambda slots: {k: v.casefold() for k, v in slots.items()}  # noqa: E731
    return a.name == b.name and fold(a.slots) == fold(b.slots)


def evaluate(
    manifest: str | Path,
    recognizer: Recognizer,
    language: CommandLanguage,
    threshold: float | None = None,
    progress: Callable[[int, int], None] | None = None,
    skipped: list[str] | None = None,
) -> SpeechScores:
    """Decode every file of `manifest` as one utterance and score the intents.

    A file that cannot be read is an error; given `skipped`, it is left out of the scores
    instead, with a message naming it and why (ValueError when no file is left).

    rtf is decoder CPU time over audio time (one core, whatever else runs on the machine);
    latency is wall time from the last audio chunk fed to the utterance being ready.
    `threshold` None: the recogniser's own `threshold` (its tuned confidence), or 0 if it has
    none.
    """
    if threshold is None:
        threshold = getattr(recognizer, "threshold", 0.0)
    rows = read_manifest(manifest)
    commands = right = heard_right = non_commands = false = 0
    cpu = audio_s = 0.0
    latencies: list[float] = []
    errors: list[str] = []
    decoded = 0
    for i, (file, transcript) in enumerate(rows):
        try:
            samples = read_wav(file)
        except AudioError as error:
            if skipped is None:
                raise
            skipped.append(str(error))
            continue
        decoded += 1
        audio_s += len(samples) / SAMPLE_RATE
        started = time.process_time()
        utterance, latency = timed_decode(recognizer, samples)
        cpu += time.process_time() - started
        latencies.append(latency)
        got = understand(utterance, language, threshold)
        expected = language.parse(transcript)
        if expected is not None:
            commands += 1
            right += same_intent(got, expected)
            heard_right += same_intent(understand(utterance, language, 0.0), expected)
            if not same_intent(got, expected):
                errors.append(
                    f"{file.name}: {transcript!r} heard as {utterance.text!r}"
                    f" (confidence {utterance.confidence:.2f}, threshold {threshold:g})"
                )
        else:
            non_commands += 1
            if got is not None:
                false += 1
                errors.append(
                    f"{file.name}: {transcript!r} taken for {got.name} ({utterance.text!r})"
                )
        if progress is not None:
            progress(i + 1, len(rows))
    if rows and not decoded:
        raise ValueError(
            f"manifest {str(manifest)!r}: none of its {len(rows)} audio files is usable"
        )
    return SpeechScores(
        utterances=decoded,
        commands=commands,
        intent_accuracy=right / commands if commands else float("nan"),
        false_commands=false,
        rtf=cpu / audio_s if audio_s else float("nan"),
        latency_ms_p95=float(np.percentile(latencies, 95) * 1000) if latencies else float("nan"),
        non_commands=non_commands,
        heard_right=heard_right,
        errors=tuple(errors),
    )
