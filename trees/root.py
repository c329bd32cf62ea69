"""The Glance-Say root tree and the loop that ticks it.

::

    GlanceSay (Sequence, reactive)
    ├── Sense (Sequence, reactive): PerceiveEgoView → SampleGaze → TrackIntent → Listen
    └── Act (Selector, reactive)
        ├── Stop: StopRequested → SafeStop (brake, set down, home, reset, clear)
        └── Interaction: HearCommand (∥ AssistBeforeCommand) → clarify
                         → offer best / second (go to it ∥ confirm) → execute → home

Sensing runs every tick, so intent keeps tracking while the arm moves; the stop branch has
the highest priority, so a "stop" pre-empts the interaction at any tick. Shared control
(``build_root(shared_control=...)``) decides how the arm moves around the command: in the
paper's ``continuous`` mode it drifts toward the intents while waiting and commits to the
offered object after; ``discrete`` waits, then commits; ``off`` waits, then hovers above.
The confirmation protocol (``build_root(confirm=...)``, :mod:`glance_say_bt.trees.confirm`)
decides when it asks: as the arm sets off (``"while-moving"``, the default: go to it ∥
confirm), once it is there (``"paper"``: go to it → confirm) or not at all (``"none"``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import py_trees

from glance_say_bt.camera import EgoCamera
from glance_say_bt.clock import FakeClock
from glance_say_bt.control.shared import SharedControlConfig, resolve_shared_control
from glance_say_bt.dialogue.io import DialogueIO
from glance_say_bt.dialogue.matcher import CommandMatcher, KeywordCommandMatcher
from glance_say_bt.intent.base import IntentEstimator
from glance_say_bt.perception.reprojection import GazeReprojector
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.primitives.library import builtin_registry
from glance_say_bt.registry import PrimitiveRegistry
from glance_say_bt.sources import EgoObjectSource, GazeSource
from glance_say_bt.trees import keys
from glance_say_bt.trees.confirm import DEFAULT_CONFIRM, ConfirmProtocol, resolve_confirm
from glance_say_bt.trees.dialogue import confirmation_subtree
from glance_say_bt.trees.frontends import FrontEnd, make_frontend
from glance_say_bt.trees.perception import (
    Aligner,
    AlignViews,
    EgoAlignmentSource,
    RobotViewSource,
)
from glance_say_bt.trees.runlog import RecordingDialogue, RecordingRobot, RunLog
from glance_say_bt.trees.safety import stop_branch
from glance_say_bt.trees.sensing import (
    GAZE_RATE_HZ,
    Listen,
    PerceiveEgoView,
    SampleGaze,
    TrackIntent,
)

log = logging.getLogger(__name__)

DEFAULT_SHARED_CONTROL = "continuous"
"""The shared-control mode :func:`build_root` uses unless told otherwise: the paper's
continuous pre-command drift and post-command commit (``"discrete"``: wait for the command,
then commit; ``"off"``: no shared control, the arm hovers over the offered object)."""


@dataclass
class World:
    """Everything the tree talks to, injected: robot, scene graph, clock, dialogue, sources."""

    ctx: PrimitiveContext
    dialogue: DialogueIO
    ego: EgoObjectSource
    gaze: GazeSource


def _reprojector(ego: EgoObjectSource) -> GazeReprojector:
    camera = getattr(ego, "camera", None)
    return GazeReprojector(camera if isinstance(camera, EgoCamera) else None)


def make_matcher(
    matcher: CommandMatcher | str | None, registry: PrimitiveRegistry
) -> CommandMatcher:
    """``matcher`` itself, or the one a name (``None``: ``"embedding"``) stands for."""
    if matcher is None or matcher == "embedding":
        from glance_say_bt.dialogue.embedding import EmbeddingCommandMatcher

        return EmbeddingCommandMatcher(registry)
    if matcher == "keyword":
        return KeywordCommandMatcher(registry)
    if isinstance(matcher, str):
        raise ValueError(f"unknown matcher {matcher!r}; use 'embedding' or 'keyword'")
    return matcher


def build_root(
    world: World,
    *,
    registry: PrimitiveRegistry | None = None,
    matcher: CommandMatcher | str | None = None,
    estimator: IntentEstimator | None = None,
    confirm_timeout_s: float = 20.0,
    sensor_rate_hz: float | None = GAZE_RATE_HZ,
    shared_control: SharedControlConfig | str | bool | None = DEFAULT_SHARED_CONTROL,
    reproject_gaze: bool = True,
    robot_view: RobotViewSource | None = None,
    aligner: Aligner | None = None,
    frontend: FrontEnd | str | None = None,
    confirm: ConfirmProtocol | str = DEFAULT_CONFIRM,
) -> py_trees.behaviour.Behaviour:
    """The root behaviour; wrap it in :class:`Session` (or a BehaviourTree) to tick it.

    Gaze and the ego view are read at ``sensor_rate_hz`` (the tracker's 10 Hz by default;
    ``None``: every tick), whatever the tick rate; sticky-glance updates on each new sample.
    ``shared_control``: a :class:`SharedControlConfig`, a mode name (``"continuous"``,
    ``"discrete"``, ``"off"``), ``True`` (the paper's continuous mode) or ``False``/``None``
    (off); default :data:`DEFAULT_SHARED_CONTROL`. ``matcher``: a :class:`CommandMatcher`,
    ``"embedding"`` (the paper's sentence-embedding matcher; the default) or ``"keyword"``
    (verbs only, no model to load). ``reproject_gaze``: when the ego source reports its
    head pose (the simulated head; the glasses' odometry), carry the previous gaze sample
    into each new frame before sticky-glance compares the two. ``robot_view``: the robot's
    RGB-D view and object clouds; with it (and an ego source that hands out frames to align,
    :class:`~glance_say_bt.trees.perception.EgoAlignmentSource`) an :class:`AlignViews` leaf
    after ``PerceiveEgoView`` maps the ego tracks to the robot's objects (``aligner``,
    default :class:`~glance_say_bt.perception.alignment.FeatureAligner`). ``frontend``: the
    interaction method under the stop branch (:mod:`glance_say_bt.trees.frontends`; a
    :class:`~glance_say_bt.trees.frontends.FrontEnd` or its name; default ``"ours"``, the
    confirmation dialogue); its own intent estimator is used unless ``estimator`` is given,
    and ``shared_control`` applies as passed (give it the front-end's
    ``shared_control`` to run it as designed). ``confirm``: when the confirmation dialogue
    asks (:mod:`glance_say_bt.trees.confirm`: ``"paper"`` at the object, ``"while-moving"``
    as the arm sets off, ``"none"`` never; default :data:`~glance_say_bt.trees.confirm.
    DEFAULT_CONFIRM`), for ours and the front-ends built on its dialogue (``takes_confirm``);
    the other front-ends keep their own.
    """
    protocol = resolve_confirm(confirm)
    config = resolve_shared_control(shared_control)
    front = make_frontend(frontend)
    if estimator is None:
        estimator = front.estimator()
    if registry is None:
        registry = builtin_registry()
    matcher = make_matcher(matcher, registry)
    ctx = world.ctx
    perceive: list[py_trees.behaviour.Behaviour] = [
        PerceiveEgoView(ctx.scene, world.ego, ctx.clock, frame_rate_hz=sensor_rate_hz)
    ]
    if robot_view is not None:
        if not isinstance(world.ego, EgoAlignmentSource):
            raise TypeError("build_root(robot_view=...): the ego source must hand out frames "
                            f"to align (alignment_frame()), got {world.ego!r}")
        perceive.append(AlignViews(world.ego, robot_view, ctx.clock, aligner, executor=ctx.jobs))
    sense = py_trees.composites.Sequence("Sense", memory=False)
    sense.add_children(
        [
            *perceive,
            SampleGaze(world.gaze, ctx.clock, rate_hz=sensor_rate_hz),
            TrackIntent(ctx.clock, estimator, reprojector=_reprojector(world.ego)
                        if reproject_gaze else None),
            Listen(world.dialogue),
        ]
    )
    if front.name == "ours":
        interaction = confirmation_subtree(ctx, registry, matcher, world.dialogue, ctx.clock,
                                           confirm_timeout_s=confirm_timeout_s,
                                           shared_control=config, confirm=protocol)
    elif getattr(front, "takes_confirm", False):
        interaction = front.interaction(ctx, registry, matcher, world.dialogue, ctx.clock,
                                        config, confirm=protocol)
    else:
        interaction = front.interaction(ctx, registry, matcher, world.dialogue, ctx.clock,
                                        config)
    act = py_trees.composites.Selector("Act", memory=False)
    act.add_children([stop_branch(ctx, world.dialogue), interaction])
    root = py_trees.composites.Sequence("GlanceSay", memory=False)
    root.add_children([sense, act])
    return root


@dataclass
class Session:
    """Ticks the root at ``rate_hz``: advance the clock, step the world, tick, log.

    Build it with :meth:`create`, which wraps the robot and dialogue so every command and
    line ends up in the run log. py_trees keeps one blackboard per process and
    :meth:`create` clears it, so run one session at a time in a process.
    """

    world: World
    tree: py_trees.trees.BehaviourTree
    clock: FakeClock
    rate_hz: float = 20.0
    log: RunLog | None = None
    robot_recorder: RecordingRobot | None = None
    dialogue_recorder: RecordingDialogue | None = None
    ticks: int = 0
    on_tick: list[Callable[[Session], None]] = field(default_factory=list)
    #: per-tick facts for the run log's ``extra`` (e.g. the TCP and the target), merged
    log_extras: list[Callable[[Session], dict[str, Any]]] = field(default_factory=list)
    errors: list[tuple[float, str]] = field(default_factory=list)  # (t_s, what failed)

    @classmethod
    def create(
        cls,
        ctx: PrimitiveContext,
        dialogue: DialogueIO,
        ego: EgoObjectSource,
        gaze: GazeSource,
        *,
        rate_hz: float = 20.0,
        log_path: Path | str | None = None,
        log_meta: dict[str, Any] | None = None,
        **root_kwargs: Any,
    ) -> Session:
        if not isinstance(ctx.clock, FakeClock):
            raise TypeError("Session steps a simulated world and needs a FakeClock in ctx.clock")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz!r}")
        py_trees.blackboard.Blackboard.clear()
        robot = RecordingRobot(ctx.robot)
        talk = RecordingDialogue(dialogue)
        recorded_ctx = PrimitiveContext(robot, ctx.scene, ctx.clock, ctx.settings,  # type: ignore[arg-type]
                                        ctx.jobs)
        world = World(recorded_ctx, talk, ego, gaze)
        root = build_root(world, **root_kwargs)
        tree = py_trees.trees.BehaviourTree(root)
        tree.setup(timeout=5.0)
        log = RunLog(log_path, root, log_meta) if log_path is not None else None
        return cls(world, tree, ctx.clock, rate_hz, log, robot, talk)

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    def tick(self) -> None:
        self.clock.advance(self.dt_s)
        self.world.ctx.robot.step(self.dt_s)
        try:
            self.tree.tick()
        except Exception as exc:  # a bug or a backend fault must not end the loop unsafely
            self._recover(exc)
        self.world.ctx.jobs.between_ticks()  # the searches the tick asked for, off the tick
        self.ticks += 1
        if self.log is not None:
            said, heard = self.dialogue_recorder.take() if self.dialogue_recorder else ([], [])
            commands = self.robot_recorder.take() if self.robot_recorder else []
            extra: dict[str, Any] = {}
            for provide in self.log_extras:
                extra.update(provide(self))
            self.log.record(
                self.ticks, self.clock.now_s(), robot_commands=commands, said=said, heard=heard,
                extra=extra or None,
            )
        else:
            if self.robot_recorder:
                self.robot_recorder.take()
            if self.dialogue_recorder:
                self.dialogue_recorder.take()
        for hook in self.on_tick:
            hook(self)

    def _recover(self, exc: Exception) -> None:
        """Brake, reset the tree and say so; the next tick starts from a clean tree (the
        stop branch of a fresh interaction sets down what is held on the user's "stop")."""
        message = f"{type(exc).__name__}: {exc}"
        self.errors.append((self.clock.now_s(), message))
        log.exception("tick %d failed; braking and resetting the tree", self.ticks + 1)
        try:
            self.world.ctx.robot.stop()
        finally:
            self.tree.root.stop(py_trees.common.Status.INVALID)
            storage = py_trees.blackboard.Blackboard.storage
            storage[keys.OUTCOME] = f"error: {message}"
            storage[keys.COMMAND] = None
            self.world.dialogue.say("Something went wrong, so I stopped. Please tell me again.")

    def run_until(self, predicate: Callable[[], bool], max_ticks: int) -> bool:
        """Tick until ``predicate()`` holds (True) or ``max_ticks`` pass (False)."""
        for _ in range(max_ticks):
            self.tick()
            if predicate():
                return True
        return False

    def blackboard(self, key: str) -> Any:
        storage = py_trees.blackboard.Blackboard.storage
        return storage.get(key)

    @property
    def waiting_for_command(self) -> bool:
        """The interaction is back at its start, waiting for the next command (the leaf that
        starts an interaction, ``HearCommand`` or a front-end's, has ``awaits_command``)."""
        return any(
            getattr(n, "awaits_command", False) and n.status == py_trees.common.Status.RUNNING
            for n in self.tree.root.iterate()
        )

    def interaction_over(self) -> bool:
        """An interaction came to an outcome and the tree waits for the next command."""
        return bool(self.outcome) and self.waiting_for_command

    @property
    def outcome(self) -> str | None:
        return self.blackboard(keys.OUTCOME)

    def close(self) -> None:
        if self.log is not None:
            self.log.close()
        self.tree.shutdown()
