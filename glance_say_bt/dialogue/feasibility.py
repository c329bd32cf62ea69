"""Whether the objects a command names can take the part it gives them, before any motion.

"Pour the cup onto the table" names a pour whose target holds nothing; "put the cup into the
plate" a put into something that is not a container; "pick up the table" a pick of the
workspace itself. Each is refused with its reason ("I can't pour into the table: it is a
surface, nothing can be poured into it.") rather than confirmed, planned and failed with
the arm already moving.

What an object can be is read from the primitive's own static preconditions (``graspable``,
``container``: properties of the object, not of the scene's state, see
:data:`~glance_say_bt.topology.relations.STATIC_PREDICATES`), so a plugin primitive is
checked by what it declares; one rule comes from the words themselves: whatever is named
after "into", "in" or "inside" must be a container. State that can change (what is held,
what stands on what) is never checked here: the planner plans around it.

:func:`infeasibility` is a pure function of the primitive, the filled parameters, the
relation each was said with and the scene's object kinds.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any

from glance_say_bt.registry import PrimitiveSpec
from glance_say_bt.topology.relations import STATIC_PREDICATES, Atom, parse_conditions
from glance_say_bt.topology.scene_graph import SceneGraph

#: relations (see :attr:`glance_say_bt.dialogue.roles.Mention.relation`) that need a container
INTO_RELATIONS = frozenset({"in"})


@dataclass(frozen=True)
class Refusal:
    """Why the command cannot be done: ``slot`` names ``obj``, which cannot be what the
    primitive needs there; ``reason`` is the sentence the robot says."""

    slot: str
    obj: str
    reason: str
    #: what ``obj`` is not: ``"graspable"`` or ``"container"`` (a static predicate)
    predicate: str = "container"


def _name(scene: SceneGraph, node_id: str) -> str:
    try:
        return f"the {scene.object(node_id).label}"
    except KeyError:
        return f"the {scene.support(node_id).label}"


def _is_support(scene: SceneGraph, node_id: str) -> bool:
    return any(sup.id == node_id for sup in scene.supports())


def _why_not(predicate: str, scene: SceneGraph, node_id: str) -> str:
    """Why ``node_id`` is not ``predicate``, in words."""
    surface = _is_support(scene, node_id)
    if predicate == "graspable":
        return ("it is the surface things stand on, not an object I can hold" if surface
                else "it is not something I can grasp")
    if predicate == "container":
        return ("it is a surface, so nothing can be poured or put into it" if surface
                else "it is not a container, so it cannot hold anything")
    return f"it is not {predicate}"


def _verb(spec: PrimitiveSpec, slot: str) -> str:
    """How the refusal names the action: "pick up the table", "pour into the table"."""
    slots = [p.name for p in spec.params if p.type is str]
    verb = {"pick": "pick up"}.get(spec.name, spec.name)
    if slots and slot != slots[0] and any(
            p.name == slot and "into" in p.description for p in spec.params):
        return f"{verb} into"  # pour's y: "the container to pour into"
    return verb


def infeasibility(
    spec: PrimitiveSpec,
    params: Mapping[str, Any],
    scene: SceneGraph,
    relations: Mapping[str, str | None] | None = None,
    *,
    slots: Collection[str] | None = None,
) -> Refusal | None:
    """The first thing that makes ``spec`` with ``params`` impossible in ``scene`` whatever
    its state, or ``None``.

    Checked: each static precondition of the primitive over a single parameter
    ("graspable(x)", "container(y)"), and that a parameter said with "into" / "in"
    (``relations[slot]`` is ``"in"``) is a container. ``slots`` limits the check to those
    parameters (the matcher passes the ones the user named: an object gaze brought in is
    skipped by the candidate offer instead); parameters that are no node of the scene are
    skipped (the matcher asks about those)."""
    relations = relations or {}
    bound = {k: v for k, v in params.items()
             if isinstance(v, str) and scene.has(v) and (slots is None or k in slots)}
    if not bound:
        return None
    for cond in parse_conditions(spec.pre):
        literals = cond.literals()
        if not all(lit.atom.predicate in STATIC_PREDICATES for lit in literals):
            continue
        if len(cond.variables) != 1 or not cond.variables <= set(bound):
            continue
        if cond.bind(bound).holds(scene):
            continue
        slot = next(iter(cond.variables))
        atom: Atom = literals[0].atom
        why = _why_not(atom.predicate, scene, bound[slot])
        return Refusal(slot, bound[slot],
                       f"I can't {_verb(spec, slot)} {_name(scene, bound[slot])}: {why}.",
                       atom.predicate)
    for slot, obj in bound.items():
        if relations.get(slot) not in INTO_RELATIONS:
            continue
        if _is_support(scene, obj) or not scene.object(obj).is_container:
            why = _why_not("container", scene, obj)
            return Refusal(slot, obj, f"I can't put anything into {_name(scene, obj)}: {why}.")
    return None
