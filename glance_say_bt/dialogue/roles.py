"""Which objects a command's words name or point at, and which parameter each one fills.

Speech names objects three ways: by name ("the green bowl"), by pointing words whose
referent is wherever the eyes were when the word was said ("put *that* *there*"), or not at
all ("pour it into the bowl" with the cup glanced at, "pick it up"). This module finds the
mentions in the words, gives each one its role (the thing acted on, or the destination after
"into", "on", "next to", "there"), and resolves it against the scene graph and the intent
history at the word's own time. It never guesses: a name that fits nothing in the scene, a
name that fits two objects no glance tells apart, or a name that disagrees with the glance
becomes a question.

Both command matchers (keyword and embedding) use it; they differ only in how they choose
the primitive.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from glance_say_bt.dialogue.answers import tokens
from glance_say_bt.dialogue.grid_refs import attach_places, narrow
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.registry import PrimitiveSpec
from glance_say_bt.topology.scene_graph import SceneGraph

DEICTIC_WORDS = ("it", "this", "that", "these", "those", "them", "there", "here")
PLACE_DEICTICS = frozenset({"there", "here"})
#: pronouns that refer to the topic, not to what is pointed at: with something in the
#: gripper they mean it ("put it there"); "this" / "that" still follow the glance
TOPIC_PRONOUNS = frozenset({"it"})
DETERMINERS = frozenset({"the", "a", "an", "my", "your", "that", "this", "these", "those"})
#: words after which a mention is where the object goes, and the relation they say
DESTINATION_WORDS: dict[str, str] = {
    "into": "in", "in": "in", "inside": "in", "onto": "on", "on": "on", "to": "to",
    "next": "next to", "beside": "next to", "near": "next to", "by": "next to",
    "over": "on", "atop": "on",
}
SOURCE_WORDS = frozenset({"from", "off", "out", "of"})  # never object nouns
#: words after which a mention is a landmark that picks out the object named before it
#: ("the red block under the lid"): neither acted on nor where anything goes
LANDMARK_WORDS = frozenset({"under", "underneath", "beneath", "below"})
#: words that may join an object to its landmark ("the block hidden under the lid",
#: "the block covered by the lid", "the block that is under the lid")
LANDMARK_JOINERS = frozenset(
    {"hidden", "covered", "that", "which", "is", "lies", "lying", "sits", "sitting",
     "stands", "standing", "by"}
)
#: the relation of a landmark mention (see :attr:`Mention.is_landmark`)
UNDER = "under"
#: words that are never object nouns, so "the left one" or "the other" is not an unknown
#: object (directions, ordinals, quantities, and the pronoun "one")
NOT_NOUNS = frozenset(
    {
        "one", "other", "left", "right", "front", "back", "top", "bottom", "side", "middle",
        "first", "second", "third", "last", "same", "way", "whole", "rest", "table",
        "big", "small", "little", "large", "tall", "short", "empty", "full", "new", "old",
        "around", "over", "up", "down", "away", "please", "now", "again", "too",
        "moment", "minute", "bit", "while", "sec", "favour", "favor", "lot",
        # the robot's own parts ("close your gripper on the cup") are never scene objects
        "hand", "hands", "gripper", "grippers", "fingers", "finger", "claw", "arm",
    }
)
_PRONOUNS = frozenset({"you", "i", "we", "u", "it", "they", "he", "she"})
_COLOURS = frozenset(
    {
        "red", "green", "blue", "yellow", "orange", "purple", "pink", "white", "grey", "gray",
        "black", "brown", "cyan",
    }
)
_DIRECTIONS_RAD = {
    "forward": 0.0, "away": 0.0, "left": math.pi / 2, "back": math.pi, "backward": math.pi,
    "backwards": math.pi, "toward": math.pi, "towards": math.pi, "right": -math.pi / 2,
}


@dataclass(frozen=True)
class Token:
    """One word as heard, with the clock time it was said (``None`` for typed text)."""

    text: str
    t_s: float | None


def timed_tokens(utterance: Utterance | str) -> list[Token]:
    """The utterance's words; each token of a recognised word carries that word's start."""
    if isinstance(utterance, str):
        return [Token(w, None) for w in tokens(utterance)]
    if utterance.words:
        return [Token(w, word.start_s) for word in utterance.words for w in tokens(word.text)]
    return [Token(w, None) for w in tokens(utterance.text)]


@dataclass(frozen=True)
class Lexicon:
    """The scene's object words: labels (and id words) and colours, to object ids."""

    by_label: Mapping[str, tuple[str, ...]]
    by_colour: Mapping[str, tuple[str, ...]]
    label_of: Mapping[str, str]
    support_labels: frozenset[str] = frozenset()  # "table": a place, not a thing to act on
    #: where each object stands (world x forward from the robot, y to its left), to tell
    #: look-alikes apart in a question ("the can on my left")
    pos_xy_m: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    @staticmethod
    def of(scene: SceneGraph, extra_nouns: Iterable[str] = ()) -> Lexicon:
        by_label: dict[str, list[str]] = {}
        by_colour: dict[str, list[str]] = {}
        label_of: dict[str, str] = {}
        pos_xy: dict[str, tuple[float, float]] = {}
        for obj in scene.objects():
            label_of[obj.id] = obj.label.lower()
            pos_xy[obj.id] = (float(obj.pose.pos_m[0]), float(obj.pose.pos_m[1]))
            for word in {obj.label.lower(), *_id_words(obj.id, obj.label)}:
                by_label.setdefault(word, []).append(obj.id)
            colour = obj.attributes.get("colour") if obj.attributes else None
            if isinstance(colour, str):
                by_colour.setdefault(colour.lower(), []).append(obj.id)
        for sup in scene.supports():
            label_of[sup.id] = sup.label.lower()
            by_label.setdefault(sup.label.lower(), []).append(sup.id)
        for noun in extra_nouns:
            by_label.setdefault(noun.lower(), [])
        return Lexicon(
            {k: tuple(v) for k, v in by_label.items()},
            {k: tuple(v) for k, v in by_colour.items()},
            label_of,
            frozenset(sup.label.lower() for sup in scene.supports()),
            pos_xy,
        )

    def label(self, word: str) -> str | None:
        """``word`` as a known label, plural folded ("cups" → "cup", "boxes" → "box")."""
        if word in self.by_label:
            return word
        for cut in ("es", "s"):
            if word.endswith(cut) and word[: -len(cut)] in self.by_label:
                return word[: -len(cut)]
        return None


def _id_words(obj_id: str, label: str) -> set[str]:
    """An id such as ``bowl_green`` is also a name ("bowl"), but its colour part is not."""
    words = {obj_id.lower()}
    parts = [p for p in re.split(r"[_\W\d]+", obj_id.lower()) if p]
    words |= {p for p in parts if p not in _COLOURS and len(p) > 2}
    return words


@dataclass(frozen=True)
class Mention:
    """A span of the words that names or points at one object."""

    index: int  # first token of the span
    words: tuple[str, ...]
    t_s: float | None  # when its head word was said
    label: str | None = None
    colour: str | None = None
    deictic: str | None = None
    unknown: str | None = None  # a noun nothing in the scene is called
    relation: str | None = None  # "in", "on", "next to", "to" (a destination), "from",
    # "under" (a landmark: "the block under the lid")
    support: bool = False  # names a support (the table), not an object
    #: where it stands, said in words ("in the third row", "on my left"): places for
    #: :func:`glance_say_bt.dialogue.grid_refs.narrow`; the span covers those words
    where: tuple[tuple[str, int], ...] = ()

    @property
    def is_destination(self) -> bool:
        return self.relation is not None and self.relation not in ("from", UNDER)

    @property
    def is_landmark(self) -> bool:
        """Names what the mention before it lies under ("the block under *the lid*"): it
        only tells which object is meant, it fills no parameter."""
        return self.relation == UNDER

    @property
    def spoken(self) -> str:
        return " ".join(self.words)


def find_mentions(
    toks: Sequence[Token], lexicon: Lexicon, not_nouns: Iterable[str] = ()
) -> list[Mention]:
    """Object mentions in word order. ``not_nouns`` adds words (the verbs) that must never
    be read as an unknown object after a determiner."""
    skip = (NOT_NOUNS | frozenset(not_nouns) | frozenset(DESTINATION_WORDS) | SOURCE_WORDS
            | LANDMARK_WORDS)
    words = [t.text for t in toks]
    out: list[Mention] = []
    i = 0
    while i < len(words):
        w = words[i]
        start = i
        det = w if w in DETERMINERS else None
        j = i + 1 if det else i
        colour = words[j] if j < len(words) and words[j] in _COLOURS else None
        k = j + 1 if colour else j
        label = lexicon.label(words[k]) if k < len(words) else None
        if label == "can" and k + 1 < len(words) and words[k + 1] in _PRONOUNS:
            label = None  # "can you …": the modal verb, not the drinks can
        if label is not None:
            deictic = det if det in DEICTIC_WORDS else None
            out.append(Mention(start, tuple(words[start : k + 1]), toks[k].t_s, label, colour,
                               deictic, relation=_relation(words, start),
                               support=label in lexicon.support_labels))
            i = k + 1
            continue
        if colour is not None and (det or (k < len(words) and words[k] == "one")):
            end = k + 1 if k < len(words) and words[k] == "one" else k
            out.append(Mention(start, tuple(words[start:end]), toks[j].t_s, None, colour,
                               relation=_relation(words, start)))
            i = max(end, i + 1)
            continue
        if (w == "that" and out and out[-1].index + len(out[-1].words) == i
                and i + 1 < len(words) and words[i + 1] in LANDMARK_JOINERS | LANDMARK_WORDS):
            i += 1  # "the block that is under the lid": a relative pronoun, no pointing
            continue
        if w in DEICTIC_WORDS:
            # "that one", "this thing": the pointing word is the head
            end = i + 1
            if end < len(words) and words[end] in ("one", "thing", "object"):
                end += 1
            rel = _relation(words, start)
            if w in PLACE_DEICTICS:
                rel = rel or "to"  # "there" is always where something goes
            out.append(Mention(start, tuple(words[start:end]), toks[i].t_s, deictic=w,
                               relation=rel))
            i = end
            continue
        followed_by_of = k + 1 < len(words) and words[k + 1] == "of"  # "the contents of"
        if det and k < len(words) and words[k] not in skip and words[k] not in DETERMINERS \
                and words[k].isalpha() and words[k] not in DEICTIC_WORDS and not followed_by_of:
            noun = " ".join(([colour] if colour else []) + [words[k]])
            out.append(Mention(start, tuple(words[start : k + 1]), toks[k].t_s, colour=colour,
                               unknown=noun, relation=_relation(words, start)))
            i = k + 1
            continue
        i += 1
    verbs = frozenset(not_nouns)
    out = [_over_as_particle(m, words, verbs) for m in out]
    return attach_places(out, words, _relation)  # "the block in the third row"


def _over_as_particle(m: Mention, words: Sequence[str], verbs: frozenset[str]) -> Mention:
    """"swap *over* the mug and the box", "hand over the cup": "over" said right after the
    verb is its particle, not "on top of" (as in "tip the cup over the bowl")."""
    i = m.index
    if m.relation == "on" and i >= 2 and words[i - 1] == "over" and words[i - 2] in verbs:
        return replace(m, relation=None)
    return m


def landmarks_of(mentions: Sequence[Mention]) -> dict[int, Mention]:
    """Each landmark mention ("the lid" in "the red block under the lid") by the index of
    the mention it qualifies: the nearest one before it that is no landmark itself."""
    out: dict[int, Mention] = {}
    head: Mention | None = None
    for m in mentions:
        if m.is_landmark:
            if head is not None and head.index not in out:
                out[head.index] = m
        else:
            head = m
    return out


#: words between a relation and its object: "on top of the box", "in front of the plate"
_RELATION_FILLERS = frozenset(
    {"the", "a", "an", "of", "top", "front", "inside", "middle", "side", "edge", "over",
     "right", "left", "my", "your", "centre", "center"}
)


#: fillers that make "in", "on" or "to" mean beside ("in front of", "to the left of")
_BESIDE_FILLERS = frozenset({"front", "side", "left", "right"})


def _relation(words: Sequence[str], start: int) -> str | None:
    """The relation word before a mention ("into the bowl", "next to the plate", "on top of
    the box"); ``"from"`` for a source ("from the bottle", "out of the cup")."""
    i = start - 1
    beside = False  # "in front of", "to the left of", "on the side of": next to it
    middle = False  # "in the middle of the plate": on it, whatever it is
    while i >= 0 and start - i <= 5 and words[i] in _RELATION_FILLERS:
        if words[i] == "of" and i - 1 >= 0 and words[i - 1] in ("out", "off"):
            return "from"
        if words[i] == "over" and i - 1 >= 0 and words[i - 1] not in DESTINATION_WORDS:
            return "on"  # "tip the cup over the bowl"
        # "to the left *of*": a side of the object; "on the right plate" names the plate
        beside = beside or (words[i] in _BESIDE_FILLERS and words[i + 1] == "of")
        middle = middle or words[i] in ("middle", "centre", "center")
        i -= 1
    if i < 0:
        return None
    w = words[i]
    if beside and w in ("in", "on", "to"):
        return "next to"
    if middle and w == "in":
        return "on"
    if w in LANDMARK_WORDS or (w == "by" and i >= 1 and words[i - 1] in ("covered", "hidden")):
        return UNDER
    if w in ("from", "off"):
        return "from"
    if w in DESTINATION_WORDS:
        if w == "to" and i - 1 >= 0 and words[i - 1] == "next":
            return "next to"
        return DESTINATION_WORDS[w]
    return None


@dataclass
class SlotFill:
    """Parameters found for one primitive, and what is still unclear (with the question)."""

    params: dict[str, Any] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    question: str | None = None
    named: dict[str, Mention] = field(default_factory=dict)  # slot -> the mention that filled it

    @property
    def complete(self) -> bool:
        return not self.missing


def object_slots(spec: PrimitiveSpec) -> list[str]:
    return [p.name for p in spec.params if p.type is str]


class SlotFiller:
    """Fills a primitive's object parameters from mentions, the scene and the gaze history."""

    def __init__(self, scene: SceneGraph, lexicon: Lexicon, intent: IntentSnapshot) -> None:
        self.scene, self.lexicon, self.intent = scene, lexicon, intent
        self._landmarks: dict[int, Mention] = {}  # head mention's index -> its landmark

    def name_of(self, obj_id: str, among: Sequence[str] = ()) -> str:
        """How the robot names an object to the user: its label; with look-alikes in the
        scene its colour, and where colour does not tell them apart (``among``: the ones
        it must be told from, default every object of its label) where it stands."""
        label = self.lexicon.label_of.get(obj_id, obj_id)
        same = [o for o in self.lexicon.by_label.get(label, ()) if o != obj_id]
        colour = self._colour(obj_id)
        if not same:
            return f"the {label}"
        named = f"the {colour} {label}" if colour else f"the {label}"
        rivals = [o for o in (among or same) if o != obj_id]
        if colour and not any(self._colour(o) == colour for o in rivals):
            return named
        where = self._where(obj_id, rivals)
        return f"{named} {where}" if where else named

    def _where(self, obj_id: str, rivals: Sequence[str]) -> str | None:
        """"nearest me" / "furthest from me" / "on my left" / "on my right" / "in the
        middle", from the robot's side of the table, against the rivals' positions."""
        pos = self.lexicon.pos_xy_m
        if obj_id not in pos or not rivals or any(r not in pos for r in rivals):
            return None
        xy = np.array([pos[obj_id], *(pos[r] for r in rivals)])
        spread = np.ptp(xy, axis=0)
        axis = 0 if spread[0] >= spread[1] else 1
        if spread[axis] < 0.02:
            return None  # stacked or touching: position says nothing
        v = xy[:, axis]
        if v[0] <= v[1:].min():
            return "nearest me" if axis == 0 else "on my right"
        if v[0] >= v[1:].max():
            return "furthest from me" if axis == 0 else "on my left"
        return "in the middle"

    def _colour(self, obj_id: str) -> str | None:
        for colour, ids in self.lexicon.by_colour.items():
            if obj_id in ids:
                return colour
        return None

    def fill(
        self,
        spec: PrimitiveSpec,
        mentions: Sequence[Mention],
        toks: Sequence[Token],
        first_t_s: float | None,
        given: Mapping[str, Any] | None = None,
        check_glance: bool = True,
    ) -> SlotFill:
        """``check_glance``: ask when the first slot's name disagrees with the glance (off
        for an answer to a question, which names what the robot asked about)."""
        slots = object_slots(spec)
        out = SlotFill(params=dict(given or {}))
        self._landmarks = landmarks_of(mentions)
        usable = [m for m in mentions if m.relation != "from" and not m.is_landmark]
        sources = [m for m in usable if not m.is_destination]
        dests = [m for m in usable if m.is_destination]
        assignment: dict[str, Mention] = {}
        free = [s for s in slots if s not in out.params]
        froms = [m for m in mentions if m.relation == "from"]
        if len(slots) >= 2 and froms and slots[0] in free:
            # "fill the cup from the bottle": the source is acted on, the other is the goal
            assignment[slots[0]] = froms[0]
            free.remove(slots[0])
            if not dests and sources:
                dests, sources = sources[:1], sources[1:]
        if len(slots) >= 2:
            last = slots[-1]
            if dests and last in free:
                assignment[last] = dests[0]
                free.remove(last)
                sources += dests[1:]
            for slot in list(free):
                if sources:
                    assignment[slot] = sources.pop(0)
                    free.remove(slot)
        elif slots and free and (sources or dests):
            assignment[slots[0]] = (sources or dests)[0]
        # resolve named mentions first, so a pointing word never takes an object named
        # elsewhere in the same sentence
        order = sorted(
            assignment, key=lambda s: (assignment[s].deictic is not None, assignment[s].index)
        )
        for slot in order:
            obj, question = self._resolve(
                assignment[slot], set(out.params.values()), assignment,
                check_glance=check_glance and bool(slots) and slot == slots[0],
            )
            if obj is None:
                out.missing.append(slot)
                out.question = out.question or question
            else:
                out.params[slot] = obj
                out.named[slot] = assignment[slot]
        if slots and slots[0] not in out.params and slots[0] not in out.missing:
            gazed = self._glanced(first_t_s, exclude=set(out.params.values()))
            if gazed is not None:
                out.params[slots[0]] = gazed  # "pour into the bowl": x is the glanced one
        for slot in slots:
            if slot not in out.params and slot not in out.missing:
                out.missing.append(slot)
        out.missing = [s for s in slots if s in out.missing]  # parameter order
        placed = {i for m in mentions if m.where for i in range(m.index, m.index + len(m.words))}
        # "row 2" says which object, not how far
        out.params.update(quantities(spec, [t.text for i, t in enumerate(toks) if i not in placed]))
        required = {p.name for p in spec.params if p.required}
        out.missing = [s for s in out.missing if s in required]
        if out.missing and out.question is None:
            out.question = self.ask_for(spec, out.missing[0], out.params)
        # parameter order: the tree offers candidates for the first one (OfferCandidate)
        order = [p.name for p in spec.params]
        out.params = {k: out.params[k] for k in sorted(out.params, key=_rank_in(order))}
        return out

    def _glanced(self, t_s: float | None, exclude: set[Any]) -> str | None:
        """The best-ranked glanced object at ``t_s`` but ``exclude`` and what rides in or on
        the held object (the beads in a cup in the hand are looked at with the cup, but
        are never where it goes)."""
        snap = self.intent.at(t_s)
        riding = self._riding()
        return next((k for k in snap.ranked
                     if k not in exclude and k not in riding and self.scene.has(k)), None)

    def _riding(self) -> set[str]:
        held = self.scene.held()
        out: set[str] = set()
        todo = [held] if held is not None and self.scene.has(held) else []
        while todo:
            node = todo.pop()
            for child in (*self.scene.on_top_of(node), *self.scene.contents(node)):
                if child not in out:
                    out.add(child)
                    todo.append(child)
        return out

    def _resolve(
        self,
        m: Mention,
        taken: set[Any],
        assignment: Mapping[str, Mention],
        check_glance: bool = True,
    ) -> tuple[str | None, str | None]:
        """The object a mention means, or the question to ask. ``check_glance``: a name
        that disagrees with the glance at its word time is asked about (only for the slot
        gaze selects; a destination is often named while the eyes are still on the object)."""
        if m.unknown is not None:
            return None, f"I don't see a {m.unknown} here. Which object do you mean?"
        if m.deictic is not None and m.label is None and m.colour is None:
            held = self.scene.held()
            if m.deictic in TOPIC_PRONOUNS and held is not None and held not in taken:
                return held, None  # "put it there" with a cup in the hand: "it" is the cup
            obj = self._glanced(m.t_s, exclude=taken)
            if obj is None:
                where = "where" if m.deictic in PLACE_DEICTICS else "which object"
                return None, f"Sorry, I did not see {where} you meant. Please look at it."
            return obj, None
        ids = self._candidates(m)
        said = " ".join(w for w in (m.colour, m.label) if w)
        if not ids:
            return None, f"I don't see a {said or 'thing like that'} here. Which one do you mean?"
        ids = [i for i in ids if i not in taken] or ids
        landmark = self._landmarks.get(m.index)
        marks: set[str] = set()
        if landmark is not None:
            marks = set(self._candidates(landmark))
            # "the block under the lid": the block the lid (or what lies on it) covers
            ids = [i for i in ids if marks & set(self.scene.above(i))] or ids
        ids = narrow(ids, m.where, self.lexicon.pos_xy_m)  # "the block in the third row"
        snap = self.intent.at(m.t_s)
        glanced = [k for k in snap.ranked if k in ids]
        if len(ids) == 1:
            obj = ids[0]
        elif glanced:
            obj = glanced[0]
        else:
            options = " or ".join(self.name_of(i, ids) for i in ids[:3])
            return None, f"Which {m.label or 'one'} do you mean, {options}?"
        best = snap.best
        named_elsewhere = marks | {
            i for other in assignment.values() if other is not m for i in self._candidates(other)
        }
        if (
            check_glance
            and best is not None
            and best != obj
            and best not in ids
            and best not in named_elsewhere
            and best not in taken
            and m.deictic is None
            and self.lexicon.label_of.get(best) != m.label
            and snap.confidence.get(best, 0.0) > 0.0
            and not self._stacked(best, obj)
        ):
            return None, (
                f"You said {self.name_of(obj)}, but you are looking at {self.name_of(best)}. "
                "Which one do you mean?"
            )
        return obj, None

    def _stacked(self, a: str, b: str) -> bool:
        """One rests on or in the other: looking at the box on the cup is looking at the cup."""
        if not (self.scene.has(a) and self.scene.has(b)):
            return False
        return any(
            x in self.scene.above(y) or x in self.scene.contents(y) for x, y in ((a, b), (b, a))
        )

    def _candidates(self, m: Mention) -> list[str]:
        if m.label is not None:
            ids = list(self.lexicon.by_label.get(m.label, ()))
            if m.colour is not None:
                ids = [i for i in ids if i in self.lexicon.by_colour.get(m.colour, ())]
            return [i for i in ids if self.scene.has(i)]
        if m.colour is not None:
            return [i for i in self.lexicon.by_colour.get(m.colour, ()) if self.scene.has(i)]
        return []

    def ask_for(self, spec: PrimitiveSpec, slot: str, params: Mapping[str, Any]) -> str:
        slots = object_slots(spec)
        first = params.get(slots[0]) if slots else None
        thing = self.name_of(first) if isinstance(first, str) and self.scene.has(first) else "it"
        if slots and slot == slots[0]:
            return "Which object do you mean? Please look at it."
        if spec.name == "pour":
            return f"Pour {thing} into which container?"
        if slot in slots:
            return f"Where should I {spec.name} {thing}?"
        return f"How far or how much should I {spec.name} {thing}?"


def _rank_in(order: Sequence[str]) -> Any:
    return lambda name: order.index(name) if name in order else len(order)


def quantities(spec: PrimitiveSpec, words: Sequence[str]) -> dict[str, float]:
    """Distances ("10 cm"), angles ("90 degrees") and directions ("left") for float ports."""
    out: dict[str, float] = {}
    numbers = [(i, float(w)) for i, w in enumerate(words) if re.fullmatch(r"\d+(\.\d+)?", w)]
    for p in spec.params:
        if p.type is not float:
            continue
        name = p.name.lower()
        if "direction" in name:
            for w in words:
                if w in _DIRECTIONS_RAD:
                    out[p.name] = _DIRECTIONS_RAD[w]
                    break
        elif "angle" in name or "yaw" in name:
            for i, value in numbers:
                unit = words[i + 1] if i + 1 < len(words) else "degrees"
                out[p.name] = value if unit.startswith("rad") else math.radians(value)
                break
        elif "distance" in name or name.endswith("_m"):
            for i, value in numbers:
                unit = words[i + 1] if i + 1 < len(words) else "cm"
                scale = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
                         "mm": 0.001}.get(unit, 0.01)
                out[p.name] = value * scale
                break
    return out
