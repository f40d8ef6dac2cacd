"""Builds the speech tuning set: espeak-ng commands and non-commands unlike the shared test sets.

The recogniser's settings are tuned on this set only, never on the shared manifests. It uses
other voices (accents and voice variants), other speaking rates, other phrasings of the
commands, other non-command words and sentences, and other noise (pink and white at several
levels, a microphone-like floor instead of digital silence) than
`shared/data/speech/synthetic`. It is deterministic for a seed. Usage:

    python benchmarks/speech_devset.py [--out DIR] [--seed N]

writes DIR/manifest.csv (`file,transcript,voice,rate,noise`) and the WAV files beside it.
"""

from __future__ import annotations

import argparse
import csv
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from speech.audio import SAMPLE_RATE, read_wav, to_int16

DEFAULT_OUT = Path(tempfile.gettempdir()) / "eva-speech-dev"
VOICES = (
    "en-gb-x-rp",
    "en-us+m3",
    "en+f2",
    "en-029",
    "en-us-nyc",
    "en-gb-scotland+f4",
    "en-us+klatt",
    "en+m5",
)
RATES = (130, 160, 190)

# Commands in phrasings of their own: the shared set says "follow me", this one "follow me
# please", "eva stop", "look straight ahead"... Short words that are whole commands recur,
# since a user says them so.
COMMANDS = (
    "stop",
    "halt",
    "hello",
    "hi eva",
    "hello there",
    "good morning",
    "good evening eva",
    "how are you doing",
    "how is it going",
    "follow",
    "follow me please",
    "start following me",
    "track me",
    "eva stop",
    "stop it",
    "stop now",
    "stop tracking",
    "that is enough",
    "look left",
    "look right",
    "look up",
    "look down",
    "look straight ahead",
    "look forward",
    "go to sleep",
    "sleep now",
    "bye bye",
    "see you later",
    "good night",
    "goodbye eva",
    "learn a new person",
    "learn the person peter",
    "my name is sarah",
    "remember my face",
    "who am i",
    "what is my name",
    "do you know me",
    "what is that",
    "classify the object",
    "what do you see",
    "find the apple",
    "find my cup",
    "search for the bottle",
    "find a horse",
    "search the microphone",
    "find the plane",
    "great job",
    "nice job",
    "well done",
    "again",
    "say that again",
    "repeat that",
    "pardon",
    "please follow me",
    "hey eva look left",
)

# No commands: lone words of the command vocabulary (the hard case: they fit a piece of a
# command), other everyday words, numbers, and sentences of other assistants' domains.
NON_COMMANDS = (
    "learn",
    "person",
    "object",
    "classify",
    "remember",
    "track",
    "morning",
    "great",
    "nice",
    "night",
    "see",
    "what",
    "this",
    "name",
    "face",
    "left",
    "right",
    "up",
    "down",
    "forward",
    "cup",
    "bottle",
    "horse",
    "plane",
    "microphone",
    "please",
    "doing",
    "following",
    "there",
    "water",
    "table",
    "window",
    "green",
    "music",
    "coffee",
    "monday",
    "twelve",
    "hundred",
    "thirty",
    "fifteen",
    "maybe",
    "sorry",
    "thanks",
    "okay",
    "listen",
    "open",
    "close",
    "tomorrow",
    "kitchen",
    "open the window",
    "where are my keys",
    "the weather is nice today",
    "i would like a cup of coffee",
    "can you hear me",
    "this is only a test",
    "play some music",
    "call my mother",
    "the train leaves at noon",
    "how much is it",
    "she went to the market",
    "put it on the table",
    "it is raining again outside",
    "we need more milk",
    "what a lovely garden",
)


def synthesize(text: str, voice: str, rate: int, folder: Path) -> np.ndarray:
    """espeak-ng's rendering of `text` at 16 kHz, as floats in [-1, 1]."""
    path = folder / "raw.wav"
    subprocess.run(
        ["espeak-ng", "-v", voice, "-s", str(rate), "-w", str(path), text],
        check=True,
        capture_output=True,
    )
    return read_wav(path) / 32768.0


def noise(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """Unit-RMS noise: "white" or "pink" (1/f, made by shaping white noise's spectrum)."""
    white = rng.normal(0.0, 1.0, n)
    if kind == "white":
        return white
    spectrum = np.fft.rfft(white)
    spectrum[1:] /= np.sqrt(np.arange(1, len(spectrum)))
    pink = np.fft.irfft(spectrum, n)
    return pink / np.sqrt(np.mean(pink**2))


# (name, kind, SNR dB): the floor is a quiet microphone; the others are noisy rooms.
CONDITIONS = (("floor", "white", 45.0), ("white25", "white", 25.0), ("pink15", "pink", 15.0))


def render(
    speech: np.ndarray, condition: tuple[str, str, float], rng: np.random.Generator
) -> np.ndarray:
    """`speech` padded by 0.1-0.5 s each side, with noise at the condition's SNR."""
    _, kind, snr_db = condition
    pad = [np.zeros(int(rng.uniform(0.1, 0.5) * SAMPLE_RATE)) for _ in range(2)]
    rms = np.sqrt(np.mean(speech[np.abs(speech) > 1e-4] ** 2))
    signal = np.concatenate([pad[0], speech, pad[1]])
    signal = signal + noise(kind, len(signal), rng) * rms / 10 ** (snr_db / 20)
    return signal * rng.uniform(0.5, 1.0) / max(1e-9, np.abs(signal).max())


def build(out: Path = DEFAULT_OUT, seed: int = 6, per_phrase: int = 3) -> Path:
    """Write the set to `out` (each phrase `per_phrase` times: random voice, rate, noise)."""
    if shutil.which("espeak-ng") is None:
        raise RuntimeError("espeak-ng is not installed (apt-get install espeak-ng)")
    import wave

    rng = np.random.default_rng(seed)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for text in COMMANDS + NON_COMMANDS:
            for take in range(per_phrase):
                voice = VOICES[rng.integers(len(VOICES))]
                rate = int(RATES[rng.integers(len(RATES))])
                condition = CONDITIONS[take % len(CONDITIONS)]
                samples = to_int16(render(synthesize(text, voice, rate, Path(tmp)), condition, rng))
                name = f"{text.replace(' ', '-')}__{voice}__r{rate}__{condition[0]}.wav"
                with wave.open(str(out / name), "wb") as wav:
                    wav.setnchannels(1)
                    wav.setsampwidth(2)
                    wav.setframerate(SAMPLE_RATE)
                    wav.writeframes(samples.tobytes())
                rows.append((name, text.upper(), voice, rate, condition[0]))
    manifest = out / "manifest.csv"
    with manifest.open("w", encoding="utf-8", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["file", "transcript", "voice", "rate", "noise"])
        writer.writerows(rows)
    return manifest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--seed", type=int, default=6)
    args = parser.parse_args(argv)
    print(build(args.out, args.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
