"""Speech benchmark: intent accuracy, false commands, real-time factor and latency (issues 6, 12).

Runs each engine, as shipped (default configuration, no adaptation to the test voices), over
the tuning set (`speech_devset.py`, built on first use) and the shared synthetic and real
manifests, side by side in one run, and prints each figure with its target. The real set is
also reported in two halves split by speaker (A, B). `--tune-whisper` chooses Whisper's
`ONE_WORD_MARGIN` on the tuning set and half A of the real set: the most commands right
less false ones, at <= 1 % false commands on each.
`--tune` chooses pocketsphinx's confidence curve on the tuning set only (mismatch cost and
centre: the most commands right at <= 2 % false; scale: a logistic fit) and prints how
accuracy and false commands trade along it: that choice, never the shared sets, is where
`PHONE_MISMATCH_COST`, `LLR_CENTER` and `LLR_SCALE` came from. Usage:

    python benchmarks/bench_speech.py [--engine whisper --engine pocketsphinx] [--step N]
        [--set dev|synthetic|real] [--adaptation none|espeak] [--tune] [--tune-whisper]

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
from speech.engines import make_recognizer, understand
from speech.evaluate import evaluate, read_manifest, same_intent

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speech_devset import DEFAULT_OUT, build  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "speech"
TARGETS = {  # issue 12's targets
    "dev": {"intent_accuracy": 0.97, "false_share": 0.01},
    "synthetic": {"intent_accuracy": 0.97, "false_share": 0.01},
    "real": {"intent_accuracy": 0.95, "false_share": 0.01},
}
RTF_TARGET, LATENCY_TARGET_MS = 0.3, 300


def write_manifest(rows: list[dict], manifest: Path, out: Path) -> Path:
    """`rows` of `manifest` as a manifest at `out` whose files name the originals."""
    with out.open("w", encoding="utf-8", newline="") as file:
        writer = csv.DictWriter(file, ["file", "transcript"], extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {"file": str(manifest.parent / row["file"]), "transcript": row["transcript"]}
            )
    return out


def subset(manifest: Path, step: int, folder: Path) -> Path:
    """A manifest of every `step`-th row, next to the original's files."""
    if step == 1:
        return manifest
    rows = list(csv.DictReader(manifest.open(encoding="utf-8")))[::step]
    return write_manifest(rows, manifest, folder / f"{manifest.parent.name}.csv")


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


def speaker_halves(manifest: Path, folder: Path) -> list[tuple[str, Path]]:
    """The real set in two halves by speaker (alternate speakers in sorted order: A, B)."""
    rows = list(csv.DictReader(manifest.open(encoding="utf-8")))
    speakers = sorted({row.get("speaker", "") for row in rows})
    halves = []
    for name, parity in (("A", 0), ("B", 1)):
        keep = {sp for i, sp in enumerate(speakers) if i % 2 == parity}
        half = [row for row in rows if row.get("speaker", "") in keep]
        halves.append((f"real {name}", write_manifest(half, manifest, folder / f"real_{name}.csv")))
    return halves


def tune_whisper(recognizer, step: int) -> None:
    """Choose Whisper's one-word margin on data of our own: the tuning set and half A of the
    real set (by speaker). The most commands right less commands taken falsely, with <= 1 %
    false commands on each. SNAP_DISTANCE 0.25 and CONFIDENCE_THRESHOLD 0.5 were chosen the
    same way (snap 0-0.35 and threshold 0.3-0.7 on a grid) before the margin existed."""
    language = english()
    recognizer.one_word_margin = float("inf")  # measure the margin, never veto
    decoded = {}
    with tempfile.TemporaryDirectory() as folder:
        sets = {"dev": manifest_of("dev")}
        real = manifest_of("real")
        if real.is_file():
            sets["real A"] = speaker_halves(real, Path(folder))[0][1]
        for name, manifest in sets.items():
            decoded[name] = []
            for file, transcript in read_manifest(manifest)[::step]:
                heard = recognizer.decode(chunks(read_wav(file)))
                got = understand(heard, language, recognizer.threshold)
                expected = language.parse(transcript)
                decoded[name].append((expected, got, recognizer.last_.get("margin")))
    grid = []
    for limit in (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, float("inf")):
        row = [limit]
        for rows in decoded.values():
            right = false = 0
            for expected, got, margin in rows:
                if margin is not None and margin > limit:
                    got = None
                right += expected is not None and same_intent(got, expected)
                false += expected is None and got is not None
            row += [right, false]
        grid.append(tuple(row))
    sizes = {
        name: (sum(e is not None for e, _, _ in rows), len(rows)) for name, rows in decoded.items()
    }
    print(f"tuning Whisper's one-word margin on {sizes} (commands, utterances):")
    print("  margin  " + "  ".join(f"{k} right  false" for k in decoded))
    for limit, *counts in grid:
        print(f"  {limit:6}  " + "  ".join(f"{c:5}" for c in counts))
    allowed = [
        g
        for g in grid
        if all(g[2 + 2 * i] <= 0.01 * (n - c) for i, (c, n) in enumerate(sizes.values()))
    ]
    # commands right less false ones; among equals the fewest false, then the largest margin
    best = max(allowed, key=lambda g: (sum(g[1::2]) - sum(g[2::2]), -sum(g[2::2]), g[0]))
    print(f"  chosen: ONE_WORD_MARGIN {best[0]}")


def report(name: str, manifest: Path, recognizer, engine: str, step: int) -> None:
    language = english()
    with tempfile.TemporaryDirectory() as folder:
        scores = evaluate(subset(manifest, step, Path(folder)), recognizer, language)
    target = TARGETS[name.split()[0]]
    false_share = scores.false_commands / max(1, scores.non_commands)
    print(f"{name} ({scores.utterances} utterances, every {step}th, {engine}):")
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
    print(
        f"  rtf             {scores.rtf:.3f}  target <= {RTF_TARGET}"
        f"  ratio {scores.rtf / RTF_TARGET:.2f}"
    )
    print(f"  latency_ms_p95  {scores.latency_ms_p95:.0f}  target <= {LATENCY_TARGET_MS}")
    for error in scores.errors[:15]:
        print(f"    {error}")
    sys.stdout.flush()


def latency_parts(recognizer, manifest: Path, count: int = 40) -> None:
    """What bounds Whisper's latency: encoder and decoder time, median of `count` files."""
    rows = read_manifest(manifest)
    encode, decode = [], []
    for file, _ in rows[:: max(1, len(rows) // count)]:
        samples = read_wav(file)
        started = time.perf_counter()
        states, seconds = recognizer.encoded(samples)
        encoded = time.perf_counter()
        recognizer.prompted(states, seconds)
        encode.append(encoded - started)
        decode.append(time.perf_counter() - encoded)
    print(
        f"  latency bound by: encoder {1000 * np.median(encode):.0f} ms (utterance + 1.5 s),"
        f" prompted beam-5 decoding {1000 * np.median(decode):.0f} ms (10 s context);"
        f" a one-word command adds a free decoding; {recognizer.threads} thread(s)"
    )


def open_engine(engine: str, adaptation: str):
    """The engine as shipped; pocketsphinx also prints set_language's time."""
    language = english()
    if engine != "pocketsphinx":
        started = time.perf_counter()
        recognizer = make_recognizer(engine, language)
        print(f"{engine}: opened in {time.perf_counter() - started:.1f} s")
        return recognizer
    from speech.engines.pocketsphinx_engine import PocketsphinxRecognizer

    # No utterance blanked for being unsure: the scores (at the threshold, above it) stay
    # the same, and "heard right, sure or unsure" counts every command the grammar got.
    recognizer = PocketsphinxRecognizer(
        language, adaptation=None if adaptation == "none" else adaptation, reject_below=0.0
    )
    recognizer.open()
    took = []
    for names in (["Anna"], ["Anna", "Robert"], []):
        started = time.perf_counter()
        recognizer.set_language(english(names))
        took.append(time.perf_counter() - started)
    recognizer.set_language(language)
    print(
        f"pocketsphinx ({adaptation}): set_language {1000 * np.median(took):.0f} ms (median of 3)"
    )
    return recognizer


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", action="append", help="default: whisper and pocketsphinx")
    parser.add_argument("--step", type=int, default=1)
    parser.add_argument("--set", choices=("dev", "synthetic", "real"), action="append")
    parser.add_argument("--adaptation", default="none", help='pocketsphinx: "none" as shipped')
    parser.add_argument("--tune", action="store_true", help="pocketsphinx's confidence curve")
    parser.add_argument("--tune-whisper", action="store_true")
    args = parser.parse_args(argv)
    if args.tune:
        tune(open_engine("pocketsphinx", args.adaptation), manifest_of("dev"), args.step)
        return 0
    if args.tune_whisper:
        tune_whisper(open_engine("whisper", "none"), args.step)
        return 0
    for engine in args.engine or ("whisper", "pocketsphinx"):
        recognizer = open_engine(engine, args.adaptation)
        for name in args.set or ("dev", "synthetic", "real"):
            manifest = manifest_of(name)
            if not manifest.is_file():
                print(f"{name}: skipped, {manifest} is missing")
                continue
            report(name, manifest, recognizer, engine, args.step)
            if engine == "whisper" and name == "synthetic":
                latency_parts(recognizer, manifest)
            if name == "real" and args.step == 1:
                with tempfile.TemporaryDirectory() as folder:
                    for half, path in speaker_halves(manifest, Path(folder)):
                        report(half, path, recognizer, engine, 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
