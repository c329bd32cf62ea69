"""Speech out: espeak-ng renders the robot's questions and confirmations, and (for tests,
the benchmark and ``demo --voice``) the simulated user's commands.

Why espeak-ng: it is a Debian package (``apt-get install espeak-ng``), fully offline, and
fast enough to render a sentence in a few milliseconds. The robot's words are always also
shown as text, so a machine without it (or without speakers) loses nothing but the sound.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from glance_say_bt.dialogue.audio import Audio, AudioError, decode_wav_bytes, to_16k_mono

log = logging.getLogger(__name__)

ESPEAK = "espeak-ng"
ESPEAK_INSTALL_HINT = "apt-get install espeak-ng"


class VoiceUnavailable(RuntimeError):
    """espeak-ng is missing or failed; the message says how to install it."""


def espeak_available(executable: str = ESPEAK) -> bool:
    return shutil.which(executable) is not None


def _espeak_args(text: str, voice: str, speed_wpm: int, pitch: int, *extra: str) -> list[str]:
    if not isinstance(text, str):
        raise TypeError(f"text to speak must be a string, got {type(text).__name__}")
    if not 80 <= int(speed_wpm) <= 450:
        raise ValueError(f"speed_wpm must be within 80..450 (espeak-ng's range), got {speed_wpm}")
    if not 0 <= int(pitch) <= 99:
        raise ValueError(f"pitch must be within 0..99, got {pitch}")
    # "--" ends the options, so a line starting with "-" is spoken, not parsed.
    return [ESPEAK, "-v", voice, "-s", str(int(speed_wpm)), "-p", str(int(pitch)), *extra,
            "--", text]


def synthesize(
    text: str,
    *,
    voice: str = "en-us",
    speed_wpm: int = 160,
    pitch: int = 50,
    timeout_s: float = 30.0,
) -> Audio:
    """``text`` spoken by espeak-ng (its 22.05 kHz output brought to 16 kHz mono)."""
    if not espeak_available():
        raise VoiceUnavailable(f"{ESPEAK} is not installed; {ESPEAK_INSTALL_HINT}")
    args = _espeak_args(text, voice, speed_wpm, pitch, "--stdout")
    try:
        done = subprocess.run(args, capture_output=True, timeout=timeout_s, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise VoiceUnavailable(f"{ESPEAK} failed to run: {exc}") from None
    if done.returncode != 0 or not done.stdout:
        err = done.stderr.decode(errors="replace").strip()
        raise VoiceUnavailable(
            f"{ESPEAK} -v {voice} failed (exit {done.returncode}): {err or 'no audio produced'}"
        )
    try:
        samples, rate = decode_wav_bytes(done.stdout, f"{ESPEAK} output")
    except AudioError as exc:
        raise VoiceUnavailable(str(exc)) from None
    return to_16k_mono(samples, rate)


def as_heard(audio: Audio, *, snr_db: float = 45.0, seed: int = 0) -> Audio:
    """``audio`` as a microphone in a quiet room would hear it: a steady white noise floor
    ``snr_db`` below the peak (seeded, so tests stay deterministic).

    Why: synthetic speech has runs of exact digital zeros that no microphone produces, and
    pocketsphinx's features misbehave on them (measured on the language test set: word
    error rate 9-17 % on the clean en-us renderings, 4-5 % with a 45 dB noise floor).
    """
    samples = audio.samples
    if samples.size == 0:
        return audio
    peak = float(np.max(np.abs(samples)))
    if peak == 0.0:
        return audio
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, peak * 10.0 ** (-snr_db / 20.0), samples.size)
    return Audio((samples + noise).astype(np.float32), audio.rate_hz)


@dataclass
class RobotVoice:
    """The robot's mouth: :meth:`say` always shows the text (``write``; printed as
    "robot: ..." by default) and, when ``speak`` is on and espeak-ng is present, also says
    it aloud in a background process, so a tick never waits for the sound.

    ``popen`` is injectable for tests; ``said`` keeps every line.
    """

    speak: bool = False
    voice: str = "en-us"
    speed_wpm: int = 160
    pitch: int = 50
    write: Callable[[str], None] | None = None
    popen: Callable[..., subprocess.Popen] = subprocess.Popen
    said: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._process: subprocess.Popen | None = None
        self._warned = False

    def say(self, text: str) -> None:
        self.said.append(text)
        (self.write or _print_robot)(text)
        if self.speak and text.strip():
            self._speak(text)

    def _speak(self, text: str) -> None:
        if not espeak_available():
            if not self._warned:
                log.warning("%s not found, the robot's lines are shown as text only (%s)",
                            ESPEAK, ESPEAK_INSTALL_HINT)
                self._warned = True
            return
        if self._process is not None and self._process.poll() is None:
            self._process.terminate()  # a newer line interrupts the one still playing
        try:
            self._process = self.popen(
                _espeak_args(text, self.voice, self.speed_wpm, self.pitch),
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )
        except OSError as exc:
            log.warning("%s could not start: %s", ESPEAK, exc)

    @property
    def speaking(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def close(self) -> None:
        if self.speaking and self._process is not None:
            self._process.terminate()
        self._process = None


def _print_robot(text: str) -> None:
    print(f"robot: {text}", flush=True)
