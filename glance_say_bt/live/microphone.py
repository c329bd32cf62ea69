"""The browser's microphone: 16 kHz PCM chunks cut into utterances by WebRTC voice-activity
detection, recognised offline, each word timed on the session clock.

Why WebRTC's VAD here and not the energy rule the benches use: a laptop microphone in a
room has fans, typing and voices in its noise, which a tracked energy floor follows badly;
``webrtcvad`` (the ``webrtcvad-wheels`` package) decides speech per 20 ms frame from the
spectrum. The endpointing around it (minimum speech, end silence, pre- and post-roll) is
:class:`~glance_say_bt.dialogue.speech.AudioChunkStream`'s, and decoding runs on
:class:`~glance_say_bt.dialogue.speech.SpeechDialogue`'s worker thread, so the tick never
waits for pocketsphinx.

Clock: a chunk's samples are placed on the session clock as they arrive — the first chunk
after the microphone goes on ends "now", the next ones follow on sample by sample however
late or bunched they arrive — so "that" in "pour it into that bowl" is resolved against
where the mouse was when the word was said (give or take the browser's buffering, tens of
milliseconds, and any stall before the first chunk).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from glance_say_bt.clock import Clock
from glance_say_bt.dialogue.audio import TARGET_RATE_HZ, AudioError, decode_wav_bytes, to_16k_mono
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.dialogue.speech import (
    AudioChunkStream,
    EndpointSettings,
    Segment,
    SpeechDialogue,
)

MAX_WAV_BYTES = 8 * 1024 * 1024  # about 4 min of 16 kHz 16-bit mono: a command is seconds
MAX_WAV_S = 30.0
MAX_CHUNK_BYTES = 64 * 1024  # one websocket message of PCM: 2 s at 16 kHz
VAD_MODE = 2  # 0 (least aggressive about calling noise speech) .. 3 (most)
#: a chunk that arrives this much later than its place after the last one begins a new
#: stretch of audio. The page streams without gaps while its microphone is on (silence
#: included) and says "stop" when it goes off, so a late chunk is a busy machine or network
#: holding audio back, not a pause: cutting there split "pick it | up" on a loaded laptop.
#: Only a hold-up longer than any such stall is taken as audio that never came.
PAUSE_S = 2.0


class WebRtcVad:
    """``is_speech(frame)`` for :class:`AudioChunkStream`: WebRTC's decision on a 10, 20 or
    30 ms frame of 16 kHz float samples."""

    def __init__(self, mode: int = VAD_MODE) -> None:
        try:
            import webrtcvad
        except ImportError:  # a dependency of the package: only a broken install gets here
            raise RuntimeError("voice-activity detection needs webrtcvad (pip install "
                               "webrtcvad-wheels)") from None
        self._vad = webrtcvad.Vad(int(mode))

    def __call__(self, frame: np.ndarray) -> bool:
        pcm = (np.clip(frame, -1.0, 1.0) * 32767.0).astype("<i2").tobytes()
        return bool(self._vad.is_speech(pcm, TARGET_RATE_HZ))


class _Silent:
    """The robot's voice of the speech path: none (the live dialogue speaks its lines)."""

    def say(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


class LockedRecognizer:
    """One recogniser shared by the microphone's worker thread and ``POST /audio``:
    pocketsphinx's decoder is not thread-safe, so every ``transcribe`` holds a lock."""

    def __init__(self, recognizer: Any) -> None:
        self.inner = recognizer
        self.name = getattr(recognizer, "name", type(recognizer).__name__)
        self._lock = threading.Lock()

    def transcribe(self, audio: Any) -> Any:
        with self._lock:
            return self.inner.transcribe(audio)


class Microphone:
    """Speech into the session: :meth:`push_pcm` for the page's microphone stream,
    :meth:`transcribe_wav` for a whole recording (``POST /audio``). Utterances go to
    ``heard`` when :meth:`pump` finds them (the tick calls it), or at once for a WAV."""

    def __init__(self, clock: Clock, recognizer: Any, heard: Callable[[Utterance], None],
                 *, vad_mode: int = VAD_MODE, threaded: bool = True) -> None:
        self.clock, self.heard = clock, heard
        self.recognizer = recognizer if isinstance(recognizer, LockedRecognizer) \
            else LockedRecognizer(recognizer)
        settings = EndpointSettings(frame_s=0.02)
        self.speech = SpeechDialogue(
            self.recognizer, clock, AudioChunkStream(settings, is_speech=WebRtcVad(vad_mode)),
            voice=_Silent(), threaded=threaded)  # type: ignore[arg-type]
        self._lock = threading.Lock()
        self._next_t_s: float | None = None  # where the next chunk's first sample goes
        self.chunks = 0

    def push_pcm(self, data: bytes) -> None:
        """One chunk of little-endian 16-bit mono PCM at 16 kHz, as the page sends it.
        Raises :class:`~glance_say_bt.dialogue.audio.AudioError` for an odd or oversized
        chunk."""
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise AudioError(f"a microphone chunk must be bytes, got {type(data).__name__}")
        if len(data) % 2 or len(data) > MAX_CHUNK_BYTES:
            raise AudioError(f"a microphone chunk must be whole 16-bit samples, at most "
                             f"{MAX_CHUNK_BYTES} bytes; got {len(data)} bytes")
        if not data:
            return
        samples = np.frombuffer(bytes(data), dtype="<i2").astype(np.float32) / 32768.0
        n = samples.size
        with self._lock:
            now = self.clock.now_s()
            start = now - n / TARGET_RATE_HZ
            if self._next_t_s is None or start - self._next_t_s > PAUSE_S:
                t_s = start  # the first chunk, or after audio that never came: it ended now
            else:
                # sample by sample: late chunks (a stall) and a burst that runs ahead of the
                # clock (the queue catching up) stay where their samples belong
                t_s = self._next_t_s
            self._next_t_s = t_s + n / TARGET_RATE_HZ
            self.chunks += 1
        self.speech.push(samples, TARGET_RATE_HZ, t_s)

    def end_of_speech(self) -> None:
        """The page's microphone was switched off: what was being said ends here."""
        with self._lock:
            self._next_t_s = None
        self.speech.flush()

    def pump(self) -> int:
        """Hand every recognised utterance to ``heard``; returns how many."""
        n = 0
        while (utterance := self.speech.poll()) is not None:
            self.heard(utterance)
            n += 1
        return n

    def transcribe_wav(self, data: bytes) -> list[Utterance]:
        """A whole WAV recording, as if it ended now: its utterances, each word on the
        session clock (also handed to ``heard``). Raises
        :class:`~glance_say_bt.dialogue.audio.AudioError` naming the problem for anything
        that is not a usable WAV, is empty, or is too long."""
        if len(data) > MAX_WAV_BYTES:
            raise AudioError(f"the recording is {len(data)} bytes; at most {MAX_WAV_BYTES} "
                             f"bytes ({MAX_WAV_S:g} s) are taken")
        samples, rate = decode_wav_bytes(bytes(data), "the uploaded WAV",
                                         max_bytes=MAX_WAV_BYTES, max_duration_s=MAX_WAV_S)
        if samples.shape[0] == 0:
            raise AudioError("the uploaded WAV holds no samples")
        audio = to_16k_mono(samples, rate)
        if audio.duration_s > MAX_WAV_S:
            raise AudioError(f"the recording is {audio.duration_s:.1f} s long; at most "
                             f"{MAX_WAV_S:g} s are taken")
        # as if it ended now, but not before the session began (its clock starts at 0)
        start = max(0.0, self.clock.now_s() - audio.duration_s)
        stream = AudioChunkStream(EndpointSettings(frame_s=0.02), is_speech=WebRtcVad())
        segments: list[Segment] = stream.push_audio(audio, start) + stream.flush()
        out = []
        for segment in segments:
            transcript = self.recognizer.transcribe(segment.audio)
            if transcript.empty:
                continue
            words = transcript.shifted(segment.start_t_s)
            onset = words[0].start_s if words else segment.start_t_s
            utterance = Utterance(transcript.text, onset, words)
            self.heard(utterance)
            out.append(utterance)
        return out

    def close(self) -> None:
        close = getattr(self.speech, "close", None)
        if callable(close):
            close()
