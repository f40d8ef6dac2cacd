"""Trains the Gaussian means that adapt pocketsphinx's en-us model to espeak-ng speech.

The wheel's acoustic model was trained on human voices; espeak-ng's formant synthesis is far
from them, so the demo (which speaks through espeak-ng) and the synthetic test set are
misheard. MAP adaptation of the model's means, on speech synthesized here (voices disjoint
from the shared test set's and from the tuning set's, see `speech_devset.py`), moves its
Gaussians towards it. (A global MLLR transform was tried first: on the tuning set it helped
half as much.) The means file ships as `speech/engines/espeak_means` and is used by
`PocketsphinxRecognizer(adaptation="espeak")`; the wheel's other model files stay.

Needs the Debian packages sphinxtrain, sphinxbase-utils and pocketsphinx (for `bw`,
`map_adapt`, `sphinx_fe` and `pocketsphinx_mdef_convert`). Usage:

    python benchmarks/speech_adapt.py [--work DIR] [--out FILE]
"""

from __future__ import annotations

import argparse
import shutil
import struct
import subprocess
import sys
import tempfile
import wave
from pathlib import Path

import numpy as np

from speech.commands import COMMON_NAMES, english
from speech.engines.pocketsphinx_engine import ADAPTATIONS, model_dir

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speech_devset import noise, synthesize  # noqa: E402

from speech.audio import SAMPLE_RATE, to_int16  # noqa: E402

SPHINXTRAIN = Path("/usr/lib/sphinxtrain")
VOICES = (
    "en-gb-x-gbclan",
    "en-gb-x-gbcwmd",
    "en+m2",
    "en+m4",
    "en+f4",
    "en-us+m6",
    "en+klatt2",
    "en-us+f1",
    "en+m1",
    "en-gb+f5",
)
RATES = (125, 150, 170, 200)
SENTENCES = (
    "the quick brown fox jumps over the lazy dog",
    "please put the red box on the kitchen table",
    "we will meet again next monday at nine",
    "my sister bought a new car last year",
    "can you tell me where the station is",
    "it was a cold and windy night",
    "he likes to read books about history",
    "turn left at the second traffic light",
    "the children played in the garden all day",
    "i have never seen such a big dog",
    "she answered the phone after three rings",
    "our team won the game by two points",
    "the water in the lake is very clear",
    "thank you very much for your help",
    "they are going to visit their parents",
    "this room needs more light",
    "look at the birds on the roof",
    "there is a small shop around the corner",
    "the meeting starts in ten minutes",
    "do not forget to close the door",
)


def corpus(rng: np.random.Generator, n: int) -> list[str]:
    """`n` texts: command phrases of every intent (with names) and everyday sentences."""
    phrases = list(english().for_recognition(COMMON_NAMES).phrases())
    texts = [phrases[i] for i in rng.choice(len(phrases), n - len(SENTENCES) * 2, replace=False)]
    return texts + list(SENTENCES) * 2


def mixture_weights(sendump: Path, out: Path) -> None:
    """Expand the wheel's quantised `sendump` into the `mixture_weights` file bw reads."""
    data = sendump.read_bytes()
    pos = 0

    def string() -> bytes | None:
        nonlocal pos
        (size,) = struct.unpack_from("<I", data, pos)
        pos += 4
        if size == 0:
            return None
        text = data[pos : pos + size - 1]
        pos += size
        return text

    string()  # title
    header = {}
    while (line := string()) is not None:
        key, *value = line.decode(errors="replace").split()
        if value and value[0].isdigit():
            header[key] = int(value[0])
    # Without clusters the sizes follow the header: codewords (densities), then senones.
    densities, senones = struct.unpack_from("<II", data, pos)
    pos += 8
    features, shift = header["feature_count"], header.get("mixw_shift", 10)
    weights = np.empty((senones, features, densities), np.float32)
    for f in range(features):
        for d in range(densities):
            quantised = np.frombuffer(data, np.uint8, senones, pos).astype(np.int64) << shift
            pos += senones
            weights[:, f, d] = np.power(1.0001, -quantised)
    head = b"s3\nversion 1.0\n"
    pad = (4 - (len(head) + len(b"endhdr\n")) % 4) % 4
    with out.open("wb") as file:
        file.write(head + b" " * pad + b"endhdr\n" + struct.pack("=i", 0x11223344))
        file.write(struct.pack("=IIII", senones, features, densities, weights.size))
        weights.tofile(file)


def train(work: Path, out: Path, seed: int = 16, n: int = 360) -> Path:
    """Synthesize the adaptation set in `work`, run bw and map_adapt, write the means to `out`."""
    for tool in ("sphinx_fe", "pocketsphinx_mdef_convert"):
        if shutil.which(tool) is None:
            raise RuntimeError(f"{tool} is missing: apt-get install sphinxbase-utils pocketsphinx")
    if not (SPHINXTRAIN / "bw").is_file():
        raise RuntimeError("sphinxtrain is missing: apt-get install sphinxtrain")
    rng = np.random.default_rng(seed)
    wavs = work / "wav"
    wavs.mkdir(parents=True, exist_ok=True)
    folder = Path(model_dir())
    hmm = work / "hmm"
    shutil.copytree(folder / "en-us", hmm, dirs_exist_ok=True)
    mixture_weights(hmm / "sendump", hmm / "mixture_weights")
    subprocess.run(
        ["pocketsphinx_mdef_convert", "-text", str(hmm / "mdef"), str(hmm / "mdef.txt")],
        check=True,
        capture_output=True,
    )
    ids, transcripts = [], []
    for i, text in enumerate(corpus(rng, n)):
        voice = VOICES[rng.integers(len(VOICES))]
        speech = synthesize(text, voice, int(RATES[rng.integers(len(RATES))]), work)
        pad = np.zeros(int(0.25 * SAMPLE_RATE))
        signal = np.concatenate([pad, speech, pad])
        rms = np.sqrt(np.mean(speech[np.abs(speech) > 1e-4] ** 2))
        kind, snr = ("white", "pink")[i % 2], rng.uniform(15, 45)
        signal = signal + noise(kind, len(signal), rng) * rms / 10 ** (snr / 20)
        name = f"a{i:04d}"
        with wave.open(str(wavs / f"{name}.wav"), "wb") as file:
            file.setnchannels(1)
            file.setsampwidth(2)
            file.setframerate(SAMPLE_RATE)
            file.writeframes(to_int16(signal * 0.7 / np.abs(signal).max()).tobytes())
        ids.append(name)
        transcripts.append(f"<s> {text} </s> ({name})")
    (work / "ids").write_text("\n".join(ids) + "\n")
    (work / "transcription").write_text("\n".join(transcripts) + "\n")
    run = lambda *args: subprocess.run(args, check=True, capture_output=True)  # noqa: E731
    run(
        "sphinx_fe", "-argfile", str(hmm / "feat.params"), "-samprate", str(SAMPLE_RATE),
        "-c", str(work / "ids"), "-di", str(wavs), "-do", str(wavs), "-ei", "wav", "-eo", "mfc",
        "-mswav", "yes",
    )  # fmt: skip
    accum = work / "accum"
    accum.mkdir(exist_ok=True)
    run(
        str(SPHINXTRAIN / "bw"), "-hmmdir", str(hmm), "-moddeffn", str(hmm / "mdef.txt"),
        "-ts2cbfn", ".ptm.", "-feat", "1s_c_d_dd", "-svspec", "0-12/13-25/26-38",
        "-cmn", "batch", "-agc", "none", "-dictfn", str(folder / "cmudict-en-us.dict"),
        "-fdictfn", str(hmm / "noisedict"), "-ctlfn", str(work / "ids"),
        "-lsnfn", str(work / "transcription"), "-cepdir", str(wavs), "-cepext", "mfc",
        "-accumdir", str(accum),
    )  # fmt: skip
    mapped = work / "map"
    mapped.mkdir(exist_ok=True)
    run(
        str(SPHINXTRAIN / "map_adapt"), "-moddeffn", str(hmm / "mdef.txt"), "-ts2cbfn", ".ptm.",
        "-meanfn", str(hmm / "means"), "-varfn", str(hmm / "variances"),
        "-mixwfn", str(hmm / "mixture_weights"), "-tmatfn", str(hmm / "transition_matrices"),
        "-accumdir", str(accum), "-mapmeanfn", str(mapped / "means"),
        "-mapvarfn", str(mapped / "variances"), "-mapmixwfn", str(mapped / "mixture_weights"),
        "-maptmatfn", str(mapped / "transition_matrices"),
    )  # fmt: skip
    # Only the means are kept: the wheel's quantised mixture weights stay small and as shipped.
    shutil.copyfile(mapped / "means", out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=ADAPTATIONS["espeak"])
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        print(train(args.work or Path(tmp), args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
