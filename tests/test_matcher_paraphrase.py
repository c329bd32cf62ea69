"""Paraphrase robustness (issue 23, part 1): particle verbs, "X off Y", causatives, "without
lifting", "over here", indirect and polite requests, disfluencies and self-corrections reach
the primitive a person means; "the table" is a place; the robot asks only between readings
that differ in what it would do."""

from __future__ import annotations

import pytest

import glance_say_bt.primitives  # noqa: F401  (registers the built-ins)
from glance_say_bt.dialogue.embedding import EmbeddingCommandMatcher
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.matcher import KeywordCommandMatcher
from glance_say_bt.dialogue.normalise import drop_fillers, normalise
from glance_say_bt.dialogue.roles import Token, timed_tokens
from glance_say_bt.primitives import builtin_registry
from glance_say_bt.testing import MockScene


@pytest.fixture(scope="module")
def matcher() -> EmbeddingCommandMatcher:
    return EmbeddingCommandMatcher(builtin_registry())


@pytest.fixture(scope="module")
def keyword() -> KeywordCommandMatcher:
    return KeywordCommandMatcher(builtin_registry())


@pytest.fixture
def scene():
    return MockScene.standard()


def _look(*ranked: str) -> IntentSnapshot:
    return IntentSnapshot(tuple(ranked), {o: 0.9 - 0.1 * i for i, o in enumerate(ranked)})


PARAPHRASES = [
    # particle verbs and "X off Y": the table is where the can is, not what is acted on
    ("take the can off the table", (), "pick", {"x": "can"}),
    ("lift the mug off the plate", (), "pick", {"x": "mug"}),
    ("take the block out of the bowl", (), "pick", {"x": "block"}),
    ("get the cup out of the bowl", (), "pick", {"x": "cup"}),
    ("pick that one up", ("box",), "pick", {"x": "box"}),
    ("raise the box", (), "pick", {"x": "box"}),
    ("drop it into the bowl", ("cup",), "put", {"x": "cup", "y": "bowl"}),
    ("set the can down on the plate", (), "put", {"x": "can", "y": "plate"}),
    ("decant the mug into the bowl", (), "pour", {"x": "mug", "y": "bowl"}),
    # causatives and "change places"
    ("make the mug and the cup change places", (), "swap", {"a": "mug", "b": "cup"}),
    ("have the box and the can trade places", (), "swap", {"a": "box", "b": "can"}),
    ("hold the bottle without lifting it", (), "grasp", {"x": "bottle"}),
    ("grab hold of the can", (), "grasp", {"x": "can"}),
    ("close your hand around the can", (), "grasp", {"x": "can"}),
    ("swap over the mug and the box", (), "swap", {"a": "mug", "b": "box"}),
    ("bring the cup over here", ("cup", "plate"), "move", {"x": "cup", "place": "plate"}),
    ("take the mug to the plate", (), "move", {"x": "mug", "place": "plate"}),
    ("put the cup in front of the plate", (), "move", {"x": "cup", "place": "plate"}),
    # indirect and polite requests
    ("could you pour the cup into the bowl", (), "pour", {"x": "cup", "y": "bowl"}),
    ("I'd like you to pour the cup into the bowl", (), "pour", {"x": "cup", "y": "bowl"}),
    ("can you please pour the cup into the bowl, thanks", (), "pour",
     {"x": "cup", "y": "bowl"}),
    ("would you mind pouring the cup into the bowl", (), "pour", {"x": "cup", "y": "bowl"}),
    ("I'd like the mug", (), "pick", {"x": "mug"}),
    ("the mug, please", (), "pick", {"x": "mug"}),
    ("can I have the box", (), "pick", {"x": "box"}),
    ("give me the can", (), "pick", {"x": "can"}),
    ("hand over the cup", (), "pick", {"x": "cup"}),
    ("I'd like the mug moved next to the plate", (), "move", {"x": "mug", "place": "plate"}),
    # disfluencies and self-corrections
    ("uh, pour the, the cup into the bowl", (), "pour", {"x": "cup", "y": "bowl"}),
    ("um pick up the uh mug", (), "pick", {"x": "mug"}),
    ("put the cup, I mean the mug, on the plate", (), "put", {"x": "mug", "y": "plate"}),
    ("pour, sorry, put the cup on the plate", (), "put", {"x": "cup", "y": "plate"}),
]


@pytest.mark.parametrize(("text", "ranked", "primitive", "params"), PARAPHRASES)
def test_paraphrases_reach_the_meant_primitive(matcher, scene, text, ranked, primitive,
                                               params) -> None:
    m = matcher.match(text, scene, _look(*ranked))
    assert (m.kind, m.primitive, dict(m.params)) == ("command", primitive, params), m.question


@pytest.mark.parametrize(
    ("text", "primitive", "params"),
    [
        ("take the can off the table", "pick", {"x": "can"}),
        ("hold the bottle without lifting it", "grasp", {"x": "bottle"}),
        ("could you please decant the mug into the bowl", "pour", {"x": "mug", "y": "bowl"}),
        ("make the mug and the cup change places", "swap", {"a": "mug", "b": "cup"}),
    ],
)
def test_the_keyword_matcher_reads_the_same_frames(keyword, scene, text, primitive,
                                                   params) -> None:
    m = keyword.match(text, scene, IntentSnapshot())
    assert (m.kind, m.primitive, dict(m.params)) == ("command", primitive, params)


def test_readings_that_do_the_same_are_not_asked_about(matcher, scene) -> None:
    # on top of the box: a move would set the can beside it, so only put does what was said
    m = matcher.match("place it on top of the box", scene, _look("can"))
    assert (m.kind, m.primitive, dict(m.params)) == ("command", "put", {"x": "can", "y": "box"})
    # the plate holds nothing, so "onto the plate" is no pour
    m = matcher.match("the cup onto the plate", scene, IntentSnapshot())
    assert (m.kind, m.primitive) == ("command", "put")


@pytest.mark.parametrize(
    "text",
    ["put or pour the cup into the bowl", "move the cup or pour it into the bowl",
     "pick up or push the can"],
)
def test_alternatives_said_outright_are_still_asked(matcher, scene, text) -> None:
    m = matcher.match(text, scene, IntentSnapshot())
    assert m.kind == "ambiguous" and len(m.candidates) >= 2


def test_an_idiom_that_names_no_action_is_asked_about(matcher, scene) -> None:
    m = matcher.match("get rid of the lid", scene, IntentSnapshot())
    assert m.kind in ("ambiguous", "unknown") and m.question
    m = matcher.match("take care of the box", scene, IntentSnapshot())
    assert m.kind == "ambiguous" and "box" in m.question
    answered = matcher.clarify(m, "yes", scene, IntentSnapshot())
    assert answered.kind == "command" and answered.params.get("x") == "box"


def test_normalise_keeps_word_times_and_reports_politeness() -> None:
    toks = [Token(w, float(i)) for i, w in enumerate(
        "could you please uh pour the the cup into the bowl thanks".split())]
    out = normalise(drop_fillers(toks), lambda w: w in ("pour", "get", "put"))
    assert [t.text for t in out.tokens] == "pour the cup into the bowl".split()
    assert out.polite
    # the second "the" is kept: its time is the later one, nearer the noun
    assert [t.t_s for t in out.tokens][:3] == [4.0, 6.0, 7.0]


def test_an_object_request_becomes_a_command() -> None:
    def verbs(w: str) -> bool:
        return w in ("get", "put", "move", "moved")

    said = normalise(timed_tokens("I'd like the cup in the bowl"), verbs)
    assert [t.text for t in said.tokens] == "put the cup in the bowl".split()
    said = normalise(timed_tokens("help me with the mug"), verbs)
    assert [t.text for t in said.tokens] == "help me with the mug".split()  # no verb: kept
