"""Built-in scripted interactions, in the kinematic world or on the MuJoCo twin.

Each scenario is a scene (a :class:`MockScene` builder for the kinematic world, a packaged
scene file for the MuJoCo one), what the simulated user looks at and says (and answers to the
robot's questions, in order; some lines are tied to events instead of times), and a
judgement of success read from the world's state (the scene graph — synced from the
physics in the MuJoCo world — and the robot), never from the tree's own status.

``start`` / ``run`` default to ``world="kinematic"`` (the ideal arm the unit tests use, so
library callers and tests see no change); ``glance-say demo`` defaults to ``world="sim"``.

Determinism: in both worlds the gaze is the scenario's scripted looks (:class:`ScriptedUser`,
seeded noise) on the objects' ego-view ellipses — from the fixed head of the kinematic
world, or from the seeded swaying head of :class:`SimEgoView` in the MuJoCo one — and the
dialogue is :class:`ScriptedDialogue`. The closed-loop :class:`~glance_say_bt.sim.user.
SimulatedUser` (stochastic saccades, speech delays, answer errors) belongs to the
benchmarks; a scripted scenario must end the same way on every run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from glance_say_bt.clock import FakeClock
from glance_say_bt.dialogue.io import ScriptedDialogue
from glance_say_bt.intent.choice import make_intent
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.robot.backend import RobotBackend
from glance_say_bt.topology.scene_graph import SceneGraph

if TYPE_CHECKING:
    from glance_say_bt.registry import PrimitiveRegistry
    from glance_say_bt.sim.twin import SimTwin

WorldKind = Literal["kinematic", "sim"]
PERCEPTION_MODES = ("given", "perceived")
WORLDS: tuple[str, ...] = ("kinematic", "sim")
#: simulated seconds the MuJoCo world settles before the first tick (objects come to rest)
SIM_SETTLE_S = 1.0

Judge = Callable[[SceneGraph, RobotBackend, "ScenarioRun"], tuple[bool, str]]


@dataclass(frozen=True)
class Tolerances:
    """How exactly a judge compares the end state: the kinematic world is ideal; resting
    physical objects creep (sub-millimetre) and servos stop within millimetres, and a
    physical pour spills (the issue's bar is 80 % of the beads in the destination)."""

    home_m: float  # TCP to the home pose
    untouched_m: float  # how far an object may drift and still count as not moved
    pour_fraction: float  # share of the cup's beads that must end in the bowl


TOLERANCES: dict[str, Tolerances] = {
    "kinematic": Tolerances(home_m=0.01, untouched_m=1e-6, pour_fraction=1.0),
    "sim": Tolerances(home_m=0.02, untouched_m=0.005, pour_fraction=0.8),
}


@dataclass(frozen=True)
class Trigger:
    """The user says ``text`` ``delay_s`` after ``when(run)`` first holds.

    Why: a line meant for a moment of the robot's work ("stop" while the box is carried)
    cannot be scheduled by the clock when arms of different speeds do the work; tied to an
    event read from the world, it lands at the same moment in both worlds.
    """

    text: str
    when: Callable[[ScenarioRun], bool]
    delay_s: float = 0.0
    describe: str = ""


def carried(obj: str, lift_m: float = 0.03) -> Callable[[ScenarioRun], bool]:
    """Event: the gripper holds ``obj`` and has lifted it ``lift_m`` above where it stood."""

    def when(run: ScenarioRun) -> bool:
        scene = run.scene
        if scene.held() != obj:
            return False
        start_z = run.initial_scene.object(obj).pose.pos_m[2]
        return scene.object(obj).pose.pos_m[2] >= start_z + lift_m

    return when


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    build_scene: Callable[[], SceneGraph]
    looks: tuple[tuple[float, str], ...]  # (t_s, object id) the user looks at from t_s on
    script: tuple[tuple[float, str], ...]  # (t_s, text) said regardless of the robot
    replies: tuple[str, ...]  # answers to the robot's questions, in order
    judge: Judge
    expected_outcome: str
    max_time_s: float = 120.0  # kinematic world
    sim_scene: str = "standard"  # packaged scene file of the MuJoCo world
    sim_max_time_s: float = 120.0  # the physical arm is slower (simulated seconds)
    triggers: tuple[Trigger, ...] = ()  # lines said on events (both worlds)
    target: str | None = None  # the object the user means (for the distance plot)

    def time_limit_s(self, world: str) -> float:
        return self.sim_max_time_s if world == "sim" else self.max_time_s


def _at_home(robot: RobotBackend, tol_m: float) -> bool:
    return robot.ee_pose().distance_m(robot.home_pose) < tol_m


def _judge_pour(scene: SceneGraph, robot: RobotBackend, run: ScenarioRun) -> tuple[bool, str]:
    tol = run.tolerances
    beads = [o.id for o in run.initial_scene.objects() if o.label == "bead"]
    in_bowl = [b for b in beads if scene.relation_of(b) == ("in", "bowl")]
    share = "all" if tol.pour_fraction >= 1.0 else f">= {tol.pour_fraction:.0%} of the"
    checks = {
        f"{share} beads in the bowl ({len(in_bowl)}/{len(beads)})": bool(beads)
        and len(in_bowl) >= math.ceil(tol.pour_fraction * len(beads) - 1e-9),
        "the box is off the cup": scene.is_clear("cup"),
        "the cup is back on the table": scene.relation_of("cup") == ("on", "table"),
        "the hand is empty": scene.held() is None,
        "the arm is home": _at_home(robot, tol.home_m),
    }
    return _verdict(checks)


def _judge_holding(obj: str) -> Judge:
    def judge(scene: SceneGraph, robot: RobotBackend, run: ScenarioRun) -> tuple[bool, str]:
        return _verdict(
            {
                f"holding the {obj}": scene.held() == obj,
                "the arm is home": _at_home(robot, run.tolerances.home_m),
            }
        )

    return judge


def _judge_untouched(scene: SceneGraph, robot: RobotBackend, run: ScenarioRun) -> tuple[bool, str]:
    fresh = run.initial_scene
    tol = run.tolerances
    moved = [
        o.id
        for o in scene.objects()
        if o.label != "bead" and o.pose.distance_m(fresh.object(o.id).pose) > tol.untouched_m
    ]
    return _verdict(
        {
            "nothing moved" + (f" (moved: {', '.join(moved)})" if moved else ""): not moved,
            "the hand is empty": scene.held() is None,
            "the arm is home": _at_home(robot, tol.home_m),
        }
    )


def _judge_stopped(scene: SceneGraph, robot: RobotBackend, run: ScenarioRun) -> tuple[bool, str]:
    loose = [o.id for o in scene.objects() if scene.relation_of(o.id) is None]
    return _verdict(
        {
            "it held the box when stopped": run.held_at_stop == "box",
            "the hand is empty": scene.held() is None,
            "nothing is left in the air" + (f" ({', '.join(loose)})" if loose else ""): not loose,
            "the arm is home": _at_home(robot, run.tolerances.home_m),
        }
    )


def _verdict(checks: dict[str, bool]) -> tuple[bool, str]:
    failed = [what for what, ok in checks.items() if not ok]
    if failed:
        return False, "not met: " + "; ".join(failed)
    return True, "; ".join(checks)


def _scenes() -> Any:
    from glance_say_bt.sim.mock_scenes import MockScene

    return MockScene


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "pour",
            "The user glances at a cup under a box and says 'pour the cup into the bowl'; the "
            "planner moves the box away first; the user confirms; pour; home.",
            lambda: _scenes().cup_under_box(),
            looks=((0.5, "cup"),),
            script=((2.0, "pour the cup into the bowl"),),
            replies=("yes",),
            judge=_judge_pour,
            expected_outcome="done",
            sim_scene="cup_under_box",
            sim_max_time_s=180.0,
            target="cup",
        ),
        Scenario(
            "second-choice",
            "The user looks at the cup, then the mug, and says 'pick it up'; the arm offers the "
            "mug; 'no'; it offers the cup, the second best; 'yes'; it picks the cup.",
            lambda: _scenes().standard(),
            looks=((0.3, "cup"), (1.2, "mug")),
            script=((2.0, "pick it up"),),
            replies=("no", "yes"),
            judge=_judge_holding("cup"),
            expected_outcome="done",
            sim_max_time_s=60.0,
            target="cup",
        ),
        Scenario(
            "decline",
            "The user asks for the mug to be picked but answers 'no' twice: the arm goes home, "
            "intent is reset, nothing is touched.",
            lambda: _scenes().standard(),
            looks=((0.3, "cup"), (1.2, "mug")),
            script=((2.0, "pick it up"),),
            replies=("no", "no"),
            judge=_judge_untouched,
            expected_outcome="declined",
            sim_max_time_s=60.0,
            target="mug",
        ),
        Scenario(
            "clarify",
            "The user looks at the cup and says 'do something with it'; the robot asks what to "
            "do; 'pick it up'; confirmation; pick.",
            lambda: _scenes().standard(),
            looks=((0.3, "cup"),),
            script=((2.0, "do something with it"),),
            replies=("pick it up", "yes"),
            judge=_judge_holding("cup"),
            expected_outcome="done",
            sim_max_time_s=60.0,
            target="cup",
        ),
        Scenario(
            "stop",
            "As 'pour', but the user says 'stop' while the arm carries the box off the cup "
            "(said once the box is 3 cm up): it brakes, sets down what it holds, and goes "
            "home.",
            lambda: _scenes().cup_under_box(),
            looks=((0.5, "cup"),),
            script=((2.0, "pour the cup into the bowl"),),
            replies=("yes",),
            judge=_judge_stopped,
            expected_outcome="stopped",
            sim_scene="cup_under_box",
            sim_max_time_s=120.0,
            triggers=(Trigger("stop", carried("box"), describe="once the box is carried"),),
            target="cup",
        ),
    )
}


@dataclass(frozen=True)
class Sample:
    """One tick of the run's trace: the TCP and the target's centre, world frame."""

    t_s: float
    tcp_m: tuple[float, float, float]
    target_m: tuple[float, float, float] | None
    held: str | None

    @property
    def distance_m(self) -> float | None:
        if self.target_m is None:
            return None
        return float(np.linalg.norm(np.subtract(self.tcp_m, self.target_m)))


@dataclass
class ScenarioRun:
    scenario: Scenario
    session: Any  # trees.root.Session
    user: Any
    dialogue: Any  # ScriptedDialogue, or what start(dialogue=...) built
    initial_scene: SceneGraph
    held_at_stop: str | None = None  # what the gripper held when a "stop" was heard
    stopped: bool = False
    world: str = "kinematic"
    seed: int = 0
    twin: SimTwin | None = None  # the MuJoCo twin (world == "sim")
    ego: Any = None  # the ego-view source the tree reads
    head: Any = None  # the sim's HeadModel (renders the ego camera from the user's eyes)
    trace: list[Sample] = field(default_factory=list)
    fired: list[tuple[float, str]] = field(default_factory=list)  # (t_s, text) of triggers
    voiced: Any = None  # the VoicedDialogue the tree heard through (start(voice=True))
    workspace: Any = None  # what the robot perceived (sim.perceived.WorkspaceView) or None
    command_s: float | None = None  # when the first scripted command was heard
    command_distance_m: float | None = None  # TCP to the target then
    outcome_s: float | None = None  # when the interaction first came to an outcome
    end_s: float | None = None  # when it was over (back waiting for a command)
    _fired: set[int] = field(default_factory=set, repr=False)

    @property
    def tolerances(self) -> Tolerances:
        return TOLERANCES[self.world]

    def log_extra(self, session: Any) -> dict[str, Any]:
        """The run log's per-tick facts: where the TCP and the scenario's target are."""
        target = self.scenario.target
        scene = self.scene
        out: dict[str, Any] = {"tcp_m": [float(v) for v in
                                          session.world.ctx.robot.ee_pose().pos_m]}
        if target is not None and scene.has(target):
            out["target_m"] = [float(v) for v in scene.object(target).pose.pos_m]
        return out

    def watch(self, session: Any) -> None:
        """Per-tick hook: events (stop, command, outcome), triggers and the trace."""
        from glance_say_bt.trees import keys

        now = session.clock.now_s()
        if session.blackboard(keys.STOP) and not self.stopped:
            self.stopped = True
            self.held_at_stop = self.scene.held()
        for k, trigger in enumerate(self.scenario.triggers):
            if k in self._fired or not hasattr(self.dialogue, "user_says"):
                continue  # a person at the console says their own lines
            if trigger.when(self):
                self.dialogue.user_says(trigger.text, trigger.delay_s)
                self._fired.add(k)
                self.fired.append((now + trigger.delay_s, trigger.text))
        scene = self.scene
        target = self.scenario.target
        target_m = None
        if target is not None and scene.has(target):
            target_m = tuple(float(v) for v in scene.object(target).pose.pos_m)
        tcp = tuple(float(v) for v in session.world.ctx.robot.ee_pose().pos_m)
        sample = Sample(now, tcp, target_m, scene.held())  # type: ignore[arg-type]
        self.trace.append(sample)
        if self.command_s is None and self.scenario.script:
            first = self.scenario.script[0][1]
            if any(u.text == first for u in getattr(self.dialogue, "heard", ())):
                self.command_s = now
                self.command_distance_m = sample.distance_m
        if self.outcome_s is None and session.outcome:
            self.outcome_s = now
        if self.end_s is None and self.finished():
            self.end_s = now

    @property
    def scene(self) -> SceneGraph:
        return self.session.world.ctx.scene

    def finished(self) -> bool:
        """The script is played out and the interaction has come to an outcome (a dialogue
        without a script, a person typing, counts as played out)."""
        scripted_done = bool(getattr(self.dialogue, "finished", True))
        return scripted_done and self.session.interaction_over()

    @property
    def truth(self) -> SceneGraph:
        """The scene as it really is, for judging: a fresh reading of the physics in the
        MuJoCo world (the robot's own graph may hold what its camera made of objects),
        the kinematic world's graph otherwise."""
        if self.twin is not None:
            return self.twin.world.scene_graph(held=self.twin.robot.holding())
        return self.scene

    def judge(self) -> tuple[bool, str]:
        ok, why = self.scenario.judge(self.truth, self.session.world.ctx.robot, self)
        outcome = self.session.outcome
        if outcome != self.scenario.expected_outcome:
            return False, f"outcome {outcome!r}, expected {self.scenario.expected_outcome!r}; {why}"
        return ok, why

    def time_limit_s(self) -> float:
        return self.scenario.time_limit_s(self.world)


def _sim_world(
    scenario: Scenario,
    scene: str | Path | None,
    seed: int,
    cameras: bool,
    perceived: bool = False,
) -> tuple[SimTwin, Any, Any, Any]:
    """The MuJoCo twin of the scenario's scene, the user's swaying head and view, and (when
    ``perceived``) what the robot's wrist camera made of the workspace."""
    from glance_say_bt.sim.ego_source import SimEgoView
    from glance_say_bt.sim.head import HeadModel
    from glance_say_bt.sim.twin import make_twin

    hooks: tuple[Any, ...] = ()
    if perceived:
        from glance_say_bt.harness.perceived import perception_hooks

        hooks = perception_hooks(texture_seed=int(seed))
    elif cameras:
        from glance_say_bt.sim.cameras import add_ego_camera, add_robot_camera, fast_cpu_rendering

        # cameras and the user's head (a mocap body with no contacts) do not touch the
        # physics, so a run renders or not without changing how it ends
        hooks = (add_robot_camera, add_ego_camera, fast_cpu_rendering)
    twin = make_twin(scene or scenario.sim_scene, spec_hooks=hooks, settle_s=SIM_SETTLE_S)
    head_seed = np.random.SeedSequence([int(seed), 11])
    head = HeadModel(np.random.default_rng(head_seed))
    if not perceived:
        return twin, head, SimEgoView(twin.clock, head), None
    ego, workspace = perceive_workspace(twin, head, seed)
    return twin, head, ego, workspace


def perceive_workspace(twin: SimTwin, head: Any, seed: int, *,
                       detector: str = "rendered") -> tuple[Any, Any]:
    """Switch a twin (built with ``perception_hooks``) to what perception makes of it: the
    arm drives through the viewpoints and home (before the session's clock starts), the
    scene graph holds the perceived objects with on/in read from their boxes, and the ego
    view renders frames to align. Returns the ego source and the workspace view (the
    robot's views, for ``build_root(robot_view=...)``). ``detector``: ``"rendered"`` (the
    segmentation render with the simulator's detection errors) or ``"onnx"`` (the shipped
    segmenter on the rendered RGB: no true ids anywhere, a track's identity comes from the
    alignment alone)."""
    from glance_say_bt.harness.perceived import (
        AlignableEgoView,
        compare_with_truth,
        look_around,
        perceived_scene_objects,
    )

    twin.relations_from = "geometry"
    twin.sync()
    workspace = look_around(twin.world, robot=twin.robot, wait=twin.robot.step,
                            rng=np.random.default_rng([int(seed), 13]))
    workspace.truth_check = compare_with_truth(workspace, twin.world)  # before anything moves
    twin.use_perceived(perceived_scene_objects(workspace, twin.scene))
    learned = None
    if detector == "onnx":
        from glance_say_bt.perception.onnx_segmenter import OnnxSegmenter

        learned = OnnxSegmenter()
    elif detector != "rendered":
        raise ValueError(f"detector must be 'rendered' or 'onnx', got {detector!r}")
    ego = AlignableEgoView(twin.world, twin.clock, head, detector=learned,
                           rng=np.random.default_rng([int(seed), 17]))
    return ego, workspace


def start(
    name: str,
    *,
    world: WorldKind | str = "kinematic",
    seed: int = 0,
    rate_hz: float = 20.0,
    log_path: Path | str | None = None,
    scene: SceneGraph | str | Path | None = None,
    dialogue: Callable[[FakeClock], Any] | None = None,
    cameras: bool = False,
    voice: bool = False,
    perception: str | None = None,
    intent: str | None = None,
    registry: PrimitiveRegistry | None = None,
) -> ScenarioRun:
    """Build the world, the simulated user and the root tree for a scenario.

    ``world``: ``"kinematic"`` (ideal arm; ``scene`` a :class:`SceneGraph` to use instead of
    the scenario's) or ``"sim"`` (the MuJoCo twin; ``scene`` a packaged scene name or file
    instead of the scenario's ``sim_scene``; ``cameras`` adds the wrist and ego cameras, which
    leave the physics alone). ``dialogue`` builds the dialogue from the session's clock
    instead of the scenario's script (a person at the console, say); the scenario's gaze is
    still played. ``voice``: every line the user says is rendered by espeak-ng and heard
    through the offline recogniser (pocketsphinx with the registry's grammar), so the tree
    hears what the recogniser made of it, with its word times; the robot's lines are spoken
    too (and always shown as text). ``perception``: ``"perceived"`` (sim only) — the
    robot looks around with its wrist camera first (object clouds; ``on``/``in`` read from
    the boxes), the ego ellipses come from rendered ego frames through the detector and
    ByteTrack, and an alignment leaf maps the user's tracks to the robot's objects
    (textured table and walls; implies ``cameras``); ``"given"`` — the ego ellipses are
    projected from the world's state (ground truth, for tests and benches that ask for
    it); ``None``: :func:`resolve_perception`. ``registry``: the primitives the tree
    understands (default: the built-ins; the CLI adds a designer's plugins).
    """
    from glance_say_bt.perception.projection import EgoView
    from glance_say_bt.robot.kinematic import KinematicRobot
    from glance_say_bt.sim.scripted_user import Look, ScriptedUser
    from glance_say_bt.trees.root import Session

    try:
        scenario = SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose from {sorted(SCENARIOS)}") from None
    if world not in WORLDS:
        raise ValueError(f"unknown world {world!r}; choose from {list(WORLDS)}")
    perception, _why = resolve_perception(perception, world)
    if perception not in PERCEPTION_MODES:
        raise ValueError(f"unknown perception {perception!r}; choose from {PERCEPTION_MODES}")
    if perception == "perceived" and world != "sim":
        raise ValueError("perception='perceived' needs world='sim' (the kinematic world has "
                         "no cameras)")
    twin = head = workspace = None
    if world == "sim":
        if isinstance(scene, SceneGraph):
            raise TypeError("start(world='sim'): scene must be a scene file name or path")
        twin, head, ego, workspace = _sim_world(scenario, scene, seed, cameras,
                                                perceived=perception == "perceived")
        clock, graph, ctx = twin.clock, twin.scene, twin.ctx
    else:
        if scene is not None and not isinstance(scene, SceneGraph):
            raise TypeError(f"start(world='kinematic'): scene must be a SceneGraph, got {scene!r}")
        clock = FakeClock()
        graph = scene or scenario.build_scene()
        ego = EgoView()
        ctx = PrimitiveContext(KinematicRobot(graph), graph, clock)
    # the truth at the start (what the judges compare with), not the robot's perceived graph
    initial = twin.world.scene_graph() if twin is not None else graph.copy()
    user = ScriptedUser(
        [Look(t, obj) for t, obj in scenario.looks], rng=np.random.default_rng(seed)
    )
    talk = (
        dialogue(clock)
        if dialogue is not None
        else ScriptedDialogue(clock, script=scenario.script, replies=scenario.replies)
    )
    heard_by_tree = voiced_dialogue(talk, graph, registry) if voice else talk
    session = Session.create(
        ctx,
        heard_by_tree,
        ego,
        user,
        rate_hz=rate_hz,
        log_path=log_path,
        log_meta={"scenario": name, "seed": seed, "world": world, "voice": voice,
                  "perception": perception},
        robot_view=workspace,
        aligner=ego_aligner() if workspace is not None else None,
        estimator=make_intent(intent),
        registry=registry,
    )
    run_ = ScenarioRun(
        scenario, session, user, talk, initial,
        world=world, seed=seed, twin=twin, ego=ego, head=head,
    )
    run_.voiced = heard_by_tree if voice else None
    run_.workspace = workspace
    session.on_tick.append(run_.watch)
    session.log_extras.append(run_.log_extra)
    return run_


def resolve_perception(perception: str | None, world: str) -> tuple[str, str | None]:
    """The perception mode ``None`` stands for — ``"perceived"`` in the sim world when it
    can render, else ``"given"`` — with the reason when rendering ruled it out; an explicit
    mode is returned as it is (``start`` checks it)."""
    if perception is not None:
        return perception, None
    if world != "sim":
        return "given", None
    from glance_say_bt.sim.gl import rendering_available

    ok, why = rendering_available()
    return ("perceived", None) if ok else ("given", why)


def ego_aligner() -> Any:
    """The aligner the perceived sim world's tree uses (imports OpenCV on first use)."""
    from glance_say_bt.harness.perceived import ego_aligner as make

    return make()


def voiced_dialogue(talk: Any, scene: SceneGraph,
                    registry: PrimitiveRegistry | None = None) -> Any:
    """The user's lines through espeak-ng and pocketsphinx (the whole audio path), the
    recogniser's grammar built from the registry and the scene's names."""
    from glance_say_bt.dialogue.grammar import scene_vocabulary
    from glance_say_bt.dialogue.recognition import PocketSphinxRecognizer
    from glance_say_bt.dialogue.speech import VoicedDialogue
    from glance_say_bt.dialogue.voice import espeak_available
    from glance_say_bt.primitives.library import builtin_registry

    if not espeak_available():
        raise ValueError("--voice needs espeak-ng to speak the user's lines: "
                         "apt-get install espeak-ng")
    recognizer = PocketSphinxRecognizer(registry if registry is not None else builtin_registry(),
                                        vocabulary=scene_vocabulary(scene))
    return VoicedDialogue(talk, recognizer)


def run(
    name: str,
    *,
    world: WorldKind | str = "kinematic",
    seed: int = 0,
    log_path: Path | str | None = None,
    on_tick: Callable[[ScenarioRun], None] | None = None,
    cameras: bool = False,
    voice: bool = False,
    perception: str | None = None,
) -> tuple[ScenarioRun, bool, str]:
    """Play a scenario to its end (or its time limit) and judge it."""
    sr = start(name, world=world, seed=seed, log_path=log_path, cameras=cameras, voice=voice,
               perception=perception)
    if on_tick is not None:
        sr.session.on_tick.append(lambda _s: on_tick(sr))
    max_ticks = int(sr.time_limit_s() * sr.session.rate_hz)
    try:
        finished = sr.session.run_until(sr.finished, max_ticks)
    finally:
        sr.session.close()
    if not finished:
        limit = f"{sr.time_limit_s():.0f} s"
        return sr, False, f"did not finish within {limit} (outcome {sr.session.outcome!r})"
    ok, why = sr.judge()
    return sr, ok, why
