"""Speech decoding as a load beside the follow loop: does Whisper cost vision its frames?

`DecodeEvery` decodes one spoken command every `every_s` seconds with the default English
recogniser (the model loaded before the measurement starts, as in a session), and reports
how long each decode took: the pipeline benchmark runs it alongside the 30 Hz loop.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from speech.audio import SAMPLE_RATE, chunks, read_wav, resample, to_int16
from speech.commands import english
from speech.engines import EngineError, make_recognizer, understand


def command_audio(wav: str | None = None, text: str = "look left") -> np.ndarray:
    """`wav`'s samples, else `text` said by espeak-ng; EngineError says when neither is there."""
    if wav:
        return read_wav(wav)
    from hardware.protocols import DeviceError
    from hardware.speaker import synthesize

    try:
        samples, rate = synthesize(text, "en", 160)
    except DeviceError as error:
        raise EngineError(f"no command to decode: {error}; give one with --speech-wav") from None
    speech = to_int16(resample(samples / 32768.0, rate, SAMPLE_RATE))
    silence = np.zeros(SAMPLE_RATE // 4, np.int16)
    return np.concatenate([silence, speech, silence])


class DecodeEvery:
    """Decodes `samples` every `every_s` seconds until told to stop; figures of the decodes."""

    def __init__(self, samples: np.ndarray, every_s: float = 2.0, engine: str = "auto"):
        self.samples = samples
        self.every_s = every_s
        self.language = english()
        self.recognizer = make_recognizer(engine, self.language)

    def __call__(self, stop: threading.Event) -> dict:
        took, heard = [], []
        next_t = time.monotonic()
        while not stop.is_set():
            started = time.perf_counter()
            utterance = self.recognizer.decode(chunks(self.samples))
            took.append(1000.0 * (time.perf_counter() - started))
            intent = understand(utterance, self.language, getattr(self.recognizer, "threshold", 0))
            heard.append(intent.name if intent else "")
            next_t += self.every_s
            stop.wait(max(next_t - time.monotonic(), 0.0))
        return {
            "speech_engine": self.recognizer.name,
            "decodes": len(took),
            "decode_ms_p50": round(float(np.percentile(took, 50)), 1) if took else None,
            "decode_ms_p95": round(float(np.percentile(took, 95)), 1) if took else None,
            "heard": sorted(set(heard)),
        }
