"""The simulated user of the task benchmark: one person behind the gaze source and the
dialogue, whose behaviour is stated by :class:`UserParams` and drawn from a seeded rng.

What they do, for any front-end (:mod:`glance_say_bt.trees.frontends`):

- **Where they look.** Every tick the front-end's user strategy
  (:meth:`FrontEnd.user_gaze`) names what a user of that interface would look at now (an
  object, a gaze button). When it changes, the eyes get there after a *look* reaction
  time (visual search + saccade), drawn from ``look_s``; until then they stay where they
  were. The gaze sample is the centre of that thing's ellipse plus Gaussian noise of
  ``gaze_noise_px``; nothing (a dropout) when it is out of view.
- **When and how they speak.** The step's command (:meth:`FrontEnd.utterance`) starts
  ``speech_onset_s`` after the eyes first reach what they look at for it (the eye-voice
  span) and lasts ``words / words_per_s``; the robot hears it at its end, each word with
  its time (``speech="text"``), or as espeak-ng audio decoded by pocketsphinx
  (``speech="audio"``, :class:`~glance_say_bt.dialogue.speech.VoicedDialogue`). The eyes
  stay on the object while it is named ("put *this* there") and leave for a destination
  :data:`DESTINATION_LEAD_S` before the words that name it (:func:`destination_word`:
  "there", "into *that bowl*"), not earlier than :data:`SPEECH_LEAD_S` before speaking, so
  they rest on it while it is said.
- **How they answer.** "Shall I …?" is judged from what a person at the table can know,
  never from the tree's blackboard (:mod:`glance_say_bt.harness.arm_watch`): the class
  names the question says, and where the gripper is heading or what it is above when it
  pauses, seen with a stated error (``judge_noise_m``, ``heading_noise_deg``,
  ``confusion_radius_m``). The answer starts ``reply_s`` after the question, or later when
  the arm's motion does not yet show which of several look-alikes it means (at most
  ``max_watch_s`` more); "yes" or "no" is then flipped with ``false_no_rate`` /
  ``false_yes_rate`` (slips). Any other question ("which one?") is answered by naming the
  object meant (its colour too where a look-alike stands on the table; as the front-end's
  ``refer`` would, for one without pointing).
- **Misspeaking.** With ``misspeak_rate`` a command names a wrong class: its first class
  name is said as another class on the table ("pour the bowl into the bowl").

Reaction times are log-normal (:class:`LogNormal`: median and the log's sigma), the usual
shape of human response-time distributions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from glance_say_bt.camera import Ellipse
from glance_say_bt.clock import Clock
from glance_say_bt.dialogue.io import Utterance, Word
from glance_say_bt.harness.arm_watch import ArmTrack, WatchParams, judge_offer, scene_of
from glance_say_bt.trees.frontends import FrontEnd, GuiState, StepGoal, UserView

DESTINATION_LEAD_S = 0.8  # the eyes leave for a destination this long before naming it
SPEECH_LEAD_S = 0.3  # ... but never earlier than this before the command starts
#: words after which a command names its destination ("into that bowl", "and that block"),
#: and the words that are the destination ("put this there")
_TO_WORDS = frozenset({"into", "in", "on", "onto", "to", "inside", "and", "with"})
_PLACE_WORDS = frozenset({"there", "here"})


def destination_word(text: str) -> int:
    """The index of the word that starts the destination's phrase in a command ("there";
    the word after the last "into", "on", "and" ...); 0 when it names none."""
    words = [w.strip(".,!?").lower() for w in text.split()]
    for i in range(len(words) - 1, -1, -1):
        if words[i] in _PLACE_WORDS:
            return i
        if words[i] in _TO_WORDS and i + 1 < len(words):
            return i + 1
    return 0


@dataclass(frozen=True)
class LogNormal:
    """A positive duration: ``median_s * exp(sigma * N(0, 1))``; ``sigma=0`` is fixed."""

    median_s: float
    sigma: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.median_s) and self.median_s >= 0):
            raise ValueError(f"LogNormal median must be finite and >= 0, got {self.median_s!r}")
        if not (math.isfinite(self.sigma) and self.sigma >= 0):
            raise ValueError(f"LogNormal sigma must be finite and >= 0, got {self.sigma!r}")

    def sample(self, rng: np.random.Generator) -> float:
        if self.sigma == 0.0:
            return float(self.median_s)
        return float(self.median_s * math.exp(self.sigma * rng.standard_normal()))

    def __str__(self) -> str:
        return f"lognormal(median {self.median_s:g} s, sigma {self.sigma:g})"


@dataclass(frozen=True)
class UserParams:
    """The simulated user's behaviour; the defaults are the benchmark's stated user."""

    look_s: LogNormal = LogNormal(0.35, 0.3)  # a new thing to look at -> eyes on it
    speech_onset_s: LogNormal = LogNormal(0.6, 0.3)  # eyes on it -> starts speaking
    reply_s: LogNormal = LogNormal(0.7, 0.3)  # a question -> starts answering
    words_per_s: float = 2.5  # ~150 words per minute
    gaze_noise_px: float = 6.0
    false_no_rate: float = 0.0  # a slip: says "no" to an offer judged right
    false_yes_rate: float = 0.0  # a slip: says "yes" to an offer judged wrong
    misspeak_rate: float = 0.0  # a command says a wrong class name
    # watching the arm (arm_watch): position error when it pauses, direction error while
    # it moves, objects closer than this to the nearest one's distance look the same
    judge_noise_m: float = 0.015
    heading_noise_deg: float = 8.0
    confusion_radius_m: float = 0.03
    pause_speed_mps: float = 0.03  # slower than this in the table plane: paused
    max_watch_s: float = 3.0  # the longest wait past reply_s for the motion to show which
    speech: str = "text"  # or "audio": espeak-ng through the recogniser
    voice: str = "en-us"

    def __post_init__(self) -> None:
        if not self.words_per_s > 0:
            raise ValueError(f"words_per_s must be > 0, got {self.words_per_s!r}")
        for name in ("false_no_rate", "false_yes_rate", "misspeak_rate"):
            rate = getattr(self, name)
            if not 0.0 <= rate <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {rate!r}")
        for name in ("judge_noise_m", "heading_noise_deg", "confusion_radius_m",
                     "pause_speed_mps", "max_watch_s", "gaze_noise_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if self.speech not in ("text", "audio"):
            raise ValueError(f"speech must be 'text' or 'audio', got {self.speech!r}")

    def describe(self) -> dict[str, str]:
        """The assumptions in words, for tables and reports."""
        return {
            "look (eyes reach a new thing)": str(self.look_s),
            "speech onset after the look": str(self.speech_onset_s),
            "speaking rate": f"{self.words_per_s:g} words/s",
            "answer delay": str(self.reply_s),
            "gaze noise": f"{self.gaze_noise_px:g} px",
            "judging the offer": f"watches the arm (position error {self.judge_noise_m * 100:g} "
                                 f"cm when it pauses, heading error "
                                 f"{self.heading_noise_deg:g} deg while it moves, look-alikes "
                                 f"within {self.confusion_radius_m * 100:g} cm confused, waits "
                                 f"<= {self.max_watch_s:g} s) and hears the class names",
            "slips": f"false no {self.false_no_rate:.0%}, false yes "
                     f"{self.false_yes_rate:.0%}, misspoken commands "
                     f"{self.misspeak_rate:.0%}",
            "speech": "espeak-ng audio through pocketsphinx" if self.speech == "audio"
                      else "text with word times",
        }

    def watch(self) -> WatchParams:
        """How this user perceives the arm (:mod:`glance_say_bt.harness.arm_watch`)."""
        return WatchParams(self.judge_noise_m, self.heading_noise_deg,
                           self.confusion_radius_m, self.pause_speed_mps,
                           max_watch_s=self.max_watch_s)


@dataclass
class WorldView:
    """What the user sees of the world besides the ego view: the objects on the table
    (true positions, labels, colours, footprints), the gripper and what it holds, and the
    front-end's display. Nothing of the tree's reasoning: the offer is judged by watching
    the arm (:mod:`glance_say_bt.harness.arm_watch`)."""

    object_pos_m: Callable[[str], tuple[float, float, float] | None]
    tcp_pos_m: Callable[[], tuple[float, float, float]]
    holding: Callable[[], str | None]
    gui: Callable[[], GuiState | None]
    label: Callable[[str], str]
    objects: Callable[[], tuple[str, ...]] = tuple
    radius_m: Callable[[str], float] = lambda _obj: 0.0
    colour: Callable[[str], str | None] = lambda _obj: None


@dataclass
class SimulatedUser:
    """A :class:`~glance_say_bt.sources.GazeSource` and a text
    :class:`~glance_say_bt.dialogue.io.DialogueIO` for one person (see the module doc)."""

    clock: Clock
    frontend: FrontEnd
    world: WorldView
    rng: np.random.Generator
    params: UserParams = field(default_factory=UserParams)
    said: list[tuple[float, str]] = field(default_factory=list)  # what the robot said
    heard: list[Utterance] = field(default_factory=list)  # what the user said, as heard

    def __post_init__(self) -> None:
        self.goal: StepGoal | None = None
        self._step_t0 = 0.0
        self._looking_at: str | None = None  # where the eyes are
        self._want: str | None = None  # where they are going
        self._arrive_s = math.inf
        self._first_look_s: float | None = None
        self._speech_at: float | None = None  # when the step's command starts
        self._speech_end: float | None = None
        self._spoken = False
        self._pending: list[tuple[float, Utterance]] = []
        self._said_text: str | None = None
        self._ego: Mapping[str, Ellipse] = {}
        self._track = ArmTrack()
        # the watching user's own draws (perception of the arm, misspeaking), spawned so the
        # gaze and timing draws of self.rng stay what they were without them
        try:
            self._eye_rng = self.rng.spawn(1)[0]
        except (AttributeError, TypeError, ValueError):  # a generator without a seed sequence
            self._eye_rng = np.random.default_rng(0)
        # "Shall I …?" not yet answered: question, answer due, slip draw, looked at already
        self._judging: list[tuple[str, float, float, bool]] = []

    # ------------------------------------------------------------------ the step
    def begin_step(self, goal: StepGoal) -> None:
        self.goal = goal
        self._step_t0 = self.clock.now_s()
        self._first_look_s = self._speech_at = self._speech_end = None
        self._spoken = False
        self._said_text = None  # the command as said (misspoken or not)
        self._judging = []  # a question of the last step is not answered in this one
        self._want = None

    def observe(self) -> None:
        """Once per tick, after the tree's tick: watch the arm, decide where the eyes go and
        when to speak."""
        now = self.clock.now_s()
        self._track.add(now, self.world.tcp_pos_m())
        self._judge_due(now)
        if self.goal is None:
            return
        if self.frontend.uses_gaze:
            want = self.frontend.user_gaze(self._view(now))
            if want != self._want:
                self._want = want
                self._arrive_s = now + self.params.look_s.sample(self.rng)
            if self._want != self._looking_at and now >= self._arrive_s:
                self._looking_at = self._want
            if self._first_look_s is None and self._looking_at is not None \
                    and self._looking_at == self._want:
                self._first_look_s = now
        elif self._first_look_s is None:
            self._first_look_s = now + self.params.look_s.sample(self.rng)  # finds words
        self._maybe_speak(now)

    def _view(self, now: float) -> UserView:
        assert self.goal is not None
        due = False
        if self._speech_at is not None:
            text = self._said_text or self.frontend.utterance(self.goal) or ""
            word_s = self._speech_at + destination_word(text) / self.params.words_per_s
            due = now >= max(self._speech_at - SPEECH_LEAD_S, word_s - DESTINATION_LEAD_S)
        if not self.frontend.uses_speech:
            due = False
        return UserView(self.goal, self._ego, self.world.gui(), self.world.holding(),
                        self.world.object_pos_m, self.world.tcp_pos_m(),
                        now - self._step_t0, destination_due=due)

    def _maybe_speak(self, now: float) -> None:
        if self._spoken or self.goal is None or self._first_look_s is None:
            return
        text = self.frontend.utterance(self.goal)
        if not text:
            self._spoken = True
            return
        if self._speech_at is None:
            if self.params.misspeak_rate > 0 and \
                    self._eye_rng.random() < self.params.misspeak_rate:
                text = self._misspoken(text)
            self._said_text = text
            self._speech_at = max(now, self._first_look_s) + \
                self.params.speech_onset_s.sample(self.rng)
            self._speech_end = self._speech_at + len(text.split()) / self.params.words_per_s
        if now >= self._speech_at:
            self._spoken = True
            self._queue(self._said_text or text, self._speech_at)

    def _misspoken(self, text: str) -> str:
        """``text`` with its first class name said as another class on the table (the
        text itself when it names no class, or the table has no other)."""
        from glance_say_bt.harness.arm_watch import mentioned_labels

        labels = sorted({self.world.label(o) for o in self.world.objects()})
        said = mentioned_labels(text, labels)
        others = [lab for lab in labels if said and lab != said[0]]
        if not others:
            return text
        wrong = others[int(self._eye_rng.integers(len(others)))]
        return text.replace(said[0].replace("_", " "), wrong.replace("_", " "), 1)

    def _queue(self, text: str, onset_s: float) -> None:
        """Say ``text`` from ``onset_s``; the robot hears it when the last word ends."""
        words = text.split()
        per = 1.0 / self.params.words_per_s
        timed = tuple(Word(w, onset_s + i * per, onset_s + (i + 1) * per)
                      for i, w in enumerate(words))
        end = timed[-1].end_s if timed else onset_s
        self._pending.append((end, Utterance(text, onset_s, timed)))
        self._pending.sort(key=lambda item: item[0])

    @property
    def command_spoken_s(self) -> float | None:
        """When the step's command ended (heard), relative to the step's start."""
        return None if self._speech_end is None or not self._spoken \
            else self._speech_end - self._step_t0

    # ------------------------------------------------------------------ GazeSource
    def gaze(self, t_s: float, ellipses: Mapping[str, Ellipse]) -> tuple[float, float] | None:
        self._ego = {k: v for k, v in ellipses.items() if not k.startswith("button:")}
        if not self.frontend.uses_gaze or self._looking_at is None:
            return None
        ell = ellipses.get(self._looking_at)
        if ell is None:
            return None
        cx, cy = visible_point(self._looking_at, ellipses)
        dx, dy = self.rng.normal(0.0, self.params.gaze_noise_px, 2)
        return (cx + float(dx), cy + float(dy))

    # ------------------------------------------------------------------ DialogueIO
    def say(self, text: str) -> None:
        now = self.clock.now_s()
        self.said.append((now, text))
        if not text.rstrip().endswith("?") or self.goal is None:
            return
        reply_at = now + self.params.reply_s.sample(self.rng)
        if text.lower().startswith("shall i"):
            # judged from the arm and the words when the answer is due (_judge_due)
            self._judging.append((text, reply_at, float(self.rng.random()), False))
        elif self.frontend.uses_speech:
            refer = getattr(self.frontend, "refer", None)  # a front-end without pointing
            name = refer(self.goal.target) if callable(refer) else self._name(self.goal.target)
            self._queue(name, reply_at)

    def _name(self, obj: str) -> str:
        """The object as a person names it: its class, with its colour where another of
        its class stands on the table and differs in colour."""
        label = self.world.label(obj)
        colour = self.world.colour(obj)
        rivals = [o for o in self.world.objects() if o != obj and self.world.label(o) == label]
        if colour and rivals and any(self.world.colour(o) != colour for o in rivals):
            return f"the {colour} {label}"
        return f"the {label}"

    def _judge_due(self, now: float) -> None:
        """Answer every "Shall I …?" whose answer is due and whose offer the user can judge
        now; the rest wait for the arm to show more (``max_watch_s`` at most)."""
        if not self._judging or self.goal is None:
            return
        waiting = []
        for question, due, slip, looked in self._judging:
            if now < due:
                waiting.append((question, due, slip, looked))
                continue
            scene = scene_of(self.world.objects(), self.world.label, self.world.object_pos_m,
                             self.world.radius_m, self.world.holding())
            answer = judge_offer(question, self.goal.objects, self.goal.action, scene,
                                 self._track, self._eye_rng, self.params.watch(), now - due)
            if answer is None:
                waiting.append((question, due, slip, True))
                continue
            right = answer == "yes"
            if slip < (self.params.false_no_rate if right else self.params.false_yes_rate):
                right = not right
            # the user watched during their reaction time: an offer clear at the first look
            # is answered on time, one that took more watching when it became clear
            self._queue("yes" if right else "no", now if looked else due)
        self._judging = waiting

    def poll(self) -> Utterance | None:
        now = self.clock.now_s()
        self._judge_due(now)
        if self._pending and self._pending[0][0] <= now:
            _, utterance = self._pending.pop(0)
            self.heard.append(utterance)
            return utterance
        return None


_DISC = [(r * np.cos(a), r * np.sin(a)) for r in (0.0, 0.35, 0.6, 0.8)
         for a in np.linspace(0.0, 2 * np.pi, 1 if r == 0.0 else 12, endpoint=False)]


def visible_point(key: str, ellipses: Mapping[str, Ellipse]) -> tuple[float, float]:
    """Where a person looks to look at ``key``: its ellipse's centre, unless another
    outline in front of it covers that (a bottle before the plate, a block in the bowl),
    then the point of its ellipse nearest the centre that no smaller outline covers."""
    ell = ellipses[key]
    others = [o for k, o in ellipses.items() if k != key and o.a * o.b < ell.a * ell.b]
    if not others:
        return (ell.cx, ell.cy)
    c, s = np.cos(ell.angle), np.sin(ell.angle)
    for u, v in _DISC:
        x, y = ell.a * u, ell.b * v
        point = (ell.cx + c * x - s * y, ell.cy + s * x + c * y)
        if not any(o.contains(point) for o in others):
            return point
    return (ell.cx, ell.cy)
