"""The words every language module shares: the tokeniser, and stop, yes and no.

Stop, yes and no are recognised on a fast path before any command matching (by both
matchers, by the scripted dialogue's simulated reactions and by the stop branch), so they
live at the bottom of the dialogue package, below the matchers that use them.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Literal


def clean_text(text: str) -> str:
    """``text`` as valid Unicode: each lone surrogate replaced by U+FFFD (a split pair
    joined). Python hands undecodable argv and stdin bytes over as lone surrogates
    (``surrogateescape``), and they cannot be written as UTF-8 or in valid JSON."""
    if not any("\ud800" <= ch <= "\udfff" for ch in text):
        return text
    return text.encode("utf-16-le", "surrogatepass").decode("utf-16-le", "replace")


def tokens(text: str) -> list[str]:
    """Lower-case words and numbers; apostrophes dropped ("don't" → "dont")."""
    return re.findall(r"[a-z]+|\d+(?:\.\d+)?", text.lower().replace("'", "").replace("’", ""))


STOP_WORDS = frozenset({"stop", "halt", "freeze", "abort", "emergency"})
YES_WORDS = frozenset({"yes", "yeah", "yep", "sure", "ok", "okay", "correct", "right", "go", "do"})
NO_WORDS = frozenset({"no", "nope", "not", "wrong", "other", "cancel", "dont"})
#: words an answer to "Shall I …?" may consist of, beside the yes and no words
_ANSWER_WORDS = frozenset(
    {
        "please", "ahead", "it", "that", "this", "one", "the", "is", "thats", "thanks",
        "thank", "you", "of", "course", "absolutely", "exactly", "fine", "good", "great",
        "alright", "all", "yup", "uh", "um", "oh", "i", "mean", "want", "a", "an", "way",
        "definitely", "indeed", "perfect", "sounds", "do", "so", "sorry", "never", "mind",
        "wait", "hmm", "just", "now", "for", "sure", "totally", "nah", "negative",
        "affirmative", "with", "go", "on", "not", "quite", "at", "no", "thing",
        # a no that names what is wrong ("wrong object", "not those"), and a cancel
        "object", "item", "ones", "those", "these", "them", "forget", "about", "scratch",
        "nothing", "leave", "alone", "bother", "changed", "my", "anything", "incorrect",
        "mistake", "neither", "none", "nevermind", "either", "actually", "yet", "really",
        "rather", "dont", "need", "problem", "worries", "why", "have", "got", "er", "erm",
        "uhm", "hey", "robot", "then", "instead", "entirely", "whole", "request",
    }
)
_NO_EXTRA = frozenset({"nah", "negative", "never", "incorrect", "mistake", "neither",
                       "none", "nevermind", "forget", "scratch", "nothing"})
_YES_EXTRA = frozenset(
    {"yup", "affirmative", "absolutely", "definitely", "perfect", "exactly", "good", "fine",
     "great", "alright", "sounds"}
)
#: answers that call the whole request off (not only this offer): word sequences, any
#: other words of the answer being answer words ("oh, never mind", "cancel that please")
CANCEL_PHRASES: tuple[tuple[str, ...], ...] = (
    ("never", "mind"), ("nevermind",), ("cancel",), ("forget", "it"), ("forget", "that"),
    ("forget", "about"), ("scratch", "that"), ("leave", "it"), ("nothing",),
    ("dont", "bother"), ("changed", "my", "mind"), ("dont", "do", "anything"),
    ("do", "nothing"), ("no", "need"),
)
#: a "no" word inside a yes ("no problem", "why not", "I don't mind")
_YES_IDIOMS: tuple[tuple[str, ...], ...] = (
    ("no", "problem"), ("not", "a", "problem"), ("no", "worries"), ("why", "not"),
    ("dont", "mind"), ("of", "course"),
)


def _has(words: Sequence[str], phrase: Sequence[str]) -> bool:
    n = len(phrase)
    return any(tuple(words[i:i + n]) == tuple(phrase) for i in range(len(words) - n + 1))


def is_stop(text: str) -> bool:
    """Whether the words hold a stop word ("stop", "halt", ...) anywhere."""
    return any(t in STOP_WORDS for t in tokens(text))


def is_cancel(words: Sequence[str]) -> bool:
    """Whether the words call the request off ("never mind", "forget it", "cancel that"),
    rather than turn one offer down ("no, the other one")."""
    return any(_has(words, p) for p in CANCEL_PHRASES)


def classify_answer(text: str) -> Literal["yes", "no"] | None:
    """A confirmation answer; ``None`` when it is neither (the robot asks again).
    A cancel ("never mind") and a negated command ("don't pour it") are a no; "no
    problem" and "why not" are a yes."""
    words = tokens(text)
    if is_cancel(words):
        return "no"
    idiom = [p for p in _YES_IDIOMS if _has(words, p)]
    if idiom and not any(_has(words, p) for p in (("of", "course", "not"),)):
        return "yes"
    if any(w in NO_WORDS or w in _NO_EXTRA for w in words):
        return "no"
    if any(w in YES_WORDS or w in _YES_EXTRA for w in words):
        return "yes"
    return None


Reply = Literal["yes", "no", "cancel"]


def classify_reply(text: str) -> Reply | None:
    """:func:`classify_answer`, with a cancel told apart from a no: "no" turns this offer
    down (offer the next), "cancel" calls the request off ("never mind", "forget it")."""
    answer = classify_answer(text)
    if answer == "no" and is_cancel(tokens(text)):
        return "cancel"
    return answer


def answer_only(words: Sequence[str]) -> Literal["yes", "no"] | None:
    """Yes or no when the words are *only* an answer ("yeah, go ahead", "no, the other
    one", "wrong object", "never mind"); a sentence with anything else in it ("do something
    with the mug") is not."""
    if not words or any(w not in _ANSWER_WORDS and w not in YES_WORDS and w not in NO_WORDS
                        and w not in _NO_EXTRA and w not in _YES_EXTRA for w in words):
        return None
    return classify_answer(" ".join(words))
