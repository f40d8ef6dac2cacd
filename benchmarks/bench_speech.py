"""Speech benchmark: intent accuracy, false commands, real-time factor and latency (issue 6).

Runs a recogniser over the shared synthetic and real manifests and prints each figure with
its target and the issue's baseline. Usage:

    python benchmarks/bench_speech.py [--engine pocketsphinx] [--step N] [--set synthetic|real]

`--step N` scores every N-th file only (quicker, less exact). rtf is decoder CPU time per
second of audio (one core); latency is wall time from the last audio chunk to the result,
so on a busy machine it includes waiting for a core.
"""

from __future__ import annotations

import argparse
import csv
import sys
import tempfile
from pathlib import Path

from speech.commands import english
from speech.engines import make_recognizer
from speech.evaluate import evaluate

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "speech"
TARGETS = {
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", default="pocketsphinx")
    parser.add_argument("--step", type=int, default=1)
    parser.add_argument("--set", choices=("synthetic", "real"), action="append")
    args = parser.parse_args(argv)
    language = english()
    recognizer = make_recognizer(args.engine, language)
    for name in args.set or ("synthetic", "real"):
        manifest = DATA / name / "manifest.csv"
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
