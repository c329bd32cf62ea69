"""From an utterance to a primitive with its parameters.

Speech says *what*, gaze says *which*: a command names an action and may name objects
("pour the cup into the bowl") or point at them with words only gaze can resolve ("put
*that* *there*", each word looked up at the time it was said, see
:mod:`glance_say_bt.dialogue.history`). A :class:`CommandMatcher` turns an utterance into a
:class:`CommandMatch`; when something is unclear the match carries the question to ask, and
:meth:`CommandMatcher.clarify` reads the answer into it.

Two matchers share everything but how they choose the primitive
(:class:`MatcherBase`): :class:`KeywordCommandMatcher` by verbs (no model to load; tests
and minimal installs), and :class:`glance_say_bt.dialogue.embedding.EmbeddingCommandMatcher`
by sentence-embedding similarity to each primitive's example phrasings (the paper's; the
root tree's default). Stop, yes and no are recognised first, on a fast path, by both.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Protocol, runtime_checkable

from glance_say_bt.dialogue.answers import (
    STOP_WORDS,
    answer_only,
    classify_answer,
    clean_text,
    is_cancel,
    is_stop,
    tokens,
)
from glance_say_bt.dialogue.feasibility import infeasibility
from glance_say_bt.dialogue.frames import VAGUE, VERB_LEXICON, frame_rule, read_frame, settle
from glance_say_bt.dialogue.history import IntentHistory, IntentSnapshot
from glance_say_bt.dialogue.io import Utterance
from glance_say_bt.dialogue.negation import split_negation
from glance_say_bt.dialogue.normalise import IRREGULAR, drop_fillers, normalise
from glance_say_bt.dialogue.roles import (
    DEICTIC_WORDS,
    DETERMINERS,
    Lexicon,
    Mention,
    SlotFiller,
    Token,
    find_mentions,
    object_slots,
    timed_tokens,
)
from glance_say_bt.registry import PrimitiveRegistry, PrimitiveSpec
from glance_say_bt.topology.scene_graph import SceneGraph

__all__ = [
    "DEICTIC_WORDS",
    "MAX_UTTERANCE_CHARS",
    "CommandMatch",
    "CommandMatcher",
    "IntentHistory",
    "IntentSnapshot",
    "KeywordCommandMatcher",
    "MatcherBase",
    "PrimitiveChoice",
    "classify_answer",
    "is_stop",
    "tokens",
]

MAX_UTTERANCE_CHARS = 1000
"""The longest utterance matched, in characters. A spoken command is a sentence (the language
benchmark's longest is under 50 characters) and a recogniser's transcript of a long breath is
a few hundred; longer text is refused before it is split into words (a 1 MB line once took
75 s and 835 MB to match, and its words came back whole in the robot's question)."""
QUOTED_CHARS = 40
"""How much of a refused utterance a message quotes."""


def utterance_problem(text: str) -> str | None:
    """Why ``text`` is too long to match (its length, the cap and its first
    :data:`QUOTED_CHARS` characters), or ``None`` when it is not."""
    if len(text) <= MAX_UTTERANCE_CHARS:
        return None
    return (f"the utterance is {len(text):,} characters long, over the cap of "
            f"{MAX_UTTERANCE_CHARS:,} (MAX_UTTERANCE_CHARS): {text[:QUOTED_CHARS]!r}…")


def too_long_match(text: str) -> CommandMatch:
    """The match of an utterance over :data:`MAX_UTTERANCE_CHARS`, made without reading it:
    ``unknown``, quoting only its start, asking for fewer words (never an exception: the
    dialogue subtree matches what it hears inside a tick)."""
    return CommandMatch(
        "unknown", text[:QUOTED_CHARS] + "…",
        question=f"That was too long for me ({len(text):,} characters). Please say it in "
                 "a few words.",
    )


MatchKind = Literal["command", "yes", "no", "stop", "unknown", "ambiguous", "incomplete"]

_FILLER = frozenset({"the", "a", "an", "please", "can", "you", "could", "would", "robot", "now"})

# Verbs a person uses for each built-in primitive, beyond the first word of its phrases.
SYNONYMS: dict[str, tuple[str, ...]] = {
    "pick": ("pick", "take", "grab", "lift", "get"),
    "put": ("put", "place", "set", "drop", "lay"),
    "pour": ("pour", "empty", "tip"),
    "swap": ("swap", "switch", "exchange", "trade"),
    "grasp": ("grasp", "grip", "hold", "clutch"),
    "push": ("push", "shove", "slide", "nudge"),
    "move": ("move", "bring", "carry", "shift"),
    "rotate": ("rotate", "turn", "spin", "twist"),
}


@dataclass(frozen=True)
class CommandMatch:
    """The outcome of matching one utterance. ``question`` is what to ask when it is not a
    complete command."""

    kind: MatchKind
    text: str
    primitive: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    candidates: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    question: str | None = None
    score: float = 0.0
    phrase: str | None = None  # the primitive's phrase, "pour the {x} into the {y}"
    utterance: Utterance | None = field(default=None, compare=False, repr=False)
    #: kind ``no``: the primitive a negated command names ("don't pour the cup": pour)
    negated: str | None = None
    #: kind ``no``: the words call the request off ("never mind"), not only this offer
    cancel: bool = False
    #: why the command cannot be done as said (kind ``incomplete``, the slot in
    #: ``missing``): "I can't pour into the table: it is a surface …", see
    #: :func:`glance_say_bt.dialogue.feasibility.refuse_infeasible`
    refused: str | None = None
    #: the slots the user filled by name, each with the relation word it was said with
    #: ("into": ``"in"``), what :func:`~glance_say_bt.dialogue.feasibility.infeasibility`
    #: checks; a slot filled by a glance or a pointing word is not in it
    named: Mapping[str, str | None] = field(default_factory=dict, compare=False)

    @property
    def ambiguous(self) -> bool:
        """Which primitive is meant is unclear (the robot asks "put or pour?")."""
        return self.kind == "ambiguous"

    def describe(self, scene: SceneGraph | None = None) -> str:
        """The command in words, for confirmation ("pour the cup into the bowl")."""
        if self.primitive is None:
            return self.text
        if self.phrase is not None:
            fields = {k: self._name(v, scene).removeprefix("the ") if isinstance(v, str) else v
                      for k, v in self.params.items()}
            try:
                return self.phrase.format(**fields)
            except (KeyError, IndexError, ValueError):
                pass
        names = [self._name(v, scene) for v in self.params.values() if isinstance(v, str)]
        return " ".join([self.primitive, *names])

    def with_params(self, params: Mapping[str, Any]) -> CommandMatch:
        return replace(self, params=dict(params))

    @staticmethod
    def _name(value: str, scene: SceneGraph | None) -> str:
        if scene is not None and scene.has(value):
            try:
                return f"the {scene.object(value).label}"
            except KeyError:
                return f"the {scene.support(value).label}"
        return value


@runtime_checkable
class CommandMatcher(Protocol):
    """Turns what was heard into a command; asks (via the match's question) when unsure."""

    def match(
        self, utterance: Utterance | str, scene: SceneGraph, intent: IntentSnapshot
    ) -> CommandMatch: ...

    def clarify(
        self,
        previous: CommandMatch,
        utterance: Utterance | str,
        scene: SceneGraph,
        intent: IntentSnapshot,
    ) -> CommandMatch: ...


@dataclass(frozen=True)
class PrimitiveChoice:
    """Which primitive the words ask for: one (``command``), unclear between
    ``candidates`` (``ambiguous``), or none at all (``unknown``)."""

    kind: Literal["command", "ambiguous", "unknown"]
    primitive: str | None = None
    candidates: tuple[str, ...] = ()
    score: float = 0.0


@dataclass(frozen=True)
class Prepared:
    """What :meth:`MatcherBase.prepare` makes of an utterance: the words to match, or the
    match already (stop, yes, no, a cancel, a command negated as a whole); ``polite``
    when a request frame or courtesy was taken off."""

    tokens: tuple[Token, ...]
    match: CommandMatch | None = None
    polite: bool = False


def _names_one_object(
    toks: Sequence[Token], mentions: Sequence[Mention], is_verb: Any
) -> bool:
    """The words are one named object and nothing else ("the mug", "the blue bowl")."""
    if len(mentions) != 1 or any(is_verb(t.text) for t in toks):
        return False
    m = mentions[0]
    return (m.index == 0 and len(m.words) == len(toks) and m.relation is None
            and not m.support and (m.label is not None or m.colour is not None))


class MatcherBase:
    """Fast path, mentions, slot filling and clarification; subclasses choose the primitive
    in :meth:`choose` from the words (object mentions already found)."""

    def __init__(
        self,
        registry: PrimitiveRegistry,
        synonyms: Mapping[str, Sequence[str]] | None = None,
        *,
        check_feasibility: bool = True,
    ) -> None:
        self.registry = registry
        self.synonyms = dict(SYNONYMS if synonyms is None else synonyms)
        self.verb_primitives = self._verb_table()
        self._verb_words = frozenset(self.verb_primitives)
        #: let feasibility narrow an ambiguous choice ("the cup onto the plate": no pour)
        self.check_feasibility = check_feasibility

    def _verb_table(self) -> dict[str, frozenset[str]]:
        """Verb -> the primitives it can start: names, :data:`SYNONYMS` and the first word of
        each phrase ("put" starts put, and move's "put the {x} next to the {place}")."""
        verbs: dict[str, set[str]] = {}
        for spec in self.registry:
            words = set(self.synonyms.get(spec.name, ())) | {spec.name}
            for phrase in spec.phrases:
                first = next((w for w in tokens(phrase) if w not in _FILLER), None)
                if first:
                    words.add(first)
            for w in words:
                verbs.setdefault(w, set()).add(spec.name)
        return {w: frozenset(names) for w, names in verbs.items()}

    # -- the part a subclass provides ---------------------------------------------------
    def choose(
        self, words: Sequence[str], mentions: Sequence[Mention], among: Sequence[str] | None = None
    ) -> PrimitiveChoice:
        raise NotImplementedError

    def primitives_of(self, word: str) -> frozenset[str]:
        """The primitives ``word`` is a verb of, inflections folded ("pouring", "picked",
        "places", "putting")."""
        table = self.verb_primitives
        if word in table:
            return table[word]
        for stem in _stems(word):
            if stem in table:
                return table[stem]
        return frozenset()

    def verbs(self) -> frozenset[str]:
        """Words that are verbs of some primitive (never read as unknown objects)."""
        return self._verb_words

    def is_verb(self, word: str) -> bool:
        """Whether ``word`` is a form of a primitive's verb, or of one
        :data:`~glance_say_bt.dialogue.frames.VERB_LEXICON` maps onto one."""
        return self.base_verb(word) is not None

    def base_verb(self, word: str) -> str | None:
        """The verb ``word`` is a form of ("picking" → "pick", "held" → "hold", "raised"
        → "lift" through the lexicon), or ``None``."""
        table = self.verb_primitives
        for form in (word, IRREGULAR.get(word, word), *_stems(word)):
            if form in table:
                return form
            mapped = VERB_LEXICON.get(form)
            if mapped is not None and mapped in table:
                return mapped
        return None

    def _canonical(self, toks: Sequence[Token]) -> list[Token]:
        """Verbs of :data:`~glance_say_bt.dialogue.frames.VERB_LEXICON` said as the
        registry verb they mean ("decant" → "pour"), unless a primitive uses the word
        itself; never a noun after a determiner ("the position")."""
        out: list[Token] = []
        for i, t in enumerate(toks):
            base = self.base_verb(t.text)
            if (base is not None and base != t.text and t.text not in self.verb_primitives
                    and not self.primitives_of(t.text) and base not in _FILLER
                    and (i == 0 or toks[i - 1].text not in DETERMINERS)):
                t = replace(t, text=base)
            out.append(t)
        return out

    def prepare(self, utterance: Utterance | str) -> Prepared:
        """The words the matcher reads: fillers, slips and politeness gone (see
        :mod:`~glance_say_bt.dialogue.normalise`), negated parts out, paraphrase verbs
        canonical. With them, the match when the words are a whole answer already: stop,
        yes, no or a cancel, or a command negated as a whole ("don't pour the cup")."""
        text = utterance if isinstance(utterance, str) else utterance.text
        raw = timed_tokens(utterance)
        if any(t.text in STOP_WORDS for t in raw):
            return Prepared(tuple(raw), CommandMatch("stop", text, score=1.0))
        toks = drop_fillers(raw)
        words = [t.text for t in toks]
        answer = answer_only(words)
        if answer is not None:
            return Prepared(tuple(toks), CommandMatch(
                answer, text, score=1.0, cancel=answer == "no" and is_cancel(words)))
        norm = normalise(toks, self.is_verb)
        toks = list(norm.tokens)
        negation = split_negation(toks, self.is_verb)
        if negation is not None:
            if not negation.kept:
                return Prepared((), self._refusal(text, negation.refused))
            toks = list(negation.kept)
            if not any(self.is_verb(t.text) for t in toks):
                # "not the blue one, the green one", "that's not what I meant": a no; what
                # is left may still answer a question ("Which bowl?")
                return Prepared(tuple(toks), CommandMatch("no", text, score=1.0))
        return Prepared(tuple(self._canonical(toks)), None, norm.polite)

    def _refusal(self, text: str, refused: Sequence[Token]) -> CommandMatch:
        """The match of a command negated as a whole: kind ``no``, naming the primitive its
        verb is of when there is one, and saying what the robot won't do."""
        words = [t.text for t in refused]
        names = sorted({n for w in words[:1] for n in self.primitives_of(self.base_verb(w) or w)})
        if not words:
            return CommandMatch("no", text, score=1.0)
        said = " ".join(words)
        said = said if len(said) <= QUOTED_CHARS else said[:QUOTED_CHARS - 1] + "…"
        return CommandMatch(
            "no", text, score=1.0, negated=names[0] if len(names) == 1 else None,
            question=f"OK, I won't {said}. What should I do instead?",
        )

    # -- matching -------------------------------------------------------------------------
    def match(
        self, utterance: Utterance | str, scene: SceneGraph, intent: IntentSnapshot
    ) -> CommandMatch:
        text = utterance if isinstance(utterance, str) else utterance.text
        if len(text) > MAX_UTTERANCE_CHARS:
            return too_long_match(text)
        heard = utterance if isinstance(utterance, Utterance) else None
        if not timed_tokens(utterance):
            return CommandMatch("unknown", text, question=_no_words(text))
        prepared = self.prepare(utterance)
        if prepared.match is not None:
            return prepared.match
        toks = list(prepared.tokens)
        lexicon = Lexicon.of(scene)
        mentions = find_mentions(toks, lexicon, self.verbs())
        if prepared.polite and _names_one_object(toks, mentions, self.is_verb):
            # "the mug, please": a request for the mug, as "get the mug" is
            toks = [Token("get", toks[0].t_s), *toks]
            mentions = find_mentions(toks, lexicon, self.verbs())
        words = [t.text for t in toks]
        filler = SlotFiller(scene, lexicon, intent)
        choice = self._choose_by_frame(words, mentions, filler, toks) if words \
            else PrimitiveChoice("unknown")
        if choice.kind == "unknown":
            target = self._gazed_name(filler, intent)
            return CommandMatch(
                "unknown", text, score=choice.score, utterance=heard,
                question=f"What should I do with {target}?" if target else "What should I do?",
            )
        if choice.kind == "ambiguous":
            return self._ambiguous(text, heard, choice, filler, mentions, toks)
        return self._fill(self.registry.get(choice.primitive), text, heard, toks, mentions,
                          filler, choice.score)

    def _choose_by_frame(
        self,
        words: Sequence[str],
        mentions: Sequence[Mention],
        filler: SlotFiller,
        toks: Sequence[Token],
    ) -> PrimitiveChoice:
        """The verb frame's rule when it leaves no doubt (:func:`~glance_say_bt.dialogue.
        frames.frame_rule`), else :meth:`choose`; an ambiguous choice narrowed to the
        readings that differ in what the robot would do and that it can do at all."""
        frame = read_frame(words, mentions, self.base_verb)
        said = {b for w in words if (b := self.base_verb(w)) is not None}
        alternatives = "or" in words and len(said) > 1  # "put or pour the cup": never settled
        rule = None if alternatives else \
            frame_rule(words, frame, {spec.name for spec in self.registry})
        if rule is not None and rule != VAGUE:
            return PrimitiveChoice("command", rule, score=1.0)
        choice = self.choose(words, mentions)
        if rule == VAGUE:  # "take care of the box": ask, whatever the nearest phrase
            candidates = (choice.primitive,) if choice.kind == "command" else choice.candidates
            return PrimitiveChoice("ambiguous", candidates=tuple(c for c in candidates if c),
                                   score=choice.score)
        if choice.kind != "ambiguous" or not choice.candidates or alternatives:
            return choice
        left = self._feasible(choice.candidates, mentions, filler, toks)
        left = settle(left, frame, lambda m: m.support)
        if len(left) == 1:
            return PrimitiveChoice("command", left[0], score=choice.score)
        return replace(choice, candidates=tuple(left))

    def _feasible(
        self,
        candidates: Sequence[str],
        mentions: Sequence[Mention],
        filler: SlotFiller,
        toks: Sequence[Token],
    ) -> list[str]:
        """The candidates without those whose named destination cannot receive anything
        ("the cup onto the plate": not a pour, the plate holds nothing). Only a container
        refusal narrows the choice: that readings differ in which object they act on
        ("move or swap?") says nothing about what the words meant, so those are asked."""
        if not self.check_feasibility:
            return list(candidates)
        ok = []
        for c in candidates:
            refusal = None
            if c in self.registry:
                spec = self.registry.get(c)
                fill = filler.fill(spec, mentions, toks, None, check_glance=False)
                refusal = self._refusal_of(spec, fill, filler.scene)
            if refusal is None or refusal.predicate != "container":
                ok.append(c)
        return ok or list(candidates)

    @staticmethod
    def _refusal_of(spec: PrimitiveSpec, fill: Any, scene: SceneGraph) -> Any:
        named = _named_relations(fill.named)
        return infeasibility(spec, fill.params, scene, named, slots=named)

    def _ambiguous(
        self,
        text: str,
        heard: Utterance | None,
        choice: PrimitiveChoice,
        filler: SlotFiller,
        mentions: Sequence[Mention],
        toks: Sequence[Token],
    ) -> CommandMatch:
        if not choice.candidates:  # "get rid of the lid": no reading to offer
            named = next((m for m in mentions if m.label and not m.support), None)
            ids = filler.lexicon.by_label.get(named.label, ()) if named and named.label else ()
            thing = filler.name_of(ids[0]) if len(ids) == 1 else \
                (f"the {named.label}" if named else "it")
            return CommandMatch("ambiguous", text, score=choice.score, utterance=heard,
                                question=f"What should I do with {thing}?")
        options = " or ".join(choice.candidates)
        spec = self.registry.get(choice.candidates[0])
        fill = filler.fill(spec, mentions, toks, toks[0].t_s if toks else None)
        slots = object_slots(spec)
        first = fill.params.get(slots[0]) if slots else None
        thing = filler.name_of(first) if isinstance(first, str) else "it"
        return CommandMatch(
            "ambiguous", text, candidates=choice.candidates, score=choice.score,
            question=f"Do you want me to {options} {thing}?", utterance=heard,
        )

    def _fill(
        self,
        spec: PrimitiveSpec,
        text: str,
        heard: Utterance | None,
        toks: Sequence[Token],
        mentions: Sequence[Mention],
        filler: SlotFiller,
        score: float,
        given: Mapping[str, Any] | None = None,
        answered: Mapping[str, Mention] | None = None,
    ) -> CommandMatch:
        """``answered``: the mentions an answer filled ``given`` slots with (recorded as
        named, so feasibility checks them like the command's own: "Pour it into which
        container?" "The plate.")."""
        fill = filler.fill(spec, mentions, toks, toks[0].t_s if toks else None, given)
        if answered:
            fill.named.update({k: m for k, m in answered.items() if k in fill.params})
        twice = spec.repeated_object(fill.params, filler.scene.has) if not fill.missing \
            else None
        if twice is not None:
            # "swap the mug and the mug": a misheard word or a glance filled a slot with an
            # object already in the command; ask for the other one rather than offer it
            params = {k: v for k, v in fill.params.items() if k != twice}
            return CommandMatch(
                "incomplete", text, primitive=spec.name, params=params, missing=(twice,),
                question=f"You said {filler.name_of(fill.params[twice])} twice. Which other "
                         "object do you mean?", score=score, utterance=heard,
            )
        named = _named_relations(fill.named)
        if fill.missing:
            return CommandMatch(
                "incomplete", text, primitive=spec.name, params=fill.params,
                missing=tuple(fill.missing), question=fill.question, score=score,
                utterance=heard, named=named,
            )
        return CommandMatch("command", text, primitive=spec.name, params=fill.params,
                            score=score, phrase=_phrase(spec, fill.params), utterance=heard,
                            named=named)

    @staticmethod
    def _gazed_name(filler: SlotFiller, intent: IntentSnapshot) -> str | None:
        best = intent.best
        return filler.name_of(best) if best is not None and filler.scene.has(best) else None

    # -- clarification ----------------------------------------------------------------------
    def clarify(
        self,
        previous: CommandMatch,
        utterance: Utterance | str,
        scene: SceneGraph,
        intent: IntentSnapshot,
    ) -> CommandMatch:
        """Reads the answer to ``previous.question`` into it: a primitive's name for
        "put or pour?", an object for "into which container?". A complete new command
        replaces the old one; an answer that fills nothing is matched on its own."""
        answer = self.match(utterance, scene, intent)
        text = utterance if isinstance(utterance, str) else utterance.text
        if len(text) > MAX_UTTERANCE_CHARS:
            return answer
        toks = list(self.prepare(utterance).tokens)
        words = [t.text for t in toks]
        new_command = answer.kind == "command" and any(w in self.verbs() for w in words)
        called_off = answer.kind == "no" and (answer.cancel or answer.negated is not None)
        if new_command or called_off or answer.kind == "stop" \
                or previous.kind not in ("ambiguous", "incomplete"):
            return answer  # "never mind" calls the question off with the request
        lexicon = Lexicon.of(scene)
        filler = SlotFiller(scene, lexicon, intent)
        old = previous.utterance or previous.text
        old_toks = list(self.prepare(old).tokens)
        old_mentions = find_mentions(old_toks, lexicon, self.verbs())
        if previous.kind == "ambiguous" and answer.kind == "yes" \
                and len(previous.candidates) == 1:
            # "Do you want me to pick the box?" "Yes."
            return self._fill(self.registry.get(previous.candidates[0]), previous.text,
                              previous.utterance, old_toks, old_mentions, filler, previous.score)
        if previous.kind == "ambiguous":
            choice = self.choose(words, find_mentions(toks, lexicon, self.verbs()),
                                 among=previous.candidates)
            if choice.kind != "command" or choice.primitive not in previous.candidates:
                return replace(previous, question=previous.question)
            return self._fill(self.registry.get(choice.primitive), previous.text,
                              previous.utterance, old_toks, old_mentions, filler, choice.score)
        if previous.primitive is None:
            return answer
        spec = self.registry.get(previous.primitive)
        said = [m for m in find_mentions(toks, lexicon, self.verbs())
                if m.relation != "from" and not m.is_landmark]
        # the answer names the missing slot whatever preposition it uses
        new_mentions = [replace(m, relation=None) for m in said]
        if not new_mentions:
            return replace(previous, question=previous.question)
        given = {k: v for k, v in previous.params.items() if k not in previous.missing}
        slot = previous.missing[0]
        fill = filler.fill(_only(spec, slot), new_mentions[:1], toks,
                           toks[0].t_s if toks else None, check_glance=False)
        if slot not in fill.params:
            return replace(previous, question=fill.question or previous.question)
        given[slot] = fill.params[slot]
        done = self._fill(spec, f"{previous.text} {answer.text}", previous.utterance,
                          old_toks, [], filler, previous.score, given=given,
                          answered={slot: said[0]})
        kept = {k: v for k, v in previous.named.items() if k in given and k != slot}
        return replace(done, named={**kept, **done.named})


def _named_relations(named: Mapping[str, Mention]) -> dict[str, str | None]:
    """Slot -> the relation word it was said with, for the slots filled by a spoken name
    ("the table", "the green bowl"), not by a pointing word or a glance."""
    return {slot: m.relation for slot, m in named.items() if m.label or m.colour}


def _no_words(text: str, shown_chars: int = QUOTED_CHARS) -> str:
    """The question for text without a word the matcher reads: silence is "heard nothing";
    other script, emoji or punctuation is named (shortened), so the user knows it arrived."""
    shown = " ".join(clean_text(text).split())
    if not shown:
        return "Sorry, I heard nothing. What should I do?"
    if len(shown) > shown_chars:
        shown = shown[:shown_chars - 1] + "…"
    return f'Sorry, I did not understand "{shown}": I only understand English words. ' \
           "What should I do?"


def _stems(word: str) -> list[str]:
    """Candidate stems of an inflected verb, most likely first."""
    out: list[str] = []
    for suffix in ("ing", "ed", "es", "s"):
        if word.endswith(suffix) and len(word) > len(suffix) + 2:
            base = word[: -len(suffix)]
            out += [base, base + "e"]
            if len(base) > 2 and base[-1] == base[-2]:
                out.append(base[:-1])  # "putting" -> "put", "swapped" -> "swap"
    return out


def _only(spec: PrimitiveSpec, slot: str) -> PrimitiveSpec:
    """``spec`` with just one object parameter, to resolve an answer into that slot."""
    return replace(spec, params=tuple(p for p in spec.params if p.name == slot))


def _phrase(spec: PrimitiveSpec, params: Mapping[str, Any]) -> str | None:
    """The first phrase whose fields are all filled (so no "{y}" is left to say)."""
    for phrase in spec.phrases:
        fields = set(re.findall(r"{(\w+)}", phrase))
        if fields <= set(params):
            return phrase
    return None


class KeywordCommandMatcher(MatcherBase):
    """Chooses the primitive by its verbs (the registry's phrases plus :data:`SYNONYMS`):
    no model to load. Two primitives' verbs in one sentence are ambiguous."""

    def choose(
        self, words: Sequence[str], mentions: Sequence[Mention], among: Sequence[str] | None = None
    ) -> PrimitiveChoice:
        found: list[str] = []
        for w in words:
            for name in sorted(self.primitives_of(w)):
                if name not in found and (among is None or name in among):
                    found.append(name)
        exact = [name for name in found if name in words]
        if len(exact) == 1:
            found = exact  # a primitive's own name wins over synonyms ("pick up" vs "get")
        if not found:
            return PrimitiveChoice("unknown")
        if len(found) > 1:
            return PrimitiveChoice("ambiguous", candidates=tuple(found), score=0.5)
        return PrimitiveChoice("command", found[0], score=1.0)
