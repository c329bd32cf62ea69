"""A live session: the real root tree ticked in real time on a thread of its own, with a
person's mouse as the gaze and their typed or spoken words as the dialogue.

Why a thread that owns everything: py_trees' blackboard, the tree and the MuJoCo state are
not thread-safe, and the server answers requests on threads of its own. So the tick thread
alone touches them; the inputs (:meth:`LiveSession.post_gaze`, :meth:`post_say`,
:meth:`post_audio`, :meth:`push_pcm`, :meth:`request_stop`) go through thread-safe ports
(:mod:`glance_say_bt.live.inputs`, :mod:`glance_say_bt.live.microphone`), and what the page
shows is a finished dict the tick thread builds after every tick (:attr:`state`).

Time: the session's clock is the simulation's (a :class:`~glance_say_bt.clock.FakeClock`
the tick advances by ``1 / rate_hz``); the loop keeps it on the wall clock by waiting out
the rest of each period. A tick that overruns is not made up with a burst (the arm would
jump): the schedule restarts from now and the overrun shows in the real-time factor.
:meth:`step` ticks once without waiting, for tests.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np
import py_trees

from glance_say_bt.dialogue.audio import AudioError
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.intent.choice import make_intent
from glance_say_bt.live.config import LiveConfig
from glance_say_bt.live.devices import CameraFrames, build_device_gaze, perceive_with_camera
from glance_say_bt.live.frames import LiveFrames
from glance_say_bt.live.inputs import InputError, LiveDialogue, MouseGaze
from glance_say_bt.live.microphone import Microphone
from glance_say_bt.live.specs import GazeSpec, build_camera, parse_camera, parse_robot
from glance_say_bt.live.state import build_state
from glance_say_bt.live.world import LiveWorld, build_world
from glance_say_bt.trees import keys

log = logging.getLogger(__name__)

MAX_LAG_S = 0.25  # behind the wall clock by more than this: restart the schedule from now
METRIC_WINDOW = 600  # ticks kept for the tick-time figures (30 s at 20 Hz)
LAG_WINDOW_S = 10.0  # "lagging" counts the schedule restarts of the last this many seconds


class LiveSession:
    """One person, one world, one root tree. ``__init__`` only stores the settings;
    :meth:`setup` builds the world, the tree, the recogniser and the camera streams (seconds:
    the sentence model loads); :meth:`start` runs the tick loop; :meth:`close` stops it,
    brakes the arm and closes the run log.

    ``recognizer``: the speech recogniser (default: pocketsphinx on the registry's grammar
    and the scene's words); ``matcher``: a command matcher or its name (default: the
    config's).
    """

    def __init__(self, config: LiveConfig | None = None, *, recognizer: Any = None,
                 matcher: Any = None, wall_clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config if config is not None else LiveConfig()
        self._recognizer, self._matcher = recognizer, matcher
        self.wall_clock = wall_clock
        self.world: LiveWorld | None = None
        self.session: Any = None
        self.frames: LiveFrames | None = None
        self._state: dict[str, Any] = {}
        self._listeners: list[Callable[[dict[str, Any]], None]] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._tick_lock = threading.Lock()
        self.tick_ms: deque[float] = deque(maxlen=METRIC_WINDOW)
        self._rt: deque[tuple[float, float]] = deque(maxlen=100)  # (wall, sim) per tick
        self._gaze_in: dict[int, float] = {}  # gaze seq -> wall time it arrived
        self.gaze_ms: deque[float] = deque(maxlen=200)  # arrival -> taken by the tree
        self.outcomes: list[dict[str, Any]] = []
        self._last_outcome: str | None = None
        self._command_text: str | None = None
        self.input_errors: deque[str] = deque(maxlen=20)  # the latest, for the page
        self._errors_to_log: list[list[Any]] = []  # [message, count] for the next log line
        self._errors_lock = threading.Lock()
        self._gaze_connected = True
        self.device_watch: Any = None  # a real robot's or camera's DeviceWatch
        self.workspace: Any = None  # what a device camera's look-around perceived
        self.lagged = 0  # schedule restarts since the start (ticks that fell behind)
        self._lag_wall_s: deque[float] = deque(maxlen=100)

    # ------------------------------------------------------------------ lifecycle
    def setup(self) -> LiveSession:
        from glance_say_bt.dialogue.grammar import scene_vocabulary
        from glance_say_bt.primitives.library import builtin_registry
        from glance_say_bt.trees.root import Session, make_matcher

        cfg = self.config
        world = build_world(cfg)
        self.world = world
        camera = self._open_camera(cfg, world)  # before the tree: it may perceive the scene
        clock = world.clock
        self.gaze = self._make_gaze(cfg, clock)
        self.dialogue = LiveDialogue(clock, speak=self._server_voice() if cfg.speak else None)
        registry = cfg.registry if cfg.registry is not None else builtin_registry()
        matcher = make_matcher(self._matcher or cfg.matcher, registry)
        recognizer = self._recognizer
        if recognizer is None:
            from glance_say_bt.dialogue.recognition import PocketSphinxRecognizer

            recognizer = PocketSphinxRecognizer(registry,
                                                vocabulary=scene_vocabulary(world.ctx.scene))
        self.microphone = Microphone(clock, recognizer,
                                     heard=lambda u: self.dialogue.hear(u, via="speech"))
        self.session = Session.create(
            world.ctx, self.dialogue, world.ego, self.gaze, rate_hz=cfg.rate_hz,
            log_path=cfg.log_path, registry=registry, matcher=matcher,
            estimator=make_intent(cfg.intent),
            log_meta={"live": True, "world": cfg.world, "scene": cfg.scene_name,
                      "perception": cfg.perception})
        self.session.log_extras.append(lambda _session: self._drain_input_errors())
        self._visitor = py_trees.visitors.SnapshotVisitor()  # what ticked, for the page
        self.session.tree.visitors.append(self._visitor)
        self._watch_devices(cfg, world, camera)
        if world.twin is not None:
            self.frames = LiveFrames(world, ego_fps=cfg.ego_fps, robot_fps=cfg.robot_fps,
                                     robot_camera=cfg.robot_camera,
                                     robot_size_px=cfg.robot_size_px)
        self._publish()
        return self

    def _open_camera(self, cfg: LiveConfig, world: LiveWorld) -> Any:
        """A device camera (``None`` for the world's own); on a real arm it looks around
        first and the scene graph becomes what it saw (live.devices.perceive_with_camera)."""
        if parse_camera(cfg.camera)[0] == "world":
            return None
        camera = build_camera(parse_camera(cfg.camera), world.clock)
        try:
            self.workspace = perceive_with_camera(camera, world.ctx.robot, world.ctx.scene,
                                                  parse_robot(cfg.robot)[0],
                                                  hand_eye=cfg.hand_eye)
        except BaseException:
            camera.close()
            raise
        return camera

    def _watch_devices(self, cfg: LiveConfig, world: LiveWorld, camera: Any = None) -> None:
        """A real robot or camera: watched after every tick (a lost camera stops the arm,
        a robot's reflex or lost connection is said and logged); a camera is the robot
        view."""
        from glance_say_bt.devices.watch import DeviceWatch

        devices: dict[str, Any] = {}
        if parse_robot(cfg.robot)[0] != "world":
            devices["robot"] = world.ctx.robot
        if camera is not None:
            devices["camera"] = camera
            self.frames = CameraFrames(camera, robot_fps=cfg.robot_fps)
        if devices:
            watch = DeviceWatch(devices, stop_on_loss=[n for n in devices if n == "camera"])
            self.session.on_tick.append(watch)
            self.session.log_extras.append(watch.log_extra)
            self.device_watch = watch

    @staticmethod
    def _make_gaze(cfg: LiveConfig, clock: Any) -> Any:
        spec = GazeSpec.parse(cfg.gaze)
        if spec.kind == "mouse":
            return MouseGaze(cfg.ego_size_px)
        return build_device_gaze(spec, clock, cfg.ego_size_px, speed=cfg.gaze_speed)

    def _watch_gaze_device(self) -> None:
        """A gaze device that goes quiet (glasses out of range) stops the arm once, saying
        why; when it comes back, the session says so and takes commands again."""
        connected = bool(getattr(self.gaze, "connected", True))
        if connected == self._gaze_connected:
            return
        self._gaze_connected = connected
        label = getattr(self.gaze, "label", "the gaze device")
        if not connected:
            self.note_input_error(f"{label}: no gaze for a while (glasses off or out of "
                                  "range); the arm stops")
            self.request_stop()
        else:
            self.note_input_error(f"{label}: the gaze is back")

    def _server_voice(self) -> Callable[[str], None] | None:
        from glance_say_bt.dialogue.voice import RobotVoice, espeak_available

        if not espeak_available():
            log.warning("--speak: espeak-ng is not installed; the page speaks the lines")
            return None
        voice = RobotVoice(speak=True, write=lambda text: None)  # the page shows the text
        return voice.say

    def start(self) -> None:
        """Run the tick loop (and the camera streams) on threads of their own."""
        if self.session is None:
            self.setup()
        if self._thread is None:
            if self.frames is not None:
                self.frames.start()
            self._thread = threading.Thread(target=self._run, name="live-ticks", daemon=True)
            self._thread.start()

    def close(self) -> None:
        """Stop ticking, brake the arm (the safe state), stop the streams, close the log."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self.frames is not None:
            self.frames.stop()
        if self.session is not None:
            with self._tick_lock:
                try:
                    self.session.world.ctx.robot.stop()
                finally:
                    self.session.close()
        if getattr(self, "microphone", None) is not None:
            self.microphone.close()
        close_gaze = getattr(getattr(self, "gaze", None), "close", None)
        if callable(close_gaze):  # a device (a stream's receiver) lets go
            close_gaze()
        if self.world is not None:
            self.world.close()

    def __enter__(self) -> LiveSession:
        return self.setup()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ inputs (any thread)
    def post_gaze(self, x: Any, y: Any, seq: int | None = None) -> int:
        """A mouse sample in ego-image pixels (``None, None``: a blink). Raises
        :class:`~glance_say_bt.live.inputs.InputError` naming a bad value."""
        try:
            taken = self.gaze.push(x, y, seq)
        except InputError as exc:
            self.note_input_error(str(exc))
            raise
        self._gaze_in[taken] = self.wall_clock()
        if len(self._gaze_in) > 100:
            for old in sorted(self._gaze_in)[:-50]:
                self._gaze_in.pop(old, None)
        return taken

    def post_say(self, text: Any) -> Utterance:
        """A typed line; raises :class:`~glance_say_bt.live.inputs.InputError` if empty."""
        try:
            return self.dialogue.hear_text(text)
        except InputError as exc:
            self.note_input_error(str(exc))
            raise

    def post_audio(self, wav: bytes) -> list[Utterance]:
        """A whole WAV recording, heard as if it ended now (``POST /audio``)."""
        try:
            return self.microphone.transcribe_wav(wav)
        except (InputError, AudioError) as exc:
            self.note_input_error(str(exc))
            raise

    def push_pcm(self, chunk: bytes) -> None:
        """A chunk of the page's microphone stream (16 kHz, 16-bit, mono)."""
        try:
            self.microphone.push_pcm(chunk)
        except (InputError, AudioError) as exc:
            self.note_input_error(str(exc))
            raise

    def note_input_error(self, message: str) -> None:
        """A refused input (any thread): shown on the page and written into the next tick's
        run-log line (``extra.input_errors``), so the log keeps what a person tried."""
        with self._errors_lock:
            if self._errors_to_log and self._errors_to_log[-1][0] == message:
                self._errors_to_log[-1][1] += 1  # a flood (a watcher's microphone) counted
                return
            self._errors_to_log.append([message, 1])
        self.input_errors.append(message)

    def _drain_input_errors(self) -> dict[str, Any]:
        with self._errors_lock:
            errors, self._errors_to_log = self._errors_to_log, []
        lines = [m if n == 1 else f"{m} (×{n})" for m, n in errors]
        return {"input_errors": lines} if lines else {}

    def end_of_speech(self) -> None:
        self.microphone.end_of_speech()

    def request_stop(self) -> None:
        """The Stop button: heard as "stop" on the next tick, which pre-empts everything."""
        self.dialogue.hear(Utterance("stop", self.world.clock.now_s()), via="button")

    def add_listener(self, callback: Callable[[dict[str, Any]], None]) -> None:
        """``callback(state)`` after every tick, on the tick thread: keep it short."""
        self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[dict[str, Any]], None]) -> None:
        if callback in self._listeners:
            self._listeners.remove(callback)

    @property
    def state(self) -> dict[str, Any]:
        """The page's view of the session after the last tick (see
        :mod:`glance_say_bt.live.state`)."""
        return self._state

    # ------------------------------------------------------------------ the tick thread
    def step(self) -> dict[str, Any]:
        """One tick now: heard speech in, tree and physics, frames offered, state out."""
        with self._tick_lock:
            self.microphone.pump()
            t0 = time.perf_counter()
            self.session.tick()
            self.tick_ms.append((time.perf_counter() - t0) * 1000.0)
            now_s = self.session.clock.now_s()
            self._rt.append((self.wall_clock(), now_s))
            self._note_gaze_taken()
            self._watch_gaze_device()
            self._note_outcome()
            if self.frames is not None and self.frames.due(now_s):
                self.frames.offer(now_s)
            return self._publish()

    def _run(self) -> None:
        period = 1.0 / self.config.rate_hz
        next_wall = self.wall_clock()
        while not self._stop.is_set():
            try:
                self.step()
            except Exception:  # Session.tick recovers from tree errors; this is the rest
                log.exception("live tick failed")
            next_wall += period
            delay = next_wall - self.wall_clock()
            if delay < -MAX_LAG_S:
                self.lagged += 1
                self._lag_wall_s.append(self.wall_clock())
                next_wall = self.wall_clock()
            elif delay > 0:
                self._stop.wait(delay)

    def _note_gaze_taken(self) -> None:
        seq = self.gaze.taken_seq
        arrived = self._gaze_in.pop(seq, None)
        if arrived is not None:
            self.gaze_ms.append((self.wall_clock() - arrived) * 1000.0)

    def _note_outcome(self) -> None:
        storage = py_trees.blackboard.Blackboard.storage
        command = storage.get(keys.COMMAND)
        if command is not None and getattr(command, "text", None):
            self._command_text = command.text
        outcome = storage.get(keys.OUTCOME)
        if outcome and outcome != self._last_outcome:
            done = outcome == "done"
            reason = None if done else outcome.removeprefix("failed: ")
            self.outcomes.append({"command": self._command_text, "status": "done" if done
                                  else "failed", "reason": reason,
                                  "t": round(self.session.clock.now_s(), 3)})
            del self.outcomes[:-20]
        self._last_outcome = outcome or None

    def metrics(self) -> dict[str, Any]:
        """Tick times (ms), the real-time factor over the last ticks, the stream frame
        rates, and the server-side gaze latency (arrival → taken by the tree, ms)."""
        ticks = np.asarray(self.tick_ms) if self.tick_ms else np.zeros(1)
        rt = None
        if len(self._rt) >= 2:
            (w0, s0), (w1, s1) = self._rt[0], self._rt[-1]
            rt = round((s1 - s0) / (w1 - w0), 3) if w1 > w0 else None
        gaze = np.asarray(self.gaze_ms) if self.gaze_ms else None
        fps = self.frames.fps() if self.frames is not None else {"ego": None, "robot": None}
        return {
            "ticks": self.session.ticks if self.session is not None else 0,
            "tick_p50_ms": round(float(np.percentile(ticks, 50)), 3),
            "tick_p99_ms": round(float(np.percentile(ticks, 99)), 3),
            "tick_max_ms": round(float(ticks.max()), 3),
            "real_time_factor": rt,
            "ego_fps": fps["ego"], "robot_fps": fps["robot"],
            "gaze_taken_p95_ms": None if gaze is None else round(float(np.percentile(gaze, 95)),
                                                                  1),
            "lagged": self.lagged,
            "lagging": sum(1 for t in self._lag_wall_s if self.wall_clock() - t <= LAG_WINDOW_S),
        }

    def _publish(self) -> dict[str, Any]:
        session = self.session
        errors = [f"t={t:.1f} s: {m}" for t, m in session.errors[-5:]]
        errors += list(self.input_errors)[-5:]
        if self.frames is not None:
            errors += self.frames.errors[-3:]
        frames = {v: (f.seq if (f := self.frames.latest(v)) else 0) for v in ("ego", "robot")} \
            if self.frames is not None else {}
        state = build_state(
            t_s=session.clock.now_s(), world=self.config.world,
            image_px=self.config.ego_size_px, storage=py_trees.blackboard.Blackboard.storage,
            tree=session.tree, visited=self._visitor.visited, scene=self.world.ctx.scene,
            dialogue=[line.as_dict() for line in self.dialogue.lines],
            question=self.dialogue.last_question, outcomes=self.outcomes,
            gaze=self.gaze.current, gaze_seq=self.gaze.taken_seq, metrics=self.metrics(),
            errors=errors, frames=frames)
        self._state = state
        for listener in list(self._listeners):
            try:
                listener(state)
            except Exception:  # a closed page must not stop the tree
                log.exception("a state listener failed")
        return state
