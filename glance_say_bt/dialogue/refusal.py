"""A matched command the named objects make impossible, turned into a refusal with its reason.

:func:`refuse_infeasible` is the step between understanding a command and offering it:
"pour the cup onto the table" is understood (a pour of the cup), and refused here, before the
arm moves, because a table holds nothing (:func:`~glance_say_bt.dialogue.feasibility.
infeasibility`). The refusal is an ``incomplete`` match whose question says why and asks for
what would do, so the dialogue's clarification turn reads the answer into the refused slot
("Pour the cup into which container?" "The bowl.").
"""

from __future__ import annotations

from dataclasses import replace

from glance_say_bt.dialogue.feasibility import infeasibility
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.matcher import CommandMatch
from glance_say_bt.dialogue.roles import Lexicon, SlotFiller
from glance_say_bt.registry import PrimitiveRegistry
from glance_say_bt.topology.scene_graph import SceneGraph


def refuse_infeasible(
    match: CommandMatch, scene: SceneGraph, registry: PrimitiveRegistry
) -> CommandMatch:
    """``match`` unchanged when what it names can take its part (or it names no registered
    primitive); otherwise the refusal: kind ``incomplete``, the refused slot first in
    ``missing`` and out of ``params``, ``refused`` the reason and ``question`` the reason
    followed by the question for that slot. Only slots the user named are checked
    (:attr:`CommandMatch.named`)."""
    if match.kind not in ("command", "incomplete") or match.primitive not in registry \
            or match.refused is not None:
        return match
    spec = registry.get(match.primitive)
    refusal = infeasibility(spec, match.params, scene, match.named, slots=match.named)
    if refusal is None:
        return match
    params = {k: v for k, v in match.params.items() if k != refusal.slot}
    filler = SlotFiller(scene, Lexicon.of(scene), IntentSnapshot())
    ask = filler.ask_for(spec, refusal.slot, params)
    return replace(
        match, kind="incomplete", params=params,
        missing=tuple(dict.fromkeys([refusal.slot, *match.missing])),
        question=f"{refusal.reason} {ask}", refused=refusal.reason, phrase=None,
    )


def refuse_by_matcher(match: CommandMatch, scene: SceneGraph, matcher: object) -> CommandMatch:
    """:func:`refuse_infeasible` on ``matcher``'s registry (a designer's plugin primitives'
    preconditions count too); ``match`` unchanged for a matcher without one. How ``parse``
    and the dialogue tree check every match, so both refuse the same commands."""
    registry = getattr(matcher, "registry", None)
    if isinstance(registry, PrimitiveRegistry):
        return refuse_infeasible(match, scene, registry)
    return match

