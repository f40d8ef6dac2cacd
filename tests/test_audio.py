"""WAV reading (conversion and clear errors) and the endpointer that finds utterances."""

import shutil
import subprocess
import wave

import numpy as np
import pytest

from speech.audio import SAMPLE_RATE, AudioError, Endpointer, chunks, read_wav, to_int16


def write_wav(path, samples, rate=SAMPLE_RATE, channels=1, width=2):
    with wave.open(str(path), "wb") as wav:
        wav.setnchannels(channels)
        wav.setsampwidth(width)
        wav.setframerate(rate)
        wav.writeframes(samples.tobytes())
    return path


def tone(seconds, rate=SAMPLE_RATE, freq=440.0, amplitude=0.5):
    t = np.arange(int(seconds * rate)) / rate
    return amplitude * np.sin(2 * np.pi * freq * t)


def test_stereo_44k_wav_is_downmixed_and_resampled(tmp_path):
    left = to_int16(tone(1.0, 44100))
    stereo = np.stack([left, left], axis=1)
    samples = read_wav(write_wav(tmp_path / "s.wav", stereo, rate=44100, channels=2))
    assert samples.dtype == np.int16 and len(samples) == SAMPLE_RATE
    # Still a 440 Hz tone: its spectrum peaks there.
    spectrum = np.abs(np.fft.rfft(samples.astype(float)))
    assert abs(np.argmax(spectrum) * SAMPLE_RATE / len(samples) - 440) < 2


def test_8_bit_wav_is_widened(tmp_path):
    raw = (tone(0.1) * 127 + 128).astype(np.uint8)
    samples = read_wav(write_wav(tmp_path / "8.wav", raw, width=1))
    assert samples.dtype == np.int16 and np.abs(samples).max() > 10000


@pytest.mark.parametrize(
    ("content", "message"),
    [(b"", "is empty"), (b"this is no audio at all", "not a PCM WAV file")],
)
def test_unreadable_files_get_one_clear_error(tmp_path, content, message):
    path = tmp_path / "bad.wav"
    path.write_bytes(content)
    with pytest.raises(AudioError, match=message) as error:
        read_wav(path)
    assert "bad.wav" in str(error.value)


def test_missing_file_and_header_only_wav(tmp_path):
    with pytest.raises(AudioError, match="does not exist"):
        read_wav(tmp_path / "nope.wav")
    with pytest.raises(AudioError, match="holds no samples"):
        read_wav(write_wav(tmp_path / "h.wav", np.zeros(0, np.int16)))


def noise(seconds, level=30.0, seed=0):
    return np.random.default_rng(seed).normal(0, level, int(seconds * SAMPLE_RATE))


def test_endpointer_finds_two_utterances_in_noise():
    quiet, speech = noise(1.0), to_int16(tone(0.6, amplitude=0.3))
    stream = np.concatenate([quiet, speech, noise(1.0, seed=1), speech, noise(1.0, seed=2)])
    found = list(Endpointer().segments(chunks(to_int16(stream / 32768.0))))
    assert len(found) == 2
    assert found[0].start == pytest.approx(1.0, abs=0.25)
    assert found[1].start == pytest.approx(2.6, abs=0.25)
    assert all(0.5 < s.end - s.start < 1.2 for s in found)


def test_endpointer_ignores_noise_and_hears_nothing_while_muted():
    assert list(Endpointer().segments(chunks(to_int16(noise(3.0) / 32768.0)))) == []
    stream = to_int16(
        np.concatenate([noise(1.0), tone(0.6, amplitude=0.3) * 32768, noise(1.0)]) / 32768.0
    )
    assert list(Endpointer(muted=lambda: True).segments(chunks(stream))) == []


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")
def test_endpointer_cuts_synthesized_speech(tmp_path):
    path = tmp_path / "say.wav"
    subprocess.run(["espeak-ng", "-w", str(path), "hello"], check=True)
    speech = read_wav(path)  # espeak-ng writes 22050 Hz: read_wav resamples it
    stream = np.concatenate(
        [to_int16(noise(0.8) / 32768.0), speech, to_int16(noise(0.8) / 32768.0)]
    )
    (segment,) = Endpointer().segments(chunks(stream))
    assert segment.start < 0.8 + 0.15 and segment.end > 0.8 + 0.3
