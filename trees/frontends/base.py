"""The front-end contract: :class:`FrontEnd`, the base of every interaction method, and the
data it shares with the tree and the simulated user (:class:`StepGoal`, :class:`GuiState`,
:class:`UserView`).

A :class:`FrontEnd` builds the ``Interaction`` subtree of the root (the branch under the
stop branch, see :func:`glance_say_bt.trees.root.build_root`) and says how a user who knows
it uses it (:meth:`FrontEnd.user_gaze`, :meth:`FrontEnd.utterance`): the simulated user
(:mod:`glance_say_bt.harness.task_user`) adds reaction times, gaze noise and answer errors to
that strategy. Everything a front-end shows the user beyond the objects (gaze buttons on
the glasses' display, a prompt) goes on the blackboard as a :class:`GuiState` under
:data:`~glance_say_bt.trees.keys.GUI`; :class:`~glance_say_bt.trees.sensing.SampleGaze`
hands the buttons to the gaze source with the object ellipses, as a display would show them.

Why a module of its own: every method's module and the harness's simulated user build on
this contract, and it builds on no other module of the package (the bottom of
:mod:`glance_say_bt.trees.frontends`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import py_trees

from glance_say_bt.camera import Ellipse

if TYPE_CHECKING:
    from glance_say_bt.clock import Clock
    from glance_say_bt.control.shared import SharedControlConfig
    from glance_say_bt.dialogue.io import DialogueIO
    from glance_say_bt.dialogue.matcher import CommandMatcher
    from glance_say_bt.primitives.context import PrimitiveContext
    from glance_say_bt.registry import PrimitiveRegistry


BUTTON_PREFIX = "button:"  # keys of gaze buttons among the ellipses the gaze source sees


@dataclass(frozen=True)
class StepGoal:
    """What the user wants from one step, in the robot's terms: the primitive and its object
    ids (``objects``), what they say for it (``say``) and what they look at (``glance``:
    the visible object meant, then an optional destination for a deictic word). The
    glance can differ from ``objects[0]`` when the object is hidden (the lid over it)."""

    action: str
    objects: tuple[str, ...]
    say: str = ""
    glance: tuple[str, ...] = ()

    @property
    def target(self) -> str:
        return self.objects[0]

    @property
    def destination(self) -> str | None:
        return self.objects[1] if len(self.objects) > 1 else None


@dataclass(frozen=True)
class GuiState:
    """What a front-end shows now: a ``prompt`` (what it waits for: ``"object"``,
    ``"action"``, ``"destination"``, ``"teleop"`` ...) and gaze buttons by key
    (``button:<name>``) as ellipses in ego-image pixels."""

    prompt: str
    buttons: Mapping[str, Ellipse] = field(default_factory=dict)


@dataclass(frozen=True)
class UserView:
    """What the simulated user knows when choosing where to look: the step's goal, the
    objects in view, the front-end's display, what the hand holds, and the true world
    (``object_pos_m``: id -> world position; ``tcp_pos_m``: the gripper's position), as a
    person at the table sees it."""

    goal: StepGoal
    ego: Mapping[str, Ellipse]
    gui: GuiState | None
    holding: str | None
    object_pos_m: Callable[[str], tuple[float, float, float] | None]
    tcp_pos_m: tuple[float, float, float]
    t_in_step_s: float
    destination_due: bool = False  # the user model's moment to look at the destination


class FrontEnd:
    """One interaction method. Subclasses build :meth:`interaction` and describe their user.

    ``name`` is the key :func:`make_frontend` knows it by; ``label`` the table's name;
    ``uses_gaze`` / ``uses_speech`` say which modalities the user needs (the simulated user
    gives no gaze / says nothing otherwise); ``shared_control`` is the mode it runs with.
    """

    name = "frontend"
    label = "front-end"
    uses_gaze = True
    uses_speech = True
    shared_control: str = "off"
    #: builds its interaction on the confirmation dialogue, so :meth:`interaction` also takes
    #: ``confirm=`` (the protocol, :mod:`glance_say_bt.trees.confirm`) from ``build_root``
    takes_confirm = False

    def interaction(
        self,
        ctx: PrimitiveContext,
        registry: PrimitiveRegistry,
        matcher: CommandMatcher,
        dialogue: DialogueIO,
        clock: Clock,
        shared_control: SharedControlConfig,
    ) -> py_trees.behaviour.Behaviour:
        raise NotImplementedError

    def utterance(self, goal: StepGoal) -> str | None:
        """What the user says to start the step (``None``: nothing)."""
        return goal.say if self.uses_speech else None

    def user_gaze(self, view: UserView) -> str | None:
        """The key (object id or ``button:...``) a user of this front-end looks at now."""
        return _glance_default(view)

    def supports(self, goal: StepGoal) -> bool:
        """Whether the interface can express the step at all (FreeView has no swap); a
        runner fails a step it cannot express at once, with that reason."""
        return True

    def interactions_needed(self, goal: StepGoal, holding: str | None) -> int:
        """How many interactions (each ending with an outcome) one step takes."""
        return 1

    def estimator(self) -> Any:
        """The intent estimator the front-end runs (``None``: sticky-glance)."""
        return None


def _glance_default(view: UserView) -> str | None:
    """Look at the glanced object, then at the destination once the user model says so
    (halfway through saying the command: a deictic "there" comes at its end)."""
    glance = view.goal.glance or view.goal.objects
    if len(glance) > 1 and view.destination_due:
        return glance[1]
    return glance[0]
