"""The live microphone: WAV uploads and the page's 16 kHz PCM stream cut into utterances by
WebRTC's voice-activity detection, recognised by pocketsphinx, each word on the session
clock; and a live session hearing the stream as the person's spoken line."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest

from glance_say_bt.clock import FakeClock
from glance_say_bt.dialogue.audio import Audio, AudioError
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.dialogue.voice import as_heard, espeak_available, synthesize
from glance_say_bt.live.microphone import (
    MAX_CHUNK_BYTES,
    MAX_WAV_BYTES,
    LockedRecognizer,
    Microphone,
    WebRtcVad,
)
from glance_say_bt.testing.speech import CountingRecognizer

needs_espeak = pytest.mark.skipif(not espeak_available(),
                                  reason="espeak-ng not installed (apt-get install espeak-ng)")
RATE = 16000
CHUNK = 3200  # 100 ms of 16-bit samples, what the page sends


def _fresh_recognizer() -> LockedRecognizer:
    """pocketsphinx on the command grammar and the cup-under-box scene's words. A fresh one
    for each test: the decoder's cepstral mean adapts over the utterances it hears, so a
    shared one would make a test's words depend on the tests before it."""
    from glance_say_bt.dialogue.grammar import scene_vocabulary
    from glance_say_bt.dialogue.recognition import PocketSphinxRecognizer
    from glance_say_bt.primitives.library import builtin_registry
    from glance_say_bt.sim.mock_scenes import MockScene

    return LockedRecognizer(PocketSphinxRecognizer(
        builtin_registry(), vocabulary=scene_vocabulary(MockScene.cup_under_box())))


@pytest.fixture
def recognizer() -> LockedRecognizer:
    return _fresh_recognizer()


@pytest.fixture(scope="module")
def spoken() -> Audio:
    """ "put that there" as espeak-ng says it, with a quiet room's noise floor (pocketsphinx
    misreads the exact digital zeros of synthetic speech; see ``as_heard``)."""
    if not espeak_available():
        pytest.skip("espeak-ng not installed (apt-get install espeak-ng)")
    return synthesize("put that there")


def _heard(audio: Audio, seed: int = 0) -> Audio:
    return as_heard(audio, snr_db=45, seed=seed)


def _wav(audio: Audio) -> bytes:
    import soundfile as sf

    buf = io.BytesIO()
    sf.write(buf, audio.samples, audio.rate_hz, format="WAV", subtype="PCM_16")
    return buf.getvalue()


def _words(u: Utterance) -> list[str]:
    return [w.text for w in u.words]


def _push_stream(mic: Microphone, clock: FakeClock, audio: Audio) -> float:
    """Push ``audio`` as the page does, 100 ms a message, the clock moving on with it;
    returns the session time the stream's first sample was heard."""
    pcm = audio.pcm16()
    start = clock.now_s()
    for i in range(0, len(pcm), CHUNK):
        chunk = pcm[i:i + CHUNK]
        clock.advance(len(chunk) / 2 / RATE)
        mic.push_pcm(chunk)
    return start


def _wait_pump(mic: Microphone, want: int = 1, timeout_s: float = 10.0) -> int:
    n, deadline = 0, time.monotonic() + timeout_s
    while n < want and time.monotonic() < deadline:
        n += mic.pump()
        time.sleep(0.01)
    return n




# --------------------------------------------------------------------------- a WAV
@needs_espeak
def test_a_wav_is_heard_as_if_it_ended_now(recognizer, spoken) -> None:
    clock = FakeClock(50.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, recognizer, heard=heard.append, threaded=False)
    audio = _heard(Audio.concatenate([spoken, Audio.silence(0.3)]))
    out = mic.transcribe_wav(_wav(audio))
    assert [u.text for u in out] == ["put that there"], out
    (utterance,) = out
    assert heard == out, "each utterance is also handed to heard"
    assert _words(utterance) == ["put", "that", "there"]
    starts = [w.start_s for w in utterance.words]
    assert starts == sorted(starts) and all(w.end_s > w.start_s for w in utterance.words)
    assert utterance.t_s == pytest.approx(starts[0])
    begin = 50.0 - audio.duration_s
    # the words lie where they were said: from the recording's start, ending about 0.3 s
    # before now (the trailing silence), on the session clock
    assert begin <= starts[0] <= begin + 0.3, (begin, utterance.words)
    last = utterance.words[-1].end_s
    assert 50.0 - 0.9 <= last <= 50.0, (last, utterance.words)
    assert clock.now_s() == 50.0, "hearing a WAV does not move the clock"


@needs_espeak
def test_a_wav_with_two_commands_gives_two_utterances(recognizer) -> None:
    clock = FakeClock(20.0)
    mic = Microphone(clock, recognizer, heard=lambda u: None, threaded=False)
    audio = _heard(Audio.concatenate([synthesize("pick it up"), Audio.silence(1.0),
                                      synthesize("yes"), Audio.silence(0.2)]))
    out = mic.transcribe_wav(_wav(audio))
    assert [u.text for u in out] == ["pick it up", "yes"], out
    assert out[0].words[-1].end_s < out[1].t_s, "the second is later on the clock"


def test_wav_limits_are_checked_before_decoding() -> None:
    rec = CountingRecognizer()
    mic = Microphone(FakeClock(), rec, heard=lambda u: None, threaded=False)
    with pytest.raises(AudioError, match=f"at most {MAX_WAV_BYTES} bytes"):
        mic.transcribe_wav(bytes(MAX_WAV_BYTES + 1))
    with pytest.raises(AudioError, match="30 s"):
        mic.transcribe_wav(_wav(Audio.silence(30.5)))
    assert mic.transcribe_wav(_wav(Audio.silence(1.0))) == [], "silence holds no utterance"
    assert rec.calls == 0, "silence never reaches the recogniser"


# --------------------------------------------------------------------------- the stream
@needs_espeak
def test_pcm_chunks_then_silence_give_the_same_words_through_pump(recognizer, spoken) -> None:
    wav_clock = FakeClock(50.0)
    wav_mic = Microphone(wav_clock, _fresh_recognizer(), heard=lambda u: None, threaded=False)
    audio = _heard(Audio.concatenate([spoken, Audio.silence(1.0)]))
    (from_wav,) = wav_mic.transcribe_wav(_wav(audio))
    wav_begin = 50.0 - audio.duration_s

    clock = FakeClock(100.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, recognizer, heard=heard.append, threaded=False)
    begin = _push_stream(mic, clock, audio)
    assert mic.chunks == -(-len(audio.pcm16()) // CHUNK)
    assert mic.pump() == 1 and mic.pump() == 0, "one utterance, handed over once"
    (utterance,) = heard
    assert utterance.text == from_wav.text == "put that there"
    assert _words(utterance) == _words(from_wav)
    # the same offsets into the audio: the chunks were placed sample by sample on the clock
    offsets = [w.start_s - begin for w in utterance.words]
    wav_offsets = [w.start_s - wav_begin for w in from_wav.words]
    assert offsets == pytest.approx(wav_offsets, abs=0.03), (offsets, wav_offsets)
    assert utterance.words[-1].end_s < clock.now_s() - 0.9, "the silence came after the words"


@needs_espeak
def test_end_of_speech_ends_an_utterance_without_the_silence(recognizer, spoken) -> None:
    clock = FakeClock(5.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, recognizer, heard=heard.append, threaded=False)
    _push_stream(mic, clock, _heard(spoken))
    assert mic.pump() == 0, "the words may go on: nothing is decoded yet"
    mic.end_of_speech()
    assert mic.pump() == 1 and heard[0].text == "put that there", heard


@needs_espeak
def test_a_pause_in_the_stream_puts_the_next_words_at_their_own_time(recognizer,
                                                                     spoken) -> None:
    clock = FakeClock(10.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, recognizer, heard=heard.append, threaded=False)
    audio = _heard(Audio.concatenate([spoken, Audio.silence(0.8)]))
    _push_stream(mic, clock, audio)
    clock.advance(5.0)  # the microphone was off: no chunks for five seconds
    second = _push_stream(mic, clock, audio)
    assert mic.pump() == 2, heard
    assert heard[0].words[0].text == heard[1].words[0].text == "put", heard
    first_word, second_word = heard[0].words[0].start_s, heard[1].words[0].start_s
    assert second_word - first_word == pytest.approx(audio.duration_s + 5.0, abs=0.15)
    assert second <= second_word <= second + 0.8


@needs_espeak
def test_the_threaded_microphone_hands_over_without_blocking(recognizer, spoken) -> None:
    clock = FakeClock(0.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, recognizer, heard=heard.append)  # threaded, as a session's
    try:
        _push_stream(mic, clock, _heard(Audio.concatenate([spoken, Audio.silence(1.0)])))
        assert _wait_pump(mic) == 1, "the worker never recognised the stream"
        assert heard[0].text == "put that there"
    finally:
        mic.close()


def test_silence_alone_yields_nothing() -> None:
    rec = CountingRecognizer()
    clock = FakeClock(0.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, rec, heard=heard.append, threaded=False)
    rng = np.random.default_rng(0)
    room = Audio((rng.normal(0.0, 10 ** (-60 / 20), 3 * RATE)).astype(np.float32), RATE)
    _push_stream(mic, clock, Audio.concatenate([Audio.silence(2.0), room]))
    mic.end_of_speech()
    assert mic.pump() == 0 and heard == []
    assert rec.calls == 0, "no segment was cut from silence"
    assert mic.chunks == 50


def test_bad_chunks_are_refused_naming_the_problem() -> None:
    mic = Microphone(FakeClock(), CountingRecognizer(), heard=lambda u: None, threaded=False)
    for chunk, fragment in [(b"\x01", "got 1 bytes"), (bytes(MAX_CHUNK_BYTES + 2), "at most"),
                            (12, "must be bytes, got int")]:
        with pytest.raises(AudioError, match=fragment):
            mic.push_pcm(chunk)
    mic.push_pcm(b"")  # nothing: not an error, not a chunk
    mic.push_pcm(bytearray(CHUNK))
    mic.push_pcm(memoryview(bytes(MAX_CHUNK_BYTES)))
    assert mic.chunks == 2


# --------------------------------------------------------------------------- the VAD
@needs_espeak
def test_webrtc_vad_says_speech_for_speech_and_not_for_silence(spoken) -> None:
    frame = 320  # 20 ms

    def decide(samples: np.ndarray, vad: WebRtcVad) -> np.ndarray:
        return np.array([vad(samples[i:i + frame])
                         for i in range(0, samples.size - frame + 1, frame)])

    voiced = spoken.samples
    energy = np.array([np.sqrt(np.mean(voiced[i:i + frame] ** 2))
                       for i in range(0, voiced.size - frame + 1, frame)])
    loud = energy > 0.1 * energy.max()
    lead = tail = 1.0
    heard = _heard(Audio.concatenate([Audio.silence(lead), spoken, Audio.silence(tail)]))
    decisions = decide(heard.samples, WebRtcVad())
    n_lead, n_speech = round(lead / 0.02), loud.size
    speech_part = decisions[n_lead:n_lead + n_speech]
    assert speech_part[loud].mean() > 0.9, speech_part.astype(int)
    # a fresh detector calls its first few frames speech (its noise model is untrained):
    # from 0.2 s on, the room before and after the words is silence
    assert not decisions[10:n_lead].any(), decisions[:n_lead].astype(int)
    assert not decisions[n_lead + n_speech + 10:].any(), decisions[n_lead + n_speech:]
    assert not decide(np.zeros(RATE, np.float32), WebRtcVad()).any(), "digital silence"
    quiet_room = np.random.default_rng(3).normal(0.0, 10 ** (-60 / 20), 2 * RATE)
    assert not decide(quiet_room.astype(np.float32), WebRtcVad())[10:].any(), "a quiet room"
    assert WebRtcVad()(np.zeros(160, np.float32)) is False  # 10 ms frames are taken too


def test_webrtc_vad_clips_out_of_range_samples() -> None:
    vad = WebRtcVad()
    t = np.arange(320) / RATE
    loud = (3.0 * np.sin(2 * np.pi * 200 * t)).astype(np.float32)  # far over full scale
    assert isinstance(vad(loud), bool)


# --------------------------------------------------------------------------- in a session
@needs_espeak
def test_a_session_hears_the_stream_as_a_spoken_line(recognizer, spoken) -> None:
    from glance_say_bt.live.config import LiveConfig
    from glance_say_bt.live.session import LiveSession

    session = LiveSession(LiveConfig(world="kinematic", matcher="keyword"),
                          recognizer=recognizer).setup()
    try:
        clock = session.world.clock
        session.step()
        audio = _heard(Audio.concatenate([synthesize("pick it up"), Audio.silence(1.0)]))
        pcm = audio.pcm16()
        begin = clock.now_s()
        for i in range(0, len(pcm), CHUNK):  # one chunk per two ticks: 100 ms at 20 Hz
            session.step()
            session.step()
            session.push_pcm(pcm[i:i + CHUNK])
        deadline = time.monotonic() + 10.0
        state = session.step()
        while not state["dialogue"] and time.monotonic() < deadline:
            time.sleep(0.01)
            state = session.step()
        assert state["dialogue"], "the session never heard the stream"
        line = state["dialogue"][0]
        assert (line["who"], line["text"], line["via"]) == ("user", "pick it up", "speech")
        assert begin - 0.2 <= line["t"] <= begin + 0.5, (begin, line)
        assert session.microphone.chunks == -(-len(pcm) // CHUNK)
    finally:
        session.close()


@needs_espeak
def test_a_stall_then_a_burst_is_one_utterance_not_two(recognizer, spoken) -> None:
    """A loaded machine holds chunks back and then delivers them at once: the words must
    stay one utterance with their own times (a 0.3 s lateness rule once cut "pick it | up"
    and the browser test heard "the cup")."""
    clock = FakeClock(20.0)
    heard: list[Utterance] = []
    mic = Microphone(clock, recognizer, heard=heard.append, threaded=False)
    audio = _heard(Audio.concatenate([spoken, Audio.silence(1.0)]))
    pcm = audio.pcm16()
    chunks = [pcm[i:i + CHUNK] for i in range(0, len(pcm), CHUNK)]
    chunk_s = CHUNK / 2 / RATE
    begin = clock.now_s()
    stall_from = begin + 0.3  # inside the words: nothing arrives for 0.8 s, then a burst
    for k, chunk in enumerate(chunks):
        captured = begin + (k + 1) * chunk_s
        arrives = stall_from + 0.8 if stall_from <= captured < stall_from + 0.8 else captured
        if arrives > clock.now_s():
            clock.advance(arrives - clock.now_s())
        mic.push_pcm(chunk)
    assert mic.pump() == 1, [u.text for u in heard]
    (utterance,) = heard
    assert utterance.text == "put that there"
    assert utterance.words[0].start_s - begin < 0.5, "the words keep their own times"
