"""Play a task (``glance_say_bt.harness.tasks``) through the real root tree in the MuJoCo twin with
one interaction method (a front-end, :mod:`glance_say_bt.trees.frontends`) and a stated
simulated user (:mod:`glance_say_bt.harness.task_user`), and judge each step from the physics:
the runner the task benchmark builds on.

Each step becomes a :class:`~glance_say_bt.trees.frontends.StepGoal` (the primitive and
objects its end conditions name) that the user pursues through the front-end; the step ends
after the front-end's number of interactions for it, or at the first that does not end
"done", or after ``step_timeout_s``. Definitions, as in the paper: **command duration** —
from the step's start until the robot holds the step's complete command (primitive and
objects: for ours the matched utterance, for gaze GUIs the last selection; the first
complete command whose primitive is the step's, else the last one; plus the front-end's
``command_latency_s`` when it determines the target later, as FAM-HRI's fusion); **task
duration** — from the first step's start to the last step's outcome. The remaining distance
(gripper to the target object) at the command, over the distance at the step's start, is
recorded for the shared-control ablation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from glance_say_bt.harness.task_user import UserParams
from glance_say_bt.harness.tasks import Step, Task, judge_step, snapshot_poses
from glance_say_bt.intent.choice import make_intent
from glance_say_bt.trees.frontends import FrontEnd, StepGoal, make_frontend

STEP_TIMEOUT_S = 120.0


@dataclass(frozen=True)
class StepResult:
    say: str
    ok: bool
    why: str
    outcome: str | None
    command_s: float | None  # step start -> complete command
    duration_s: float | None  # step start -> outcome
    start_distance_m: float | None = None  # gripper to the target at the step's start
    command_distance_m: float | None = None  # ... at the command


@dataclass
class TaskResult:
    task: str
    seed: int
    method: str = "ours"
    steps: list[StepResult] = field(default_factory=list)

    @property
    def success(self) -> bool:
        return bool(self.steps) and all(s.ok for s in self.steps)

    @property
    def duration_s(self) -> float | None:
        done = [s.duration_s for s in self.steps if s.duration_s is not None]
        return float(sum(done)) if len(done) == len(self.steps) else None


def step_goal(step: Step) -> StepGoal:
    """The primitive and objects a step's end conditions ask for: ``held X`` -> pick(X);
    ``on``/``in`` [X, Y] -> put(X, Y); ``in`` [beads(X), Y] -> pour(X, Y); ``swapped`` [A,
    B] -> swap(A, B); else pick of what is glanced at."""
    for cond in step.expect:
        if cond.relation == "held":
            return StepGoal("pick", (cond.args[0],), step.say, step.glance)
        if cond.relation == "swapped":
            return StepGoal("swap", tuple(cond.args[:2]), step.say, step.glance)
        if cond.relation in ("on", "in") and len(cond.args) >= 2:
            subject = cond.args[0]
            if subject.startswith("beads(") and subject.endswith(")"):
                return StepGoal("pour", (subject[6:-1], cond.args[1]), step.say, step.glance)
            return StepGoal("put", (subject, cond.args[1]), step.say, step.glance)
    return StepGoal("pick", (step.target,), step.say, step.glance)


def run_task(task: Task, seed: int = 0, *, method: FrontEnd | str = "ours",
             user: UserParams | None = None, rate_hz: float = 20.0,
             step_timeout_s: float = STEP_TIMEOUT_S,
             shared_control: str | None = None, perception: str = "given",
             detector: str = "rendered",
             intent: str | None = None, confirm: str = "paper") -> TaskResult:
    """Run every step of ``task`` on the layout of ``seed`` with front-end ``method`` and the
    simulated ``user`` (default :class:`UserParams`); a step that does not end within
    ``step_timeout_s`` fails with that reason and ends the task (the arm is stopped).
    ``shared_control`` overrides the front-end's mode (the shared-control ablation).
    ``perception``: ``"given"`` (the simulator's scene graph and ego ellipses) or
    ``"perceived"`` (the robot looks around first and the tree works on what its perception
    found, as ``glance-say demo`` does; needs rendering); with it ``detector``: the ego
    view's detector, ``"rendered"`` (the segmentation render) or ``"onnx"`` (the shipped
    segmenter on RGB, identities from the alignment alone). ``intent``: the intent estimator
    of front-ends that run the tree's own (``ours`` and its ablations; ``None``: the paper's
    sticky-glance). ``confirm``: the confirmation protocol of ours and the front-ends on its
    dialogue (:mod:`glance_say_bt.trees.confirm`: ``"paper"``, reach the object, pause, ask;
    ``"none"``, act on the first inference; ``"while-moving"``, ask as the arm sets off)."""
    from glance_say_bt.harness.scenarios import ego_aligner, perceive_workspace, voiced_dialogue
    from glance_say_bt.harness.task_user import SimulatedUser
    from glance_say_bt.sim.ego_source import SimEgoView
    from glance_say_bt.sim.head import HeadModel
    from glance_say_bt.sim.twin import make_twin
    from glance_say_bt.trees import keys
    from glance_say_bt.trees.confirm import resolve_confirm
    from glance_say_bt.trees.root import Session

    protocol = resolve_confirm(confirm)
    if perception not in ("given", "perceived"):
        raise ValueError(f"perception must be 'given' or 'perceived', got {perception!r}")
    if detector not in ("rendered", "onnx"):
        raise ValueError(f"detector must be 'rendered' or 'onnx', got {detector!r}")
    if detector == "onnx" and perception != "perceived":
        raise ValueError("detector='onnx' runs the ego view through the learned segmenter: "
                         "it needs perception='perceived'")
    frontend = make_frontend(method)
    hooks: tuple[Any, ...] = ()
    if perception == "perceived":
        from glance_say_bt.harness.perceived import perception_hooks

        hooks = tuple(perception_hooks(texture_seed=int(seed)))
    twin = make_twin(task.scene_spec(seed), spec_hooks=hooks, settle_s=0.5)
    clock = twin.clock
    head = HeadModel(np.random.default_rng([int(seed), 11]))
    workspace = None
    if perception == "perceived":
        ego, workspace = perceive_workspace(twin, head, int(seed), detector=detector)
    else:
        ego = SimEgoView(clock, head)
    holder: dict[str, Any] = {}
    params = user or UserParams()
    person = SimulatedUser(clock, frontend, _world_view(twin, holder),
                           np.random.default_rng([int(seed), 3]), params)
    heard = voiced_dialogue(person, twin.scene) if params.speech == "audio" else person
    session = Session.create(twin.ctx, heard, ego, person, rate_hz=rate_hz,
                             frontend=frontend,
                             shared_control=shared_control or frontend.shared_control,
                             robot_view=workspace,
                             aligner=ego_aligner() if workspace is not None else None,
                             estimator=make_intent(intent), confirm=protocol)
    holder["session"] = session
    holder["key"] = keys
    result = TaskResult(task.id, int(seed), method=frontend.name)
    try:
        for step in task.steps:
            outcome = _play_step(session, twin, person, step, step_timeout_s)
            result.steps.append(outcome)
            if not outcome.ok:
                break
    finally:
        session.close()
    return result


def _world_view(twin: Any, holder: dict[str, Any]) -> Any:
    """What the simulated user sees of the world: true positions, labels, colours and
    footprints of the objects, the gripper and what it holds, and the front-end's display.
    The offer is judged from these (watching the arm), never from the tree's command."""
    from glance_say_bt.harness.task_user import WorldView

    def bb(key: str) -> Any:
        session = holder.get("session")
        return None if session is None else session.blackboard(key)

    def pos(obj: str) -> tuple[float, float, float] | None:
        return tuple(twin.world.body_pose(obj).pos_m) if obj in twin.world.object_ids else None

    def label(obj: str) -> str:
        return twin.scene.object(obj).label if twin.scene.has(obj) else obj

    def radius(obj: str) -> float:
        if not twin.scene.has(obj):
            return 0.0
        size = twin.scene.object(obj).size_m
        return 0.5 * float(min(size[0], size[1]))

    def colour(obj: str) -> str | None:
        if not twin.scene.has(obj):
            return None
        value = (twin.scene.object(obj).attributes or {}).get("colour")
        return value if isinstance(value, str) else None

    return WorldView(pos, lambda: tuple(twin.robot.ee_pose().pos_m), twin.robot.holding,
                     lambda: bb(holder["key"].GUI), label,
                     objects=lambda: tuple(twin.world.object_ids), radius_m=radius,
                     colour=colour)


def _play_step(session: Any, twin: Any, person: Any, step: Step, timeout_s: float) -> StepResult:
    from glance_say_bt.dialogue.matcher import CommandMatch
    from glance_say_bt.trees import keys

    goal = step_goal(step)
    if not person.frontend.supports(goal):
        return StepResult(step.say, False, f"{person.frontend.label} cannot express a "
                          f"{goal.action}", None, None, None)
    start = snapshot_poses(twin.world)
    t0 = session.clock.now_s()
    person.begin_step(goal)
    needed = person.frontend.interactions_needed(goal, twin.robot.holding())
    before = session.blackboard(keys.COMMAND)
    start_m = _distance(twin, goal.target)
    command_at: float | None = None
    command_m: float | None = None
    matched = False
    latency = float(getattr(person.frontend, "command_latency_s", 0.0))
    done = 0
    was_over = session.interaction_over()
    started = False
    for _ in range(int(timeout_s * session.rate_hz)):
        session.tick()
        person.observe()
        command = session.blackboard(keys.COMMAND)
        if isinstance(command, CommandMatch) and command.kind == "command" \
                and command is not before and not matched:
            # the step's own command (a GUI's pick before its put is not yet the command)
            before = command
            matched = command.primitive == goal.action
            command_at, command_m = session.clock.now_s() + latency, _distance(twin, goal.target)
        started = started or not session.waiting_for_command
        over = started and session.interaction_over()
        if over and not was_over:
            if session.outcome != "done":
                break
            done += 1
            started = False
            if done >= needed:
                break
        was_over = over
    else:
        twin.robot.stop()
        return StepResult(step.say, False, f"did not end within {timeout_s:g} s",
                          session.outcome, _since(command_at, t0), None, start_m, command_m)
    ok, why = judge_step(step, twin.world, twin.robot.holding(), start)
    if session.outcome != "done":  # the physics may match by chance; the robot must agree
        ok, why = False, f"the interaction ended {session.outcome!r}; {why}"
    return StepResult(step.say, ok, why, session.outcome, _since(command_at, t0),
                      session.clock.now_s() - t0, start_m, command_m)


def _distance(twin: Any, obj: str) -> float | None:
    if obj not in twin.world.object_ids:
        return None
    tcp = np.asarray(twin.robot.ee_pose().pos_m)
    d = float(np.linalg.norm(tcp - np.asarray(twin.world.body_pose(obj).pos_m)))
    return d if math.isfinite(d) else None


def _since(t: float | None, t0: float) -> float | None:
    return None if t is None else t - t0
