"""The simplest simulated user, for benchmarks that script what is looked at and said: eyes
on one object's ellipse centre (with noise), and answers that follow the robot's questions.

Why apart from :mod:`glance_say_bt.sim.user` (the eye-model user with saccades and head
turns): throughput benchmarks and task runs need a user whose behaviour is trivially
stated, so that what they measure is the tree, not the user model.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from glance_say_bt.clock import Clock
from glance_say_bt.dialogue.io import ScriptedDialogue, Utterance
from glance_say_bt.intent.geometry import Ellipse


class FollowingGaze:
    """A :class:`~glance_say_bt.sources.GazeSource`: the gaze sits on :attr:`target`'s
    ellipse centre plus Gaussian noise of ``noise_px`` (the test kit's model); no gaze
    when the target is not in view."""

    def __init__(self, rng: np.random.Generator, noise_px: float = 6.0) -> None:
        self.rng, self.noise_px = rng, float(noise_px)
        self.target: str | None = None

    def gaze(self, t_s: float, ellipses: Mapping[str, Ellipse]) -> tuple[float, float] | None:
        ell = ellipses.get(self.target) if self.target is not None else None
        if ell is None:
            return None
        dx, dy = self.rng.normal(0.0, self.noise_px, 2)
        return (ell.cx + float(dx), ell.cy + float(dy))


class AnsweringDialogue:
    """A :class:`~glance_say_bt.dialogue.io.ScriptedDialogue` whose user says the queued
    replies to "Shall I …?", answers a "which ...?" question by naming the object meant
    (:attr:`meaning`, e.g. "the box"), and any other question, or "tell me again", by
    saying their command again (``repeat_when_unclear``: a misheard verb), as a person
    would."""

    def __init__(self, clock: Clock, reply_delay_s: float) -> None:
        self.inner = ScriptedDialogue(clock, reply_delay_s=reply_delay_s,
                                      repeat_when_unclear=True)
        self.meaning: str | None = None

    def say(self, text: str) -> None:
        low = text.rstrip().lower()
        if low.endswith("?") and not low.startswith("shall i") and "which" in low \
                and self.meaning is not None:
            self.inner.answer_next(self.meaning)
        self.inner.say(text)

    def poll(self) -> Utterance | None:
        return self.inner.poll()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)
