"""Speaker adapters: a printed transcript, and espeak-ng speaking (or writing WAVs) off-thread.

`make_speaker` picks one from the config word, falling back to the transcript when
espeak-ng is not installed, so the app still runs on a bare machine.
"""

from __future__ import annotations

import io
import logging
import queue
import shutil
import subprocess
import sys
import threading
import wave
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hardware.protocols import DeviceError, Speaker

log = logging.getLogger(__name__)

SPEAKER_KINDS = ("auto", "espeak", "transcript")
# Keyword options of each speaker, so "auto" can take both sets from one config section.
_ESPEAK_OPTIONS = frozenset({"voice", "rate", "wav_dir", "executable"})
_TRANSCRIPT_OPTIONS = frozenset({"stream", "clock"})


class TranscriptSpeaker:
    """Prints `Eva: <text>` lines and keeps them in `transcript`; needs no hardware.

    `stream` defaults to the sys.stdout of the moment, so captured output (pytest) works.
    With a `clock`, each line starts with the time it was said, e.g. `[12.50] Eva: Hello`.
    """

    name = "transcript"

    def __init__(self, stream: TextIO | None = None, clock: Callable[[], float] | None = None):
        self.transcript: list[str] = []
        self._stream = stream
        self._clock = clock

    def open(self) -> None:
        pass

    def say(self, text: str) -> None:
        self.transcript.append(text)
        prefix = f"[{self._clock():.2f}] " if self._clock is not None else ""
        stream = self._stream if self._stream is not None else sys.stdout
        print(f"{prefix}Eva: {text}", file=stream, flush=True)

    def close(self) -> None:
        pass


class EspeakSpeaker:
    """Speaks through the espeak-ng program in a worker thread, one sentence after another.

    With `wav_dir`, each utterance is written to `wav_dir/NNNN.wav` (numbered from 0000 in
    the order said, matching `transcript`) instead of played: for tests and headless runs.
    """

    name = "espeak-ng"

    def __init__(
        self,
        voice: str = "en",
        rate: int = 160,
        wav_dir: str | Path | None = None,
        executable: str = "espeak-ng",
    ):
        self.voice = voice
        self.rate = rate
        self.wav_dir = Path(wav_dir) if wav_dir is not None else None
        self.executable = executable
        self.transcript: list[str] = []
        self._program: str | None = None
        self._queue: queue.Queue[tuple[str, Path | None] | None] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._abandon = threading.Event()  # set when close() gives up waiting
        self._process: subprocess.Popen[bytes] | None = None
        self._failure_logged = False

    def open(self) -> None:
        if self._thread is not None:
            return
        program = shutil.which(self.executable)
        if program is None:
            raise DeviceError(
                "speaker",
                "espeak-ng is not installed",
                fix='apt-get install espeak-ng, or set speaker = "transcript"',
            )
        # A wrong voice would otherwise fail every sentence later; -q synthesises nothing.
        check = subprocess.run(
            [program, "-v", self.voice, "-q", "--stdin"],
            input=b"",
            capture_output=True,
            timeout=10,
        )
        if check.returncode != 0:
            raise DeviceError(
                "speaker",
                f"espeak-ng has no voice {self.voice!r}",
                fix="`espeak-ng --voices` lists the installed ones",
            )
        if self.wav_dir is not None:
            self.wav_dir.mkdir(parents=True, exist_ok=True)
        self._program = program
        # Fresh ones per open, so a worker abandoned by close() cannot take new sentences.
        self._queue = queue.Queue()
        self._abandon = threading.Event()
        self._thread = threading.Thread(
            target=self._work, args=(self._queue, self._abandon), name="espeak-ng", daemon=True
        )
        self._thread.start()

    def say(self, text: str) -> None:
        if self._thread is None:
            raise DeviceError(self.name, "speaker is not open", fix="call open() first")
        wav = None
        if self.wav_dir is not None:
            wav = self.wav_dir / f"{len(self.transcript):04d}.wav"
        self.transcript.append(text)
        self._queue.put((text, wav))

    @property
    def speaking(self) -> bool:
        """True while a sentence is queued or being said: the endpointer mutes on it."""
        return self._process is not None or not self._queue.empty()

    def close(self, timeout: float = 10.0) -> None:
        """Lets queued sentences finish for up to `timeout` seconds, then drops the rest."""
        if self._thread is None:
            return
        self._queue.put(None)
        self._thread.join(timeout)
        if self._thread.is_alive():
            log.warning("%s: gave up after %g s; unsaid sentences dropped", self.name, timeout)
            self._abandon.set()
            process = self._process
            if process is not None:
                process.kill()
            self._thread.join(1.0)
        self._thread = None

    def _work(
        self, jobs: queue.Queue[tuple[str, Path | None] | None], abandon: threading.Event
    ) -> None:
        while (job := jobs.get()) is not None:
            if not abandon.is_set():
                self._speak(*job, abandon)

    def _speak(self, text: str, wav: Path | None, abandon: threading.Event) -> None:
        assert self._program is not None
        # Text goes in on stdin, never argv: a sentence like "--help" stays words.
        # -b 1 reads it as UTF-8 whatever the locale, so names like "José" are said right.
        command = espeak_command(self._program, self.voice, self.rate)
        if wav is not None:
            command += ["-w", str(wav)]
        try:
            self._process = subprocess.Popen(
                command, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
            )
            _, err = self._process.communicate(text.encode("utf-8", "replace"))
            returncode = self._process.returncode
        except OSError as error:
            self._report_failure(str(error), text)
            return
        finally:
            self._process = None
        if abandon.is_set():  # close() killed it on purpose
            return
        # espeak-ng exits 0 even when it finds no audio device; only stderr tells.
        lines = err.decode("utf-8", "replace").splitlines()
        errors = [line for line in lines if line.lower().startswith("error")]
        if returncode != 0 or errors:
            self._report_failure((errors or lines or [f"exit status {returncode}"])[-1], text)

    def _report_failure(self, cause: str, text: str) -> None:
        """Logs the first failure loudly and later ones quietly, and prints each sentence
        not said: on a machine without sound the answers were lost."""
        if self._failure_logged:
            log.debug("%s: failed again: %s", self.name, cause)
        else:
            self._failure_logged = True
            log.error(
                "%s: could not speak (%s); carrying on without sound, the answers printed "
                '(check the audio device, or set speaker = "transcript")',
                self.name,
                cause,
            )
        print(f"Eva: {text}", flush=True)


def espeak_command(program: str, voice: str, rate: int) -> list[str]:
    """espeak-ng reading UTF-8 text from stdin (-b 1, whatever the locale)."""
    return [program, "-v", voice, "-s", str(rate), "-b", "1", "--stdin"]


def synthesize(text: str, voice: str = "en", rate: int = 160, executable: str = "espeak-ng"):
    """(samples, sample rate) of `text` spoken by espeak-ng: speech for the recogniser when
    there is no microphone. Raises DeviceError when espeak-ng is missing or fails."""
    program = shutil.which(executable)
    if program is None:
        raise DeviceError("espeak-ng", "is not installed", fix="apt-get install espeak-ng")
    done = subprocess.run(
        espeak_command(program, voice, rate) + ["--stdout"],
        input=text.encode("utf-8", "replace"),
        capture_output=True,
        check=False,
    )
    if done.returncode != 0 or not done.stdout:
        cause = done.stderr.decode("utf-8", "replace").strip() or f"exit {done.returncode}"
        raise DeviceError("espeak-ng", f"could not say {text!r}: {cause}")
    # --stdout writes a streamed WAV whose header has no sizes: read the PCM after it.
    with wave.open(io.BytesIO(done.stdout)) as wav:
        rate_hz = wav.getframerate()
    pcm = done.stdout[44:]
    return np.frombuffer(pcm[: len(pcm) // 2 * 2], "<i2"), rate_hz


def make_speaker(kind: str, **options: Any) -> Speaker:
    """The speaker for a config word: "espeak", "transcript", or "auto" (espeak-ng if installed).

    With "auto", options meant for the speaker not chosen are dropped; unknown ones still
    raise TypeError.
    """
    if kind == "auto":
        if shutil.which(options.get("executable", "espeak-ng")):
            kind, other = "espeak", _TRANSCRIPT_OPTIONS
        else:
            kind, other = "transcript", _ESPEAK_OPTIONS
            log.info("espeak-ng not found; Eva's words go to the transcript only")
        options = {key: value for key, value in options.items() if key not in other}
    if kind == "espeak":
        return EspeakSpeaker(**options)
    if kind == "transcript":
        return TranscriptSpeaker(**options)
    raise ValueError(f"unknown speaker kind {kind!r}; choose one of {', '.join(SPEAKER_KINDS)}")
