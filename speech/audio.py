"""Audio for the recognisers: WAV files as 16 kHz mono int16, and endpointing of a stream.

Every recogniser here takes 16 kHz mono 16-bit samples (`SAMPLE_RATE`). `read_wav` converts
what it can (down-mixes channels, resamples, widens 8/24/32-bit PCM) and raises `AudioError`,
naming the file, for what it cannot. `Endpointer` cuts a continuous stream into utterances
by energy against a tracked noise floor, so nobody has to push a button or teach it in.
"""

from __future__ import annotations

import os
import wave
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import numpy as np

SAMPLE_RATE = 16000
FRAME = 480  # 30 ms at 16 kHz: the endpointer's step


class AudioError(ValueError):
    """Audio that cannot be used; the message names the input and what is wrong with it."""


# What a WAV header may claim before anything is read: a header is a few bytes anyone can
# write, and 1 Hz resampled to 16 kHz, or a billion frames, would be gigabytes.
MIN_RATE, MAX_RATE = 1000, 384000
MAX_CHANNELS = 8
MAX_SECONDS = 3600
_UNKNOWN_LENGTH = 0xFFFFFFFF  # the data size a streaming writer leaves in the header
_CONVERT = "convert it with: sox IN -r 16000 -c 1 -b 16 -e signed-integer OUT.wav"


def read_wav(path: str | Path) -> np.ndarray:
    """The samples of a PCM WAV file as 16 kHz mono int16, converted if needed; the header
    is checked (rate, channels, sample width, length against the file's size) first."""
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise AudioError(f"audio file {name!r} does not exist or is not a file")
    if path.stat().st_size == 0:
        raise AudioError(f"audio file {name!r} is empty")
    try:
        with path.open("rb") as file, wave.open(file, "rb") as wav:
            channels, width, rate = wav.getnchannels(), wav.getsampwidth(), wav.getframerate()
            _check_format(name, channels, width, rate)
            frames = wav.getnframes()
            # wave.open stops at the start of the samples: what follows is all there is
            held = (os.fstat(file.fileno()).st_size - file.tell()) // (channels * width)
            if frames == _UNKNOWN_LENGTH // (channels * width):
                frames = held  # written to a pipe, the length could not be filled in
            if frames > held:
                raise AudioError(
                    f"audio file {name!r} is truncated: the header promises {frames} frames, "
                    f"the file holds {held}"
                )
            if frames > MAX_SECONDS * rate:
                raise AudioError(
                    f"audio file {name!r} lasts {frames / rate:.0f} s; "
                    f"at most {MAX_SECONDS} s are read"
                )
            raw = wav.readframes(frames)
    except (wave.Error, EOFError) as error:
        raise AudioError(
            f"audio file {name!r} is not a PCM WAV file ({error}); {_CONVERT}"
        ) from None
    if not raw:
        raise AudioError(f"audio file {name!r} holds no samples")
    samples = _pcm_to_float(raw, width).reshape(-1, channels).mean(axis=1)
    return to_int16(resample(samples, rate, SAMPLE_RATE))


def _check_format(name: str, channels: int, width: int, rate: int) -> None:
    """AudioError for a format read_wav does not convert (wave.open itself refuses 0
    channels and 0-byte samples)."""
    if not MIN_RATE <= rate <= MAX_RATE:
        raise AudioError(
            f"audio file {name!r} claims {rate} Hz; only {MIN_RATE} to {MAX_RATE} Hz is read; "
            f"{_CONVERT}"
        )
    if channels > MAX_CHANNELS:
        raise AudioError(
            f"audio file {name!r} claims {channels} channels; at most {MAX_CHANNELS} are read"
        )
    if width > 4:
        raise AudioError(
            f"audio file {name!r} has {8 * width}-bit samples; only 8-32 bit PCM is read"
        )


def _pcm_to_float(raw: bytes, width: int) -> np.ndarray:
    """PCM bytes (whole frames of `width`-byte samples, 1 to 4) as floats in [-1, 1]."""
    if width == 1:  # 8-bit WAV is unsigned
        return (np.frombuffer(raw, np.uint8).astype(np.float64) - 128.0) / 128.0
    if width == 2:
        return np.frombuffer(raw, "<i2").astype(np.float64) / 32768.0
    if width == 3:
        bytes3 = np.frombuffer(raw, np.uint8).reshape(-1, 3).astype(np.int32)
        value = bytes3[:, 0] | (bytes3[:, 1] << 8) | (bytes3[:, 2] << 16)
        return np.where(value >= 1 << 23, value - (1 << 24), value) / float(1 << 23)
    return np.frombuffer(raw, "<i4").astype(np.float64) / float(1 << 31)


def resample(samples: np.ndarray, rate: int, target: int = SAMPLE_RATE) -> np.ndarray:
    """`samples` at `rate` Hz resampled to `target` Hz (polyphase, anti-aliased)."""
    if rate == target:
        return samples
    if rate <= 0:
        raise AudioError(f"sample rate {rate} Hz is not a rate")
    from scipy.signal import resample_poly

    common = gcd(rate, target)
    return resample_poly(samples, target // common, rate // common)


def to_int16(samples: np.ndarray) -> np.ndarray:
    """Floats in [-1, 1] as int16, clipped rather than wrapped."""
    return np.clip(np.round(samples * 32768.0), -32768, 32767).astype(np.int16)


def chunks(samples: np.ndarray, size: int = 1600) -> Iterator[np.ndarray]:
    """`samples` in pieces of `size` (100 ms by default), as a microphone would deliver them."""
    for i in range(0, len(samples), size):
        yield samples[i : i + size]


@dataclass(frozen=True)
class Segment:
    """One stretch of speech: its samples and its start and end in seconds of the stream."""

    samples: np.ndarray
    start: float
    end: float


class Endpointer:
    """Finds utterances in a stream: speech is energy well above the running noise floor.

    A segment starts after `onset_s` of loud frames (with `preroll_s` of audio before it, so
    the first consonant is kept) and ends after `hangover_s` of quiet ones; longer than
    `max_s` it is cut. `muted()` true (e.g. while Eva speaks) drops the audio and any
    segment in progress, so Eva does not hear herself.
    """

    def __init__(
        self,
        threshold_db: float = 12.0,
        onset_s: float = 0.09,
        hangover_s: float = 0.3,
        preroll_s: float = 0.2,
        max_s: float = 8.0,
        min_level: float = 50.0,
        muted: Callable[[], bool] | None = None,
    ) -> None:
        self.threshold_db = threshold_db
        self.onset_s = onset_s
        self.hangover_s = hangover_s
        self.preroll_s = preroll_s
        self.max_s = max_s
        self.min_level = min_level
        self.muted = muted

    def segments(self, stream: Iterable[np.ndarray]) -> Iterator[Segment]:
        """The speech segments of `stream` (int16 chunks of any size at 16 kHz), in order."""
        ratio = 10.0 ** (self.threshold_db / 20.0)
        onset = max(1, round(self.onset_s * SAMPLE_RATE / FRAME))
        hangover = max(1, round(self.hangover_s * SAMPLE_RATE / FRAME))
        preroll: deque[np.ndarray] = deque(
            maxlen=max(1, round(self.preroll_s * SAMPLE_RATE / FRAME))
        )
        max_frames = round(self.max_s * SAMPLE_RATE / FRAME)
        floor: float | None = None
        speech: list[np.ndarray] = []  # frames of the segment in progress
        loud = quiet = 0
        n = 0  # frames seen
        start = 0
        for frame in _frames(stream):
            n += 1
            if self.muted is not None and self.muted():
                speech, loud, quiet = [], 0, 0
                preroll.clear()
                continue
            level = float(np.sqrt(np.mean(frame.astype(np.float64) ** 2)))
            # The floor follows quiet frames quickly and loud ones slowly, so it tracks noise.
            if floor is None:
                floor = max(level, self.min_level)
            rate = 0.05 if level < floor * ratio else 0.002
            floor = max(self.min_level, (1 - rate) * floor + rate * level)
            is_loud = level > floor * ratio
            if not speech:
                preroll.append(frame)
                loud = loud + 1 if is_loud else 0
                if loud >= onset:
                    speech = list(preroll)
                    start = n - len(speech)
                    preroll.clear()
                    quiet = 0
                continue
            speech.append(frame)
            quiet = 0 if is_loud else quiet + 1
            if quiet >= hangover or len(speech) >= max_frames:
                # Keep the speech and a little of the silence after it, as recognisers like.
                kept = speech[: len(speech) - max(0, quiet - 3)]
                yield _segment(kept, start)
                speech, loud = [], 0
        if speech:
            yield _segment(speech, start)


def _segment(frames: list[np.ndarray], start: int) -> Segment:
    return Segment(
        np.concatenate(frames),
        start * FRAME / SAMPLE_RATE,
        (start + len(frames)) * FRAME / SAMPLE_RATE,
    )


def _frames(stream: Iterable[np.ndarray]) -> Iterator[np.ndarray]:
    """`stream` re-cut into frames of `FRAME` samples (a short last one is dropped)."""
    pending = np.zeros(0, np.int16)
    for chunk in stream:
        pending = np.concatenate([pending, np.asarray(chunk, np.int16).reshape(-1)])
        while len(pending) >= FRAME:
            yield pending[:FRAME]
            pending = pending[FRAME:]
