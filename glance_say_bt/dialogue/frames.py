"""Which primitive a verb *frame* asks for, where the verb alone does not say it.

English says a lot with particles and prepositions: "take the can *off* the table" is a pick
(the table is where the can is now, not where it goes), "set it *down*" a put, "bring the cup
*over here*" a move, "make the mug and the glass *change places*" a swap, "hold the bottle
*without lifting* it" a grasp. A sentence embedding of the masked words weighs those small
words little, so the matcher first reads the frame with the rules here: verb classes (what
the verb does to its object: acquire it, place it, carry it, hold it, pour from it) and what
follows (a particle, a source, a destination and its relation). A rule names a primitive
only when the frame leaves no doubt; anything else is left to the matcher's own choice.

:func:`settle` then narrows an ambiguous choice by what each reading would *do*: readings
that would do the same thing ("put the cup on the table" and "move the cup to the table"
both leave it standing on the table) are not worth a question, and a reading the words
contradict ("on top of the box" is not *beside* it, as a move would set it) is dropped.

Verbs not in the registry's phrases are mapped onto a registry verb of the same meaning
(:data:`VERB_LEXICON`: "raise" → "lift", "decant" → "pour"), so both matchers see a verb
they know; a registered primitive that uses one of these words itself keeps it.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass

from glance_say_bt.dialogue.roles import Mention

#: verbs people use that no built-in phrase has, to the registry verb with their meaning
VERB_LEXICON: dict[str, str] = {
    "raise": "lift", "hoist": "lift", "fetch": "get", "collect": "get", "retrieve": "get",
    "remove": "take", "decant": "pour", "drain": "empty", "stick": "put", "pop": "put",
    "plonk": "put", "plop": "put", "deposit": "put", "stash": "put", "stow": "put",
    "insert": "put", "relocate": "move", "reposition": "move",
    "transport": "carry", "haul": "carry", "ferry": "carry", "clasp": "grip",
    "clench": "grip", "poke": "nudge", "shunt": "push", "revolve": "rotate",
    "swivel": "rotate", "pivot": "rotate", "interchange": "exchange",
}
#: verb classes by what they do to the object (canonical registry verbs and synonyms)
ACQUIRE = frozenset({"pick", "take", "lift", "get", "grab"})
PLACE = frozenset({"put", "place", "set", "lay", "drop"})
CARRY = frozenset({"move", "bring", "carry", "shift", "take"})
HOLD = frozenset({"hold", "grasp", "grip", "clutch"})
POUR = frozenset({"pour", "empty"})
#: "change places", "trade positions": whatever the verb before it, the two objects swap
PLACE_NOUNS = frozenset({"places", "positions", "spots", "sides", "locations", "position"})
EXCHANGE_VERBS = frozenset({"change", "trade", "switch", "swap", "exchange", "reverse",
                            "interchange", "changing", "trading", "switching", "swapping"})
#: "without lifting it": hold it where it stands
WITHOUT_MOVING = frozenset({"lifting", "raising", "picking", "moving", "taking", "lift",
                            "raise", "pick", "move"})
#: light-verb idioms that name no action of their own ("take care of the box" is no pick)
VAGUE_IDIOMS: tuple[tuple[str, ...], ...] = (
    ("take", "care", "of"), ("get", "rid", "of"), ("look", "after"), ("see", "to"),
    ("mess", "with"), ("play", "with"),
)
VAGUE = "?"
"""What :func:`frame_rule` returns for a vague idiom: ask what to do."""


@dataclass(frozen=True)
class Frame:
    """The verb and what follows it."""

    verb: str | None  # the head verb in its base form
    particles: frozenset[str]
    sources: tuple[Mention, ...]  # "off the table", "out of the bowl"
    dests: tuple[Mention, ...]  # "into the bowl", "next to the plate", "here"
    objects: tuple[Mention, ...]


def read_frame(
    words: Sequence[str], mentions: Sequence[Mention], base: Callable[[str], str | None]
) -> Frame:
    """The frame of ``words``: ``base`` gives a word's verb base form, or ``None``."""
    inside = {i for m in mentions for i in range(m.index, m.index + len(m.words))}
    # the head verb is said before "without" ("hold it without lifting it": hold)
    head = words.index("without") if "without" in words else len(words)
    verb = next((b for i, w in enumerate(words[:head]) if i not in inside
                 and (b := base(w)) is not None), None)
    particles = frozenset(w for i, w in enumerate(words) if i not in inside
                          and w in ("up", "down", "off", "out", "over", "away", "around"))
    usable = [m for m in mentions if not m.is_landmark]
    return Frame(
        verb, particles,
        tuple(m for m in usable if m.relation == "from"),
        tuple(m for m in usable if m.is_destination),
        tuple(m for m in usable if m.relation is None),
    )


def frame_rule(
    words: Sequence[str], frame: Frame, known: Collection[str]
) -> str | None:
    """The primitive the frame leaves no doubt about (one of ``known``), :data:`VAGUE` for
    an idiom that names no action, else ``None`` (the matcher chooses)."""
    said = set(words)
    choice = _rule(words, said, frame)
    if choice == VAGUE or choice in known:
        return choice
    return None


def _rule(words: Sequence[str], said: set[str], f: Frame) -> str | None:
    if any(tuple(words[i:i + len(p)]) == p for p in VAGUE_IDIOMS for i in range(len(words))):
        return VAGUE
    if said & PLACE_NOUNS and said & EXCHANGE_VERBS:
        return "swap"  # "make the mug and the cup change places"
    if "without" in said and said & WITHOUT_MOVING and (f.verb in HOLD | ACQUIRE):
        return "grasp"  # "hold the bottle without lifting it"
    if ("hold" in said and "of" in said) or ("grip" in said and "on" in said
                                             and f.verb in ACQUIRE | HOLD):
        return "grasp"  # "grab hold of the bottle", "get a grip on the mug"
    verb = f.verb
    if verb in ACQUIRE and not f.dests and (f.sources or f.particles & {"up", "off", "out"}):
        return "pick"  # "take the can off the table", "pick that one up"
    if verb in PLACE:
        if not f.dests and "down" in f.particles:
            return "put"  # "set it down"
        if f.dests and f.dests[0].relation in ("in", "on"):
            return "put"  # "drop it into the bowl", "place it on top of the box"
        if f.dests and f.dests[0].relation == "next to":
            return "move"
    if verb in CARRY and f.dests:
        d = f.dests[0]
        if d.deictic in ("here", "there") or d.relation in ("to", "next to"):
            return "move"  # "bring the cup over here", "take the cup to the plate"
    if verb in POUR and f.dests and f.dests[0].relation in ("in", "on"):
        return "pour"  # "decant the bottle into the jug"
    return None


def settle(
    candidates: Sequence[str], frame: Frame, is_support: Callable[[Mention], bool]
) -> tuple[str, ...]:
    """The candidates left once readings that do the same as another, or that the
    destination's relation contradicts, are dropped (the robot asks only between readings
    that differ in what it would do). Only the built-in put, move and pour are read."""
    out = list(candidates)
    if not frame.dests:
        return tuple(out)
    d = frame.dests[0]
    rel = d.relation
    if rel == "next to":
        out = [c for c in out if c not in ("put", "pour")] or out  # neither sets it beside
    elif rel in ("in", "on") and not is_support(d) and d.deictic is None:
        out = [c for c in out if c != "move"] or out  # a move sets it beside, not on or in
    if "put" in out and "move" in out and is_support(d) and rel in ("on", "to"):
        # on the table either way: keep the better-ranked one
        out.remove("move" if out.index("put") < out.index("move") else "put")
    return tuple(out)
