"""Ours without gaze (``without_gaze``, the modality ablation "w/o gaze"): ours with speech
alone; objects are named, look-alikes by where they stand
(:mod:`glance_say_bt.dialogue.grid_refs`).

Why a module of its own: one module per interaction method; the tree is ours
(:func:`~glance_say_bt.trees.dialogue.confirmation_subtree`), what is its own is how the user
names objects without pointing (:meth:`WithoutGazeFrontEnd.refer`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from glance_say_bt.trees.confirm import DEFAULT_CONFIRM
from glance_say_bt.trees.dialogue import confirmation_subtree
from glance_say_bt.trees.frontends.base import FrontEnd, StepGoal, UserView
from glance_say_bt.trees.frontends.scene_lookup import scene_object

if TYPE_CHECKING:
    from glance_say_bt.topology.scene_graph import SceneGraph


class WithoutGazeFrontEnd(FrontEnd):
    """Ours without gaze (the paper's modality ablation "w/o gaze"): the same dialogue,
    confirmation and planner, but the user gives no gaze, so every object is named.

    The tree is :func:`~glance_say_bt.trees.dialogue.confirmation_subtree` in shared-control
    mode ``discrete``: no motion before the command (there is no intent to drift toward),
    and after it the arm commits to the offered object as ours does, so only the modality
    differs from ours. (Mode ``off`` hovers over the offered object instead; for a put the
    offered object is the held one, and the hover raised the arm so that the place's IK
    failed at seed 1 on two S3 tasks that ours and FAM-HRI complete.) Sticky-glance runs on
    an empty gaze stream. The user says a reference
    language alone resolves (:meth:`utterance`, :meth:`refer`): an object's label, its
    colour where look-alikes differ in colour, else where it stands from the user's seat —
    "the block in the third row, second column" in a grid, "the can on my left" — with
    every deictic ("it", "that", "there") replaced by a name; the matcher reads the
    position words with :mod:`glance_say_bt.dialogue.grid_refs` (rows from the user's side,
    columns from the user's left). Timing: as ours without gaze (the user needs no look
    before speaking; the simulated user's reaction time still precedes the speech).
    """

    name = "without_gaze"
    label = "w/o gaze"
    uses_gaze = False
    shared_control = "discrete"
    takes_confirm = True

    def __init__(self) -> None:
        self._scene: SceneGraph | None = None

    def interaction(self, ctx, registry, matcher, dialogue, clock, shared_control,  # type: ignore[no-untyped-def]
                    confirm=DEFAULT_CONFIRM):
        self._scene = ctx.scene  # to name objects as the user sees them (utterance)
        return confirmation_subtree(ctx, registry, matcher, dialogue, clock,
                                    shared_control=shared_control, confirm=confirm)

    def user_gaze(self, view: UserView) -> str | None:
        return None

    def refer(self, obj_id: str) -> str:
        """How the user names ``obj_id`` without pointing: "the cup", "the red block", "the
        block in the first row, third column" (from the scene the tree acts on)."""
        scene = self._scene
        obj = scene_object(scene, obj_id) if scene is not None else None
        if scene is None or obj is None:
            support = next((s for s in scene.supports() if s.id == obj_id), None) \
                if scene is not None else None
            return f"the {support.label if support else obj_id.replace('_', ' ')}"
        from glance_say_bt.dialogue.grid_refs import describe

        label = obj.label.lower()
        colour = (obj.attributes or {}).get("colour")
        rivals = [o for o in scene.objects() if o.id != obj_id and o.label.lower() == label]
        name = f"the {label}"
        if rivals and isinstance(colour, str) and any(
                (o.attributes or {}).get("colour") != colour for o in rivals):
            name = f"the {colour} {label}"
            rivals = [o for o in rivals if (o.attributes or {}).get("colour") == colour]
        if rivals:
            pos = {o.id: (float(o.pose.pos_m[0]), float(o.pose.pos_m[1]))
                   for o in (obj, *rivals)}
            where = describe(obj_id, list(pos), pos)
            if where:
                name = f"{name} {where}"
        return name

    def utterance(self, goal: StepGoal) -> str | None:
        names = [self.refer(o) for o in goal.objects]
        action = goal.action
        if action == "pick":
            verb = "grasp" if goal.say.lower().startswith("grasp") else "pick up"
            return f"{verb} {names[0]}"
        if action == "put" and len(names) > 1:
            dest = scene_object(self._scene, goal.objects[1]) if self._scene is not None else None
            into = dest is not None and dest.is_container
            return f"put {names[0]} {'in' if into else 'on'} {names[1]}"
        if action == "pour" and len(names) > 1:
            return f"pour {names[0]} into {names[1]}"
        if action == "swap" and len(names) > 1:
            return f"swap {names[0]} and {names[1]}"
        return " ".join([action, " and ".join(names)])
