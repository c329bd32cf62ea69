"""The confirmation dialogue as a subtree (paper §III-C).

After a command the arm goes to the inferred target (with shared control: commits to it
along the paper's ``v_post``, see :mod:`glance_say_bt.trees.shared_control`; without: hovers
above it) and asks for confirmation:
*yes* → execute; *no* → go to the object of second-highest confidence and ask again;
*no* again → return home, reset intent and wait for the next glance. When it asks (at the
object, as the arm sets off, or not at all) is the confirmation protocol,
:mod:`glance_say_bt.trees.confirm`. An ambiguous or incomplete command gets a clarifying
question first. "Stop" is not handled here: the root's stop branch pre-empts this whole
subtree at any tick.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import py_trees
from py_trees.common import Access, Status

from glance_say_bt.clock import Clock
from glance_say_bt.control.shared import SharedControlConfig
from glance_say_bt.dialogue.answers import classify_reply
from glance_say_bt.dialogue.io import DialogueIO, Utterance
from glance_say_bt.dialogue.matcher import CommandMatch, CommandMatcher, IntentSnapshot
from glance_say_bt.dialogue.refusal import refuse_by_matcher
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.primitives.jobs import Job
from glance_say_bt.registry import PrimitiveRegistry
from glance_say_bt.topology.relations import STATIC_PREDICATES, parse_conditions
from glance_say_bt.trees import keys
from glance_say_bt.trees.arm import GoHome, SetDownHeld
from glance_say_bt.trees.confirm import (
    DEFAULT_CONFIRM,
    ConfirmProtocol,
    confirmed_branch,
    go_to_offer,
    resolve_confirm,
)
from glance_say_bt.trees.planner import NoPlan, PlanNode, plan, release_blackboards
from glance_say_bt.trees.sensing import read
from glance_say_bt.trees.shared_control import await_command


class BlackboardLeaf(py_trees.behaviour.Behaviour):
    """A leaf that declares its blackboard keys up front (``READS``, ``WRITES``), so the
    blackboard view documents the data flow: the dialogue's and the front-ends' leaves."""

    READS: tuple[str, ...] = ()
    WRITES: tuple[str, ...] = ()

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.bb = self.attach_blackboard_client(name)
        for key in self.READS:
            self.bb.register_key(key, access=Access.READ)
        for key in self.WRITES:
            self.bb.register_key(key, access=Access.WRITE)

    def intent_snapshot(self) -> IntentSnapshot:
        """What gaze says now, with the recent history for words said a moment ago (the
        leaf must read RANKED, CONFIDENCE and HISTORY)."""
        return IntentSnapshot(
            tuple(read(self.bb, keys.RANKED, ())),
            dict(read(self.bb, keys.CONFIDENCE, {})),
            read(self.bb, keys.HISTORY),
        )

    def take_utterance(self) -> Utterance | None:
        """The waiting utterance, consumed so no other leaf answers it twice."""
        utterance = read(self.bb, keys.UTTERANCE)
        if utterance is not None:
            self.bb.set(keys.UTTERANCE, None)
        return utterance


class MatchingLeaf(BlackboardLeaf):
    """A leaf that runs the command matcher (a sentence encoding: 5-100 ms, more on a busy
    machine) off the tick, on ``ctx.jobs`` (:mod:`glance_say_bt.primitives.jobs`), and takes
    the match on a later tick; halting it drops the pending match."""

    ctx: PrimitiveContext
    _match_job: Job | None = None
    _match_fresh = False

    def _start_match(self, fn: Callable[..., CommandMatch], *args: object) -> None:
        self._drop_match()
        self._match_job, self._match_fresh = self.ctx.jobs.submit(fn, *args), True

    def _taken_match(self) -> CommandMatch | None:
        """The match once a later tick finds it done (``None`` while none is pending or it
        still runs); a matcher that raised raises here, on the tick, as it did in it."""
        job = self._match_job
        if job is None or self._match_fresh or not job.done():
            self._match_fresh = False
            return None
        self._match_job = None
        return job.result()

    def _checked(self, match: CommandMatch) -> CommandMatch:
        """``match``, or its refusal with the reason when what it names cannot take its part
        ("pour the cup onto the table": a table holds nothing), before any motion for it
        (:func:`~glance_say_bt.dialogue.refusal.refuse_by_matcher`)."""
        return refuse_by_matcher(match, self.ctx.scene, getattr(self, "matcher", None))

    def _drop_match(self) -> None:
        if self._match_job is not None:
            self._match_job.cancel()
            self._match_job = None

    def terminate(self, new_status: Status) -> None:
        self._drop_match()


class HearCommand(MatchingLeaf):
    """Waits for an utterance and matches it to a primitive with gaze filling the objects
    (the match off the tick: see :class:`MatchingLeaf`)."""

    READS = (keys.RANKED, keys.CONFIDENCE, keys.HISTORY)
    WRITES = (keys.UTTERANCE, keys.COMMAND, keys.OUTCOME)

    def __init__(self, matcher: CommandMatcher, ctx: PrimitiveContext, name: str = "HearCommand"):
        super().__init__(name)
        self.matcher, self.ctx = matcher, ctx

    @property
    def awaits_command(self) -> bool:
        """The interaction's start (``Session.waiting_for_command``) until an utterance is
        heard: while it is being matched the interaction has begun."""
        return self._match_job is None

    def initialise(self) -> None:
        self._drop_match()
        self.feedback_message = "waiting for a command"

    def update(self) -> Status:
        if self._match_job is None:
            utterance = self.take_utterance()
            if utterance is None:
                return Status.RUNNING
            self._heard = utterance
            self._start_match(self.matcher.match, utterance, self.ctx.scene,
                              self.intent_snapshot())
            self.feedback_message = f"understanding {utterance.text!r}"
        match = self._taken_match()
        if match is None:
            return Status.RUNNING
        match = self._checked(match)
        utterance = self._heard
        self.bb.set(keys.COMMAND, match)
        self.bb.set(keys.OUTCOME, "")  # a new interaction; its leaves say how it ends
        self.feedback_message = f"heard {utterance.text!r}: {match.kind}"
        return Status.SUCCESS


class CommandIsComplete(BlackboardLeaf):
    """SUCCESS when the command names a primitive with every parameter filled."""

    READS = (keys.COMMAND,)

    def update(self) -> Status:
        match: CommandMatch | None = read(self.bb, keys.COMMAND)
        if match is not None and match.kind == "command":
            self.feedback_message = f"command: {match.describe(None)}"
            return Status.SUCCESS
        self.feedback_message = "command needs clarifying" if match else "no command"
        return Status.FAILURE


class Clarify(MatchingLeaf):
    """Asks the matcher's question, waits for the answer and matches again with both.

    FAILURE (the robot says it did not understand) after ``max_questions`` questions, and
    when no answer comes within ``answer_timeout_s`` of a question (on ``clock``; without a
    clock it waits as long as it takes).
    """

    READS = (keys.RANKED, keys.CONFIDENCE, keys.HISTORY)
    WRITES = (keys.UTTERANCE, keys.COMMAND, keys.OUTCOME)
    _cancelled = False

    def __init__(
        self,
        matcher: CommandMatcher,
        ctx: PrimitiveContext,
        dialogue: DialogueIO,
        max_questions: int = 2,
        name: str = "Clarify",
        *,
        clock: Clock | None = None,
        answer_timeout_s: float = 20.0,
    ):
        super().__init__(name)
        self.matcher, self.ctx, self.dialogue = matcher, ctx, dialogue
        self.max_questions = max_questions
        self.clock, self.answer_timeout_s = clock, float(answer_timeout_s)
        self.asked = 0
        self._asked_at_s = 0.0

    def initialise(self) -> None:
        self._drop_match()
        self.asked = 0
        match: CommandMatch | None = read(self.bb, keys.COMMAND)
        self._cancelled = match is not None and match.kind == "no" and match.cancel
        if not self._cancelled:  # "never mind" as the command: nothing to ask
            self._ask()

    def _called_off(self, match: CommandMatch) -> Status:
        """"never mind", "don't do that" answering the question: the request is off (the
        subtree's give-up branch says so and goes home)."""
        self.bb.set(keys.OUTCOME, "cancelled")
        self.feedback_message = f"called off: {match.text!r}"
        return Status.FAILURE

    def _ask(self) -> None:
        match: CommandMatch = read(self.bb, keys.COMMAND)
        question = match.question if match and match.question else "What should I do?"
        self.dialogue.say(question)
        self.asked += 1
        self._asked_at_s = self.clock.now_s() if self.clock is not None else 0.0
        self.feedback_message = f"asked: {question}"

    def update(self) -> Status:
        if self._cancelled:
            return self._called_off(read(self.bb, keys.COMMAND))
        if self._match_job is None:
            utterance = self.take_utterance()
            if utterance is None:
                return self._waiting()
            previous: CommandMatch | None = read(self.bb, keys.COMMAND)
            snapshot = self.intent_snapshot()
            if previous is None:
                self._start_match(self.matcher.match, utterance, self.ctx.scene, snapshot)
            else:
                # "pour" answering "put or pour?", "the bowl" answering "into which
                # container?"
                self._start_match(self.matcher.clarify, previous, utterance, self.ctx.scene,
                                  snapshot)
            self.feedback_message = f"understanding {utterance.text!r}"
        match = self._taken_match()
        if match is None:
            return Status.RUNNING
        return self._answered(self._checked(match))

    def _waiting(self) -> Status:
        if self.clock is not None and \
                self.clock.now_s() - self._asked_at_s > self.answer_timeout_s:
            self.dialogue.say("I did not hear an answer. Tell me again when you are ready.")
            self.bb.set(keys.OUTCOME, "not understood: no answer")
            self.feedback_message = f"no answer within {self.answer_timeout_s:g} s"
            return Status.FAILURE
        return Status.RUNNING

    def _answered(self, match: CommandMatch) -> Status:
        self.bb.set(keys.COMMAND, match)
        if match.kind == "command":
            self.feedback_message = f"clarified: {match.describe(self.ctx.scene)}"
            return Status.SUCCESS
        if match.kind == "no" and (match.cancel or match.negated):
            return self._called_off(match)
        if self.asked >= self.max_questions:
            self.dialogue.say("Sorry, I did not understand. Please tell me again.")
            self.bb.set(keys.OUTCOME, "not understood")
            self.feedback_message = f"still unclear after {self.asked} questions"
            return Status.FAILURE
        self._ask()
        return Status.RUNNING


class ChooseCandidates(BlackboardLeaf):
    """Objects to offer, best first: the command's object, then the other intents by
    confidence, then the remaining objects by confidence. Objects that gaze brought in but
    the command cannot apply to (a plate for "pick it up": its primitive needs
    ``graspable(x)``) are skipped, and so are the objects the command's other parameters
    name (the second offer for "swap the box and the bottle" is never the bottle); an
    object named in the command is kept, so the plan can say why it cannot be done."""

    READS = (keys.COMMAND, keys.RANKED, keys.CONFIDENCE)
    WRITES = (keys.CANDIDATES, keys.OUTCOME)

    def __init__(
        self,
        ctx: PrimitiveContext,
        dialogue: DialogueIO,
        name: str = "ChooseCandidates",
        registry: PrimitiveRegistry | None = None,
    ):
        super().__init__(name)
        self.ctx, self.dialogue, self.registry = ctx, dialogue, registry

    def _affords(self, match: CommandMatch | None, obj: str) -> bool:
        """Whether ``obj`` meets the static preconditions on the command's first parameter."""
        if match is None or self.registry is None or match.primitive not in self.registry:
            return True
        spec = self.registry.get(match.primitive)
        first = next(iter(match.params), None) or (spec.params[0].name if spec.params else None)
        if first is None:
            return True
        for cond in parse_conditions(spec.pre):
            static = all(lit.atom.predicate in STATIC_PREDICATES for lit in cond.literals())
            if static and cond.variables == {first}:
                if not cond.bind({first: obj}).holds(self.ctx.scene):
                    return False
        return True

    def update(self) -> Status:
        match: CommandMatch = read(self.bb, keys.COMMAND)
        first_param = next(iter(match.params.values()), None) if match else None
        conf = read(self.bb, keys.CONFIDENCE, {})
        order: list[str] = []
        if isinstance(first_param, str) and self.ctx.scene.has(first_param):
            order.append(first_param)
        named = list(order)
        others = {v for v in list(match.params.values())[1:] if isinstance(v, str)} \
            if match else set()
        order += [k for k in read(self.bb, keys.RANKED, ()) if k not in order]
        order += [k for k in sorted(conf, key=lambda k: -conf[k]) if conf[k] > 0 and k not in order]
        order = [
            k for k in order
            if self.ctx.scene.has(k)
            and (k in named or (k not in others and self._affords(match, k)))
        ]
        self.bb.set(keys.CANDIDATES, tuple(order))
        if not order:
            self.dialogue.say("Which object do you mean? Please look at it.")
            self.bb.set(keys.OUTCOME, "no target")
            self.feedback_message = "no object selected by gaze or speech"
            return Status.FAILURE
        self.feedback_message = f"candidates {', '.join(order[:3])}"
        return Status.SUCCESS


class OfferCandidate(BlackboardLeaf):
    """Picks candidate ``index`` (0 = best) as the object the arm offers."""

    READS = (keys.CANDIDATES, keys.COMMAND, keys.OUTCOME)
    WRITES = (keys.CANDIDATE, keys.COMMAND)

    def __init__(self, index: int, name: str | None = None):
        super().__init__(name or f"OfferCandidate{index + 1}")
        self.index = index

    def update(self) -> Status:
        if read(self.bb, keys.OUTCOME) == "cancelled":  # "never mind" to the last offer
            self.feedback_message = "the request was called off"
            return Status.FAILURE
        candidates = read(self.bb, keys.CANDIDATES, ())
        if self.index >= len(candidates):
            self.feedback_message = f"no candidate number {self.index + 1}"
            return Status.FAILURE
        obj = candidates[self.index]
        match: CommandMatch = read(self.bb, keys.COMMAND)
        params = dict(match.params)
        first = next(iter(params), None)
        if first is not None:
            params[first] = obj
        self.bb.set(keys.COMMAND, match.with_params(params))
        self.bb.set(keys.CANDIDATE, obj)
        self.feedback_message = f"offering {obj}"
        return Status.SUCCESS


class AskConfirmation(BlackboardLeaf):
    """Says the command with the offered object and waits for yes or no (timeout: no)."""

    READS = (keys.COMMAND,)
    WRITES = (keys.UTTERANCE, keys.OUTCOME)

    def __init__(
        self,
        ctx: PrimitiveContext,
        dialogue: DialogueIO,
        clock: Clock,
        timeout_s: float = 20.0,
        name: str = "AskConfirmation",
    ):
        super().__init__(name)
        self.ctx, self.dialogue, self.clock = ctx, dialogue, clock
        self.timeout_s = timeout_s
        self.asked_at = 0.0

    def initialise(self) -> None:
        match: CommandMatch = read(self.bb, keys.COMMAND)
        self.dialogue.say(f"Shall I {match.describe(self.ctx.scene)}?")
        self.asked_at = self.clock.now_s()
        self.feedback_message = "waiting for confirmation"

    def update(self) -> Status:
        utterance = self.take_utterance()
        if utterance is not None:
            answer = classify_reply(utterance.text)
            if answer == "yes":
                self.feedback_message = "confirmed"
                return Status.SUCCESS
            if answer == "cancel":  # "never mind": no second offer, home
                self.bb.set(keys.OUTCOME, "cancelled")
                self.feedback_message = "called off"
                return Status.FAILURE
            if answer == "no":
                self.feedback_message = "declined"
                return Status.FAILURE
            self.dialogue.say("Please answer yes or no.")
        if self.clock.now_s() - self.asked_at > self.timeout_s:
            self.feedback_message = f"no answer within {self.timeout_s:.0f} s"
            return Status.FAILURE
        return Status.RUNNING


class ExecuteCommand(py_trees.composites.Sequence):
    """Plans the confirmed command against the scene graph and runs the plan as its child.

    The plan is built on entry (so it sees the scene as it is then; its expansion runs off
    the tick) by :func:`glance_say_bt.trees.planner.plan`, which re-expands it when the scene
    changes.
    """

    def __init__(
        self,
        ctx: PrimitiveContext,
        registry: PrimitiveRegistry,
        dialogue: DialogueIO,
        name: str = "ExecuteCommand",
    ):
        super().__init__(name, memory=True)
        self.ctx, self.registry, self.dialogue = ctx, registry, dialogue
        self.bb = self.attach_blackboard_client(name)
        self.bb.register_key(keys.COMMAND, access=Access.READ)
        self.bb.register_key(keys.OUTCOME, access=Access.WRITE)

    def initialise(self) -> None:
        match: CommandMatch = read(self.bb, keys.COMMAND)
        for child in self.children:
            release_blackboards(child)
        self.remove_all_children()
        try:
            node = plan(match.primitive, dict(match.params), self.ctx, registry=self.registry)
            node.prepare()
        except (KeyError, ValueError) as exc:
            node = NoPlan(str(exc))
        self.add_child(node)
        self.current_child = node
        self.feedback_message = f"executing {match.describe(self.ctx.scene)}"

    def tick(self) -> Iterator[py_trees.behaviour.Behaviour]:
        """Asks for the plan on the first tick (the expansion runs off the tick, see
        :meth:`PlanNode.prepare`) and ticks the plan like a sequence from the next, which
        takes it."""
        if self.status != Status.RUNNING:
            for child in self.children:
                if child.status != Status.INVALID:
                    child.stop(Status.INVALID)
            self.initialise()
            self.status = Status.RUNNING
            yield self
            return
        yield from super().tick()

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.SUCCESS:
            self.bb.set(keys.OUTCOME, "done")
        elif new_status == Status.FAILURE:
            reason = self._failure_reason()
            self.bb.set(keys.OUTCOME, f"failed: {reason}")
            self.feedback_message = f"failed: {reason}"
            self.dialogue.say(f"Sorry, I could not do that: {reason}.")

    def _failure_reason(self) -> str:
        for node in self.iterate():
            if node.status == Status.FAILURE and node.feedback_message and node is not self:
                return node.feedback_message
        return "the plan failed"

    def goal_lost(self) -> tuple[str, bool] | None:
        """After a done command: why its goal no longer holds in the scene, in words, and
        whether running the command again can restore it (a goal about where an object is
        or that the hand holds it: the picked object slipped out on the way home);
        ``None`` while it holds or when there is no plan to judge it by."""
        node = self.children[0] if self.children else None
        if not isinstance(node, PlanNode):
            return None
        for cond in node.goal_conditions():
            try:
                if cond.holds(self.ctx.scene):
                    continue
            except KeyError as exc:
                return f"{cond} cannot be judged: {exc.args[0]}", False
            preds = {lit.atom.predicate for lit in cond.literals() if not lit.negated}
            held = [lit.atom.arg_ids[0] for lit in cond.literals()
                    if lit.atom.predicate == "holding" and not lit.negated]
            if held:
                return f"{held[0]} slipped out of the gripper", True
            return f"{cond} no longer holds", bool(preds) and preds <= {"on", "in"}
        return None


class KeepGoal(py_trees.decorators.Decorator):
    """Runs the command and the move home after it (its child, a sequence ending in the
    home move), then checks the command's goal still holds. When it was lost on the way
    (the picked object slipped out of the hand), the robot says so and runs the command
    again from the scene as it is now — a fresh plan, so it picks the object up from where
    it fell — at most ``max_retries`` times; then, or at once for a loss a second run
    cannot undo (a poured cup no longer upright), FAILURE with the reason (outcome
    ``failed: ...``, and the user is told). The plan's own re-planning covers losses while
    it runs; this covers the carry home, which is outside the plan."""

    def __init__(self, execute: ExecuteCommand, child: py_trees.behaviour.Behaviour,
                 dialogue: DialogueIO, *, max_retries: int = 2, name: str = "KeepGoal"):
        super().__init__(name=name, child=child)
        self.execute, self.dialogue, self.max_retries = execute, dialogue, int(max_retries)
        self.retries = 0
        self.bb = self.attach_blackboard_client(name)
        self.bb.register_key(keys.OUTCOME, access=Access.WRITE)

    def initialise(self) -> None:
        self.retries = 0

    def update(self) -> Status:
        status = self.decorated.status
        if status != Status.SUCCESS:
            self.feedback_message = self.decorated.feedback_message
            return status
        judged = self.execute.goal_lost()
        if judged is None:
            self.feedback_message = "goal holds"
            return Status.SUCCESS
        lost, retryable = judged
        if not retryable or self.retries >= self.max_retries:
            self.feedback_message = f"{lost}, again after {self.retries} tries" \
                if self.retries else lost
            self.bb.set(keys.OUTCOME, f"failed: {self.feedback_message}")
            self.dialogue.say(f"Sorry, I could not do that: {self.feedback_message}.")
            return Status.FAILURE
        self.retries += 1
        self.feedback_message = f"{lost}: trying again ({self.retries}/{self.max_retries})"
        self.dialogue.say(f"Oops, {lost}. I will try again.")
        self.decorated.stop(Status.INVALID)  # the next tick plans afresh
        return Status.RUNNING


def execute_and_home(ctx: PrimitiveContext, registry: PrimitiveRegistry, dialogue: DialogueIO,
                     home_name: str = "HomeAfterTask") -> KeepGoal:
    """``ExecuteCommand`` then ``GoHome(home_name)``, the goal kept on the way
    (:class:`KeepGoal`): how every front-end runs a confirmed command."""
    execute = ExecuteCommand(ctx, registry, dialogue)
    run = py_trees.composites.Sequence("ExecuteAndHome", memory=True,
                                       children=[execute, GoHome(ctx, name=home_name)])
    return KeepGoal(execute, run, dialogue)


class ResetIntent(BlackboardLeaf):
    """Clears sticky-glance so the next glance starts afresh."""

    WRITES = (keys.RESET_INTENT, keys.CANDIDATE, keys.COMMAND)

    def update(self) -> Status:
        self.bb.set(keys.RESET_INTENT, True)
        self.bb.set(keys.CANDIDATE, None)
        self.bb.set(keys.COMMAND, None)
        return Status.SUCCESS


class SayLine(py_trees.behaviour.Behaviour):
    def __init__(self, dialogue: DialogueIO, text: str, name: str | None = None):
        super().__init__(name or f"Say({text[:24]})")
        self.dialogue, self.text = dialogue, text

    def update(self) -> Status:
        self.dialogue.say(self.text)
        return Status.SUCCESS


class SetOutcome(BlackboardLeaf):
    WRITES = (keys.OUTCOME,)

    def __init__(self, outcome: str, only_if_unset: bool = False, name: str | None = None):
        super().__init__(name or f"Outcome({outcome})")
        self.outcome, self.only_if_unset = outcome, only_if_unset

    def update(self) -> Status:
        if not (self.only_if_unset and read(self.bb, keys.OUTCOME)):
            self.bb.set(keys.OUTCOME, self.outcome)
        return Status.SUCCESS


def confirmation_subtree(
    ctx: PrimitiveContext,
    registry: PrimitiveRegistry,
    matcher: CommandMatcher,
    dialogue: DialogueIO,
    clock: Clock,
    *,
    confirm_timeout_s: float = 20.0,
    shared_control: SharedControlConfig | None = None,
    confirm: ConfirmProtocol | str = DEFAULT_CONFIRM,
) -> py_trees.behaviour.Behaviour:
    """One interaction: command → (clarify) → offer best → (offer second) → execute → home.

    ``confirm`` (a :data:`~glance_say_bt.trees.confirm.ConfirmProtocol`, default
    :data:`~glance_say_bt.trees.confirm.DEFAULT_CONFIRM`) says how an offer goes
    (:mod:`glance_say_bt.trees.confirm`): ``"paper"`` goes to the object, stops there and
    then asks "Shall I …?"; ``"while-moving"`` asks as the arm sets off, and "yes" ends the
    offer wherever the arm is; ``"none"`` acts on the first inference without asking.

    Declined twice, unclear, or failed: home, reset intent, wait for the next glance. The
    subtree ends SUCCESS either way (the outcome is on the blackboard), so the root simply
    starts the next interaction.

    ``shared_control`` (``None``: mode ``off``) picks how the arm offers an object: ``off``
    hovers above it (``HoverAbove``); ``discrete`` and ``continuous`` commit to its pre-grasp
    (``CommitToTarget``), and ``continuous`` also drifts toward the intents while waiting
    for the command (``AwaitCommand``: ``HearCommand`` ∥ ``AssistBeforeCommand``).
    """
    protocol = resolve_confirm(confirm)
    config = shared_control if shared_control is not None else SharedControlConfig(mode="off")
    confirmed = confirmed_branch(
        protocol,
        choose=OfferCandidate,
        go_to=lambda i: go_to_offer(ctx, config, i),
        ask=lambda i: AskConfirmation(ctx, dialogue, clock, confirm_timeout_s,
                                      name=f"Confirm{i + 1}"),
    )

    understood = py_trees.composites.Selector("Understood", memory=True)
    understood.add_children(
        [CommandIsComplete("CommandIsComplete"), Clarify(matcher, ctx, dialogue, clock=clock)]
    )
    attempt = py_trees.composites.Sequence("Attempt", memory=True)
    attempt.add_children(
        [
            understood,
            ChooseCandidates(ctx, dialogue, registry=registry),
            confirmed,
            execute_and_home(ctx, registry, dialogue, "HomeAfterTask"),
            ResetIntent("ResetAfterTask"),
        ]
    )
    give_up = py_trees.composites.Sequence("GiveUp", memory=True)
    give_up.add_children(
        [
            SetOutcome("declined", only_if_unset=True, name="OutcomeDeclined"),
            SayLine(dialogue, "OK. Going home; look at the object you want.", name="SayGiveUp"),
            SetDownHeld(ctx, name="SetDownAfterDecline"),
            GoHome(ctx, name="HomeAfterDecline"),
            ResetIntent("ResetAfterDecline"),
        ]
    )
    handle = py_trees.composites.Selector("HandleCommand", memory=True)
    handle.add_children([attempt, give_up])

    interaction = py_trees.composites.Sequence("Interaction", memory=True)
    interaction.add_children([await_command(HearCommand(matcher, ctx), ctx, config), handle])
    return interaction
