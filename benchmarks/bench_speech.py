"""Speech benchmark: intent accuracy, false commands, real-time factor and latency (issue 6).

Runs a recogniser over the shared synthetic and real manifests and over the tuning set
(`speech_devset.py`, built on first use) and prints each figure with its target and the
issue's baseline. `--tune` chooses pocketsphinx's confidence curve on the tuning set only
(mismatch cost and centre: the most commands right at <= 2 % false; scale: a logistic fit)
and prints how accuracy and false commands trade along it: that choice, never the shared
sets, is where `PHONE_MISMATCH_COST`, `LLR_CENTER` and `LLR_SCALE` came from. Usage:

    python benchmarks/bench_speech.py [--engine pocketsphinx] [--step N]
        [--set dev|synthetic|real] [--adaptation espeak|none] [--tune]

`--step N` scores every N-th file only (quicker, less exact). rtf is decoder CPU time per
second of audio (one core); latency is wall time from the last audio chunk to the result,
so on a busy machine it includes waiting for a core. set_language's time is printed too.
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from speech.audio import chunks, read_wav
from speech.commands import english
from speech.engines import make_recognizer
from speech.evaluate import evaluate, read_manifest, same_intent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speech_devset import DEFAULT_OUT, build  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "speech"
TARGETS = {
    "dev": {"intent_accuracy": 0.95, "false_share": 0.02},
    "synthetic": {"intent_accuracy": 0.95, "false_share": 0.02},
    "real": {"intent_accuracy": 0.90, "false_share": 0.02},
}
BASELINE = "pocketsphinx JSGF of the command phrases: 63.5 % of commands right, 85 % false"


def subset(manifest: Path, step: int, folder: Path) -> Path:
    """A manifest of every `step`-th row, next to the original's files."""
    if step == 1:
        return manifest
    rows = list(csv.DictReader(manifest.open(encoding="utf-8")))[::step]
    out = folder / f"{manifest.parent.name}.csv"
    with out.open("w", encoding="utf-8", newline="") as file:
        writer = csv.DictWriter(file, ["file", "transcript"], extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {"file": str(manifest.parent / row["file"]), "transcript": row["transcript"]}
            )
    return out


def manifest_of(name: str) -> Path:
    if name == "dev":
        manifest = DEFAULT_OUT / "manifest.csv"
        return manifest if manifest.is_file() else build(DEFAULT_OUT)
    return DATA / name / "manifest.csv"


def tune(recognizer, manifest: Path, step: int) -> None:
    """Choose the confidence curve on the tuning set; accuracy and false commands along it.

    The mismatch cost and the centre are the pair with the most commands right among those
    with <= 2 % false commands (a grid); the scale is a logistic fit of "right" on the
    evidence llr - cost * mismatch.
    """
    from sklearn.linear_model import LogisticRegression

    language = english()
    rows = read_manifest(manifest)[::step]
    commands = sum(1 for _, transcript in rows if language.parse(transcript) is not None)
    others = len(rows) - commands
    records = []
    for file, transcript in rows:
        recognizer.decode(chunks(read_wav(file)))
        llr, text = recognizer.evidence()
        expected = language.parse(transcript)
        got = language.parse(text) if text else None
        if llr is not None:
            records.append(
                (expected is not None, same_intent(got, expected), got, llr, recognizer.mismatch())
            )
    right = np.array([r[0] and r[1] for r in records])
    false = np.array([not r[0] and r[2] is not None for r in records])
    llr = np.array([r[3] for r in records])
    mismatch = np.array([r[4] for r in records])

    def along(cost: float, centre: float) -> tuple[float, float]:
        passed = llr - cost * mismatch >= centre
        return (right & passed).sum() / commands, (false & passed).sum() / max(1, others)

    grid = [(c, z, *along(c, z)) for c in range(0, 101, 5) for z in range(-80, 21)]
    # most commands right; among equals the lowest cost, then the lowest centre
    _, _, cost, centre = max(
        ((hits, -c, c, z) for c, z, hits, false_share in grid if false_share <= 0.02),
        key=lambda a: a[:2],
    )
    evidence = (llr - cost * mismatch)[:, None]
    scale = 1.0 / LogisticRegression(C=10.0).fit(evidence, right).coef_[0, 0]
    print(f"tuning on {manifest} ({len(rows)} utterances, {len(records)} heard as some phrase):")
    print(f"  PHONE_MISMATCH_COST {cost}  LLR_CENTER {centre}  LLR_SCALE {scale:.1f}")
    print("  llr - cost * mismatch >=  intent_accuracy  false_share")
    for threshold in (centre - 20, centre - 10, centre - 5, centre, centre + 5, centre + 10):
        hits, false_share = along(cost, threshold)
        print(f"  {threshold:24}  {hits:15.3f}  {false_share:11.3f}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", default="pocketsphinx")
    parser.add_argument("--step", type=int, default=1)
    parser.add_argument("--set", choices=("dev", "synthetic", "real"), action="append")
    parser.add_argument("--adaptation", default="espeak", help='"none" for the model as shipped')
    parser.add_argument("--tune", action="store_true")
    args = parser.parse_args(argv)
    language = english()
    if args.engine == "pocketsphinx":
        from speech.engines.pocketsphinx_engine import PocketsphinxRecognizer

        adaptation = None if args.adaptation == "none" else args.adaptation
        # No utterance blanked for being unsure: the scores (at the threshold, above it) stay
        # the same, and "heard right, sure or unsure" counts every command the grammar got.
        recognizer = PocketsphinxRecognizer(language, adaptation=adaptation, reject_below=0.0)
        recognizer.open()
        took = []
        for names in (["Anna"], ["Anna", "Robert"], []):
            started = time.perf_counter()
            recognizer.set_language(english(names))
            took.append(time.perf_counter() - started)
        recognizer.set_language(language)
        print(f"set_language: {1000 * np.median(took):.0f} ms (median of 3)")
        if args.tune:
            tune(recognizer, manifest_of("dev"), args.step)
            return 0
    else:
        recognizer = make_recognizer(args.engine, language)
    for name in args.set or ("dev", "synthetic", "real"):
        manifest = manifest_of(name)
        if not manifest.is_file():
            print(f"{name}: skipped, {manifest} is missing")
            continue
        with tempfile.TemporaryDirectory() as folder:
            scores = evaluate(subset(manifest, args.step, Path(folder)), recognizer, language)
        target = TARGETS[name]
        false_share = scores.false_commands / max(1, scores.non_commands)
        print(f"{name} ({scores.utterances} utterances, every {args.step}th, {args.engine}):")
        wanted = target["intent_accuracy"]
        print(
            f"  intent_accuracy {scores.intent_accuracy:.3f} of {scores.commands} commands"
            f"  target >= {wanted}  ratio {scores.intent_accuracy / wanted:.2f}"
        )
        print(
            f"  heard right, sure or unsure {scores.heard_right}/{scores.commands}"
            " (the most a lower threshold could accept)"
        )
        print(
            f"  false_commands  {scores.false_commands}/{scores.non_commands} = {false_share:.3f}"
            f"  target <= {target['false_share']}"
        )
        print(f"  rtf             {scores.rtf:.3f}  target <= 0.2  ratio {scores.rtf / 0.2:.2f}")
        print(f"  latency_ms_p95  {scores.latency_ms_p95:.0f}  target <= 300")
        print(f"  baseline: {BASELINE}")
        for error in scores.errors[:15]:
            print(f"    {error}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
