"""Audio in (WAV files, chunks) and out (espeak-ng, the robot's voice): bad input answered
with a message naming the problem, never a crash."""

from __future__ import annotations

import struct
import subprocess

import numpy as np
import pytest
import soundfile as sf

from glance_say_bt.dialogue import voice as voice_mod
from glance_say_bt.dialogue.audio import (
    TARGET_RATE_HZ,
    Audio,
    AudioError,
    read_wav,
    to_16k_mono,
    write_wav,
)
from glance_say_bt.dialogue.voice import (
    RobotVoice,
    VoiceUnavailable,
    as_heard,
    espeak_available,
    synthesize,
)

needs_espeak = pytest.mark.skipif(not espeak_available(),
                                  reason="espeak-ng not installed (apt-get install espeak-ng)")


def _tone(freq_hz: float, duration_s: float, rate_hz: int, amp: float = 0.5) -> np.ndarray:
    t = np.arange(round(duration_s * rate_hz)) / rate_hz
    return (amp * np.sin(2 * np.pi * freq_hz * t)).astype(np.float32)


def _peak_hz(audio: Audio) -> float:
    spectrum = np.abs(np.fft.rfft(audio.samples))
    return float(np.fft.rfftfreq(audio.samples.size, 1 / audio.rate_hz)[np.argmax(spectrum)])


# --------------------------------------------------------------------------- reading WAVs
def test_a_16k_mono_wav_reads_back_unchanged(tmp_path) -> None:
    x = _tone(440, 0.5, 16000)
    sf.write(tmp_path / "a.wav", x, 16000, subtype="PCM_16")
    audio = read_wav(tmp_path / "a.wav")
    assert audio.rate_hz == TARGET_RATE_HZ and audio.samples.dtype == np.float32
    assert audio.duration_s == pytest.approx(0.5)
    assert np.max(np.abs(audio.samples - x)) < 1e-3


@pytest.mark.parametrize("rate_hz", [8000, 22050, 44100, 48000])
def test_other_rates_are_resampled_to_16k_keeping_pitch_and_length(tmp_path, rate_hz) -> None:
    sf.write(tmp_path / "r.wav", _tone(440, 1.0, rate_hz), rate_hz)
    audio = read_wav(tmp_path / "r.wav")
    assert audio.rate_hz == 16000
    assert audio.duration_s == pytest.approx(1.0, abs=1e-3)
    assert _peak_hz(audio) == pytest.approx(440, abs=2)


def test_stereo_is_mixed_down_to_mono(tmp_path) -> None:
    left = _tone(440, 0.5, 16000)
    stereo = np.stack([left, np.zeros_like(left)], axis=1)
    sf.write(tmp_path / "s.wav", stereo, 16000, subtype="FLOAT")
    audio = read_wav(tmp_path / "s.wav")
    assert audio.samples.ndim == 1
    assert np.allclose(audio.samples, left / 2, atol=1e-6)


def test_missing_empty_and_non_wav_files_are_refused_with_a_message(tmp_path) -> None:
    with pytest.raises(AudioError, match="no such audio file"):
        read_wav(tmp_path / "absent.wav")
    (tmp_path / "empty.wav").write_bytes(b"")
    with pytest.raises(AudioError, match=r"empty\.wav: empty file"):
        read_wav(tmp_path / "empty.wav")
    (tmp_path / "notes.wav").write_text("put the cup on the plate\n")
    with pytest.raises(AudioError, match=r"notes\.wav: not a WAV"):
        read_wav(tmp_path / "notes.wav")
    with pytest.raises(AudioError, match="directory"):
        read_wav(tmp_path)


def test_truncated_wavs_are_refused(tmp_path) -> None:
    sf.write(tmp_path / "full.wav", _tone(440, 1.0, 16000), 16000, subtype="PCM_16")
    data = (tmp_path / "full.wav").read_bytes()
    (tmp_path / "cut.wav").write_bytes(data[: len(data) // 2])  # cut in the samples
    with pytest.raises(AudioError, match=r"cut\.wav: truncated WAV: the header declares"):
        read_wav(tmp_path / "cut.wav")
    (tmp_path / "head.wav").write_bytes(data[:30])  # cut in the header
    with pytest.raises(AudioError, match=r"head\.wav: truncated WAV"):
        read_wav(tmp_path / "head.wav")


def test_a_zero_length_wav_is_refused(tmp_path) -> None:
    sf.write(tmp_path / "zero.wav", np.zeros(0, np.float32), 16000, subtype="PCM_16")
    with pytest.raises(AudioError, match="zero-length"):
        read_wav(tmp_path / "zero.wav")


def test_a_streamed_wav_with_unknown_length_is_read_to_its_end(tmp_path) -> None:
    """espeak-ng --stdout and sox to a pipe write a placeholder size: not a truncation."""
    pcm = (_tone(440, 0.25, 16000) * 32767).astype("<i2").tobytes()
    fmt = struct.pack("<HHIIHH", 1, 1, 16000, 32000, 2, 16)
    unknown = 0x7FFFF000
    data = (b"RIFF" + struct.pack("<I", unknown) + b"WAVE" + b"fmt " + struct.pack("<I", 16)
            + fmt + b"data" + struct.pack("<I", unknown) + pcm)
    (tmp_path / "stream.wav").write_bytes(data)
    assert read_wav(tmp_path / "stream.wav").duration_s == pytest.approx(0.25)


def test_silence_is_valid_audio(tmp_path) -> None:
    write_wav(tmp_path / "quiet.wav", Audio.silence(1.0))
    audio = read_wav(tmp_path / "quiet.wav")
    assert audio.duration_s == pytest.approx(1.0) and not np.any(audio.samples)


# --------------------------------------------------------------------------- Audio itself
def test_integer_pcm_is_scaled_and_channels_averaged() -> None:
    pcm = np.array([[32767, -32768], [16384, 16384]], dtype=np.int16)
    audio = to_16k_mono(pcm, 16000)
    assert audio.samples.tolist() == pytest.approx([-0.5 / 32768, 0.5], abs=1e-4)


def test_bad_samples_are_refused() -> None:
    with pytest.raises(AudioError, match="mono"):
        Audio(np.zeros((4, 2)), 16000)
    with pytest.raises(AudioError, match="NaN"):
        Audio(np.array([0.0, np.nan]), 16000)
    with pytest.raises(AudioError, match="rate_hz"):
        Audio(np.zeros(4), 0)
    with pytest.raises(AudioError, match="sample rate"):
        to_16k_mono(np.zeros(4), -1)


def test_as_heard_adds_a_seeded_noise_floor_below_the_peak() -> None:
    clean = Audio(_tone(300, 0.5, 16000, amp=0.8), 16000)
    a, b = as_heard(clean, snr_db=40, seed=3), as_heard(clean, snr_db=40, seed=3)
    assert np.array_equal(a.samples, b.samples)  # deterministic
    noise = a.samples - clean.samples
    assert 20 * np.log10(0.8 / np.std(noise)) == pytest.approx(40, abs=0.5)
    assert as_heard(Audio.silence(0.1)).samples.tolist() == [0.0] * 1600  # nothing to scale


# --------------------------------------------------------------------------- espeak-ng
@needs_espeak
def test_synthesize_renders_16k_mono_speech() -> None:
    audio = synthesize("put that there", voice="en-us", speed_wpm=160)
    assert audio.rate_hz == 16000 and audio.samples.ndim == 1
    assert 0.5 < audio.duration_s < 3.0
    assert np.max(np.abs(audio.samples)) > 0.1
    slower = synthesize("put that there", voice="en-us", speed_wpm=100)
    assert slower.duration_s > audio.duration_s


@needs_espeak
def test_synthesize_names_a_bad_voice() -> None:
    with pytest.raises(VoiceUnavailable, match="qqbogus"):
        synthesize("hello", voice="qqbogus")


def test_synthesize_without_espeak_gives_the_install_hint(monkeypatch) -> None:
    monkeypatch.setattr(voice_mod.shutil, "which", lambda name: None)
    with pytest.raises(VoiceUnavailable, match="apt-get install espeak-ng"):
        synthesize("hello")


def test_synthesize_checks_its_settings() -> None:
    with pytest.raises(ValueError, match="speed_wpm"):
        voice_mod._espeak_args("hi", "en-us", 10, 50)
    with pytest.raises(ValueError, match="pitch"):
        voice_mod._espeak_args("hi", "en-us", 160, 120)
    # A line starting with "-" is spoken, never parsed as an option.
    assert voice_mod._espeak_args("-v", "en-us", 160, 50)[-2:] == ["--", "-v"]


class _FakeProcess:
    def __init__(self, args, **kwargs) -> None:
        self.args, self.kwargs, self.terminated = args, kwargs, False

    def poll(self):
        return None if not self.terminated else 0

    def terminate(self) -> None:
        self.terminated = True


def test_robot_voice_always_shows_the_text_and_speaks_in_the_background(monkeypatch) -> None:
    shown: list[str] = []
    started: list[_FakeProcess] = []

    def popen(args, **kwargs):
        started.append(_FakeProcess(args, **kwargs))
        return started[-1]

    monkeypatch.setattr(voice_mod.shutil, "which", lambda name: "/usr/bin/" + name)
    robot = RobotVoice(speak=True, write=shown.append, popen=popen, speed_wpm=150)
    robot.say("Shall I pour the cup into the bowl?")
    robot.say("Pouring.")
    assert shown == ["Shall I pour the cup into the bowl?", "Pouring."]
    assert started[0].args[:7] == ["espeak-ng", "-v", "en-us", "-s", "150", "-p", "50"]
    assert started[0].args[-1] == "Shall I pour the cup into the bowl?"
    assert started[0].kwargs["stdout"] is subprocess.DEVNULL  # never waits on a pipe
    assert started[0].terminated  # the newer line interrupted it
    assert robot.speaking
    robot.close()
    assert not robot.speaking


def test_robot_voice_without_espeak_still_shows_the_text(monkeypatch, caplog) -> None:
    shown: list[str] = []
    monkeypatch.setattr(voice_mod.shutil, "which", lambda name: None)
    robot = RobotVoice(speak=True, write=shown.append,
                       popen=lambda *a, **k: pytest.fail("must not start espeak-ng"))
    robot.say("Which container?")
    robot.say("Pour or put?")
    assert shown == ["Which container?", "Pour or put?"]
    assert sum("espeak-ng not found" in r.message for r in caplog.records) == 1


def test_robot_voice_prints_by_default(capsys) -> None:
    RobotVoice().say("Stopping.")
    assert capsys.readouterr().out == "robot: Stopping.\n"
