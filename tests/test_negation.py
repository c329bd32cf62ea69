"""Negation and cancel (issue 23, part 2): a negated command is never parsed as that
command; "never mind", "not that one", "wrong object", "no, the other one" are a no or a
cancel as the dialogue state reads them."""

from __future__ import annotations

import pytest

import glance_say_bt.primitives  # noqa: F401  (registers the built-ins)
from glance_say_bt.dialogue.answers import classify_answer, classify_reply
from glance_say_bt.dialogue.embedding import EmbeddingCommandMatcher
from glance_say_bt.dialogue.history import IntentSnapshot
from glance_say_bt.dialogue.matcher import KeywordCommandMatcher
from glance_say_bt.dialogue.parse import parse_utterance
from glance_say_bt.primitives import builtin_registry
from glance_say_bt.testing import MockScene


@pytest.fixture(scope="module")
def matcher() -> EmbeddingCommandMatcher:
    return EmbeddingCommandMatcher(builtin_registry())


@pytest.fixture
def scene():
    return MockScene.standard()


@pytest.mark.parametrize(
    ("text", "negated"),
    [
        ("don't pour the cup into the bowl", "pour"),
        ("do not pick up the mug", "pick"),
        ("please don't swap the cup and the mug", "swap"),
        ("never put the can on the plate", None),  # "put" starts put and move
        ("I don't want you to rotate the box", "rotate"),
        ("no, don't push the block", "push"),
    ],
)
def test_a_negated_command_is_refused_not_done(matcher, scene, text, negated) -> None:
    m = matcher.match(text, scene, IntentSnapshot())
    assert m.kind == "no" and m.primitive is None and m.negated == negated
    assert m.question is not None and m.question.startswith("OK, I won't")
    record = parse_utterance(matcher, text, scene).to_json()
    assert record["kind"] == "no" and record["primitive"] is None


def test_the_keyword_matcher_refuses_a_negated_command(scene) -> None:
    m = KeywordCommandMatcher(builtin_registry()).match(
        "don't pour the cup into the bowl", scene, IntentSnapshot())
    assert (m.kind, m.negated) == ("no", "pour")


@pytest.mark.parametrize(
    ("text", "primitive", "params"),
    [
        ("don't pour it, put it in the bowl", "put", {"x": "cup", "y": "bowl"}),
        ("don't lift it, just hold it", "grasp", {"x": "cup"}),
        ("pick up the mug, not the box", "pick", {"x": "mug"}),
        ("pour the mug into the bowl, not the plate", "pour", {"x": "mug", "y": "bowl"}),
        ("don't forget to pour the cup into the bowl", "pour", {"x": "cup", "y": "bowl"}),
        ("why don't you pour the cup into the bowl", "pour", {"x": "cup", "y": "bowl"}),
    ],
)
def test_what_is_still_asked_for_is_done(matcher, scene, text, primitive, params) -> None:
    glance = ("cup",) if "it" in text.split() else ()
    m = matcher.match(text, scene, IntentSnapshot(glance, dict.fromkeys(glance, 0.9)))
    assert (m.kind, m.primitive, dict(m.params)) == ("command", primitive, params), m.question


@pytest.mark.parametrize("text", ["never mind", "forget it", "cancel that", "oh, never mind",
                                  "nothing, thanks", "I changed my mind"])
def test_a_cancel_is_a_no_that_calls_the_request_off(matcher, scene, text) -> None:
    m = matcher.match(text, scene, IntentSnapshot())
    assert m.kind == "no" and m.cancel
    assert classify_answer(text) == "no" and classify_reply(text) == "cancel"
    assert parse_utterance(matcher, text, scene).to_json().get("cancel") is True


@pytest.mark.parametrize("text", ["not that one", "wrong object", "no, the other one",
                                  "that's the wrong one", "no, not those", "incorrect",
                                  "that's not what I meant", "not the cup, the mug"])
def test_a_no_that_names_what_is_wrong_is_a_no(matcher, scene, text) -> None:
    m = matcher.match(text, scene, IntentSnapshot())
    assert m.kind == "no" and not m.cancel
    assert classify_answer(text) == "no" and classify_reply(text) == "no"


@pytest.mark.parametrize(("text", "answer"), [
    ("no problem", "yes"), ("why not", "yes"), ("of course", "yes"), ("of course not", "no"),
    ("don't", "no"), ("yes please", "yes"), ("don't do that", "no"),
])
def test_yes_idioms_with_a_no_word_in_them(text, answer) -> None:
    assert classify_answer(text) == answer


def test_a_cancel_answers_a_question_by_calling_it_off(matcher, scene) -> None:
    asked = matcher.match("put or pour the cup", scene, IntentSnapshot())
    assert asked.kind == "ambiguous"
    answer = matcher.clarify(asked, "never mind", scene, IntentSnapshot())
    assert answer.kind == "no" and answer.cancel
    answer = matcher.clarify(asked, "don't do either, push it", scene,
                             IntentSnapshot(("cup",), {"cup": 0.9}))
    assert (answer.kind, answer.primitive) == ("command", "push")


def test_a_negated_name_in_an_answer_is_not_the_answer(matcher, scene) -> None:
    asked = matcher.match("swap the cup and the", scene, IntentSnapshot())
    assert asked.kind == "incomplete" and asked.missing == ("b",)
    answer = matcher.clarify(asked, "not the mug, the box", scene, IntentSnapshot())
    assert (answer.kind, dict(answer.params)) == ("command", {"a": "cup", "b": "box"})
