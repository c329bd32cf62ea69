"""When the robot asks: the confirmation protocols of the dialogue (paper §III-C, Table III).

The confirmation dialogue (:func:`~glance_say_bt.trees.dialogue.confirmation_subtree`)
offers the best object and, on a "no", the second best; the protocol (``confirm=``, a
:data:`ConfirmProtocol`) says how an offer goes:

* ``"paper"`` — the paper's dialogue: the arm goes to the object (``HoverAbove``, or with
  shared control ``CommitToTarget``) until it is there, stops, and only then asks
  "Shall I …?"; it waits there, still, for the answer, so the user judges the offer by what
  the gripper is above. *yes* → execute; *no* → the second best, the same way; *no* again
  (or no answer) → home and re-infer. An offer the arm cannot reach fails without a question
  and the next is offered. ``bench tasks`` runs it by default
  (:func:`glance_say_bt.harness.task_runner.run_task`).
* ``"none"`` — the protocol of the paper's Table III: the robot acts on the first inference,
  with no question and no second offer (the plan's first move goes to the object).
* ``"while-moving"`` — the question is asked as the arm sets off (the motion ∥ the
  question): the answer comes while it travels, *yes* hands the arm to the plan wherever it
  is (the plan's first move goes on to the same object at the primitive's speed) and *no*
  halts it. It saves the wait for the arrival; it is what :func:`~glance_say_bt.trees.root.
  build_root` builds unless told otherwise (:data:`DEFAULT_CONFIRM`: ``glance-say demo`` and
  ``live``).

Why a module of its own: the protocol is a choice of tree shape, kept apart from the
dialogue's leaves (:mod:`glance_say_bt.trees.dialogue`), which this module does not import;
the dialogue passes its leaves in (:func:`confirmed_branch`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal, get_args

import py_trees
from py_trees.common import Access, Status

from glance_say_bt.control.shared import SharedControlConfig
from glance_say_bt.primitives.context import PrimitiveContext
from glance_say_bt.spatial import Pose
from glance_say_bt.trees import keys
from glance_say_bt.trees.arm import ArmGoalLeaf
from glance_say_bt.trees.sensing import read
from glance_say_bt.trees.shared_control import CommitToTarget

ConfirmProtocol = Literal["paper", "none", "while-moving"]
CONFIRM_PROTOCOLS: tuple[ConfirmProtocol, ...] = get_args(ConfirmProtocol)
DEFAULT_CONFIRM: ConfirmProtocol = "while-moving"
"""The protocol :func:`~glance_say_bt.trees.root.build_root` builds unless told otherwise
(demo, live and the benches that build the tree themselves); ``bench tasks`` runs
``"paper"``."""

HOVER_ABOVE_M = 0.15  # how far above an object's top the arm offers it

Factory = Callable[[int], py_trees.behaviour.Behaviour]  # offer index (0 = best) -> leaf


def resolve_confirm(confirm: object) -> ConfirmProtocol:
    """``confirm`` as a :data:`ConfirmProtocol`; anything else is a ``ValueError`` naming it
    and the protocols there are."""
    for protocol in CONFIRM_PROTOCOLS:
        if confirm == protocol and isinstance(confirm, str):
            return protocol
    raise ValueError(f"confirm must be one of {', '.join(map(repr, CONFIRM_PROTOCOLS))}, "
                     f"got {confirm!r}")


class HoverAbove(ArmGoalLeaf):
    """Moves the arm above the offered object, so the user sees what the robot understood."""

    def __init__(
        self, ctx: PrimitiveContext, height_m: float = HOVER_ABOVE_M, name: str = "HoverAbove"
    ):
        super().__init__(ctx, name)
        self.height_m = height_m
        self.target: str | None = None
        self.bb = self.attach_blackboard_client(name)
        self.bb.register_key(keys.CANDIDATE, access=Access.READ)

    def initialise(self) -> None:
        self.target = read(self.bb, keys.CANDIDATE)
        scene, robot = self.ctx.scene, self.ctx.robot
        if self.target is None or not scene.has(self.target):
            self.target = None
            return
        obj = scene.object(self.target)
        above = Pose(
            (obj.pose.pos_m[0], obj.pose.pos_m[1], scene.top_z_m(self.target) + self.height_m),
            robot.home_pose.quat_xyzw,
        )
        robot.move_to(above)
        self.feedback_message = f"moving above {self.target}"

    def update(self) -> Status:
        if self.target is None:
            self.feedback_message = "no object to offer"
            return Status.FAILURE
        return self.goal_outcome(f"above {self.target}", f"cannot reach above {self.target}")


def go_to_offer(ctx: PrimitiveContext, config: SharedControlConfig,
                index: int) -> py_trees.behaviour.Behaviour:
    """How the arm shows offer ``index``: hovers above the object (shared control ``off``)
    or commits to its pre-grasp (``discrete``, ``continuous``)."""
    if config.mode == "off":
        return HoverAbove(ctx, name=f"HoverAbove{index + 1}")
    return CommitToTarget(ctx, config, name=f"CommitTo{index + 1}")


def confirmed_branch(
    confirm: ConfirmProtocol | str,
    *,
    choose: Factory,
    go_to: Factory,
    ask: Factory,
    offers: int = 2,
) -> py_trees.behaviour.Behaviour:
    """The branch between the candidates and the execution, for protocol ``confirm``: SUCCESS
    with the confirmed offer on the blackboard, FAILURE when every offer was declined (or
    could not be shown). ``choose(i)`` puts candidate ``i`` on the blackboard, ``go_to(i)``
    shows it with the arm, ``ask(i)`` asks and waits (SUCCESS: yes); ``offers``: how many
    candidates are offered before giving up.

    * ``paper``: ``Confirmed`` (Selector) of ``Offer<i>`` = choose → go to → ask (Sequence);
    * ``while-moving``: ``Offer<i>`` = choose → ``ShowAndAsk<i>`` (go to ∥ ask, ended by
      the answer);
    * ``none``: just ``choose(0)``: the first inference, unasked.
    """
    protocol = resolve_confirm(confirm)
    if protocol == "none":
        return choose(0)
    confirmed = py_trees.composites.Selector("Confirmed", memory=True)
    for i in range(offers):
        seq = py_trees.composites.Sequence(f"Offer{i + 1}", memory=True)
        question = ask(i)
        if protocol == "paper":
            seq.add_children([choose(i), go_to(i), question])
        else:
            ask_while_moving = py_trees.composites.Parallel(
                f"ShowAndAsk{i + 1}",
                policy=py_trees.common.ParallelPolicy.SuccessOnSelected([question],
                                                                        synchronise=True),
                children=[go_to(i), question],
            )
            seq.add_children([choose(i), ask_while_moving])
        confirmed.add_child(seq)
    return confirmed
