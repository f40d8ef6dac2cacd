"""The microphone through sounddevice (PortAudio): 16 kHz mono int16, device by name or index.

sounddevice is imported when a microphone is opened, so machines without PortAudio run
everything else. Failures become `DeviceError("microphone", ...)` saying what to do.
"""

from __future__ import annotations

import queue
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from hardware.protocols import DeviceError

SAMPLE_RATE = 16000
CHUNK = 1600  # 100 ms


@dataclass(frozen=True)
class InputDevice:
    """One audio input: its PortAudio index, name and channel count."""

    index: int
    name: str
    channels: int
    default_rate: float


def _sounddevice():
    try:
        import sounddevice
    except (ImportError, OSError) as error:  # OSError: the PortAudio library is missing
        raise DeviceError(
            "microphone",
            f"sounddevice cannot be used ({error})",
            fix="pip install sounddevice; apt-get install libportaudio2",
        ) from None
    return sounddevice


def input_devices() -> list[InputDevice]:
    """Every audio device with an input channel."""
    sd = _sounddevice()
    return [
        InputDevice(i, d["name"], d["max_input_channels"], d["default_samplerate"])
        for i, d in enumerate(sd.query_devices())
        if d["max_input_channels"] > 0
    ]


def find_device(device: int | str | None) -> int | None:
    """The PortAudio index of `device` (an index, or part of a name); None: the default."""
    if device is None or device == "":
        return None
    devices = input_devices()
    if isinstance(device, int) or str(device).isdigit():
        index = int(device)
        if any(d.index == index for d in devices):
            return index
    else:
        matches = [d for d in devices if str(device).casefold() in d.name.casefold()]
        if len(matches) == 1:
            return matches[0].index
        if len(matches) > 1:
            names = ", ".join(repr(d.name) for d in matches)
            raise DeviceError("microphone", f"{device!r} matches several inputs: {names}")
    known = ", ".join(f"{d.index}: {d.name}" for d in devices) or "none"
    raise DeviceError(
        "microphone", f"no input device {device!r} (inputs: {known})", fix="`eva audio devices`"
    )


class Microphone:
    """Records 16 kHz mono int16 in `chunk`-sample pieces; `chunks()` yields them as they come."""

    name = "microphone"

    def __init__(self, device: int | str | None = None, chunk: int = CHUNK) -> None:
        self.device = device
        self.chunk = chunk
        self._stream = None
        self._queue: queue.Queue[np.ndarray] = queue.Queue()

    def open(self) -> None:
        if self._stream is not None:
            return
        sd = _sounddevice()
        index = find_device(self.device)

        def callback(data, frames, time, status):  # noqa: ARG001 (PortAudio's signature)
            self._queue.put(data[:, 0].copy())

        try:
            self._stream = sd.InputStream(
                samplerate=SAMPLE_RATE,
                blocksize=self.chunk,
                device=index,
                channels=1,
                dtype="int16",
                callback=callback,
            )
            self._stream.start()
        except Exception as error:  # PortAudioError and friends
            self._stream = None
            raise DeviceError(
                "microphone",
                f"cannot record from {self.device or 'the default input'} ({error})",
                fix="check the device with `eva audio devices`",
            ) from None

    def chunks(self, timeout: float = 2.0) -> Iterator[np.ndarray]:
        """Audio as it arrives, until `close()`; a silent device for `timeout` s is an error."""
        while self._stream is not None:
            try:
                yield self._queue.get(timeout=timeout)
            except queue.Empty:
                if self._stream is None:
                    return
                raise DeviceError("microphone", f"no audio for {timeout:g} s") from None

    def close(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            stream.stop()
            stream.close()
