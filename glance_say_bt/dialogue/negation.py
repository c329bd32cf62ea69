"""Negation in a command: what is *not* to be done, and what still is.

"Don't pour the cup into the bowl" names a pour and forbids it: matched as a pour it would
be the one thing the user asked the robot not to do. :func:`split_negation` finds the clause
a negator ("don't", "do not", "never", "not", "no need to", "I don't want you to") scopes
over, up to where the next verb starts a clause of its own, and returns what is left:

- "don't pour it, put it in the bowl" → the positive clause "put it in the bowl";
- "pour the cup, not the mug" → "pour the cup" (a negated object is dropped, the command
  kept);
- "don't pour the cup into the bowl" → no positive clause: the whole command is refused
  (:attr:`Negation.refused` holds the negated words, so the robot can say what it won't do).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from glance_say_bt.dialogue.roles import DESTINATION_WORDS, DETERMINERS, SOURCE_WORDS, Token

#: words that negate what follows (apostrophes are gone: "don't" is "dont")
NEGATORS: tuple[tuple[str, ...], ...] = (
    ("no", "need", "to"), ("do", "not"), ("does", "not"), ("should", "not"),
    ("must", "not"), ("better", "not"), ("please", "dont"), ("dont",), ("never",),
    ("shouldnt",), ("mustnt",), ("cant",), ("cannot",), ("wont",), ("not",),
)
#: words between a negator and the verb it negates ("don't *you* pour", "I don't *want you
#: to* pour", "never *ever* pick")
_BRIDGE = frozenset({"you", "want", "to", "ever", "even", "try", "bother", "go", "and",
                     "i", "please", "need", "dare", "so", "much", "as", "yet", "just"})
#: words a positive clause may start with after a negated one ("…, *just* hold it")
_CLAUSE_OPENERS = frozenset({"but", "instead", "rather", "just", "only", "and", "then", "so",
                             "please", "simply"})


@dataclass(frozen=True)
class Negation:
    """The words once negation is read: ``kept`` is what is still asked for (empty when
    nothing is), ``refused`` the negated clause's words ("pour the cup into the bowl")."""

    kept: tuple[Token, ...]
    refused: tuple[Token, ...] = ()

    @property
    def refuses_all(self) -> bool:
        return bool(self.refused) and not self.kept


def _negator_at(words: Sequence[str], i: int) -> int:
    """How many words the negator at ``i`` spans (0: none there). "never mind" is no
    negator (a cancel, read as an answer)."""
    if words[i] == "never" and i + 1 < len(words) and words[i + 1] == "mind":
        return 0
    for n in NEGATORS:
        if tuple(words[i:i + len(n)]) == n:
            return len(n)
    return 0


def split_negation(
    toks: Sequence[Token], is_verb: Callable[[str], bool]
) -> Negation | None:
    """``None`` when the words hold no negator that negates anything; otherwise what is
    kept and what is refused. ``is_verb``: whether a word is a command verb."""
    words = [t.text for t in toks]
    kept: list[Token] = []
    refused: list[Token] = []
    found = False
    i = 0
    while i < len(words):
        n = _negator_at(words, i)
        if not n:
            kept.append(toks[i])
            i += 1
            continue
        j = i + n
        while j < len(words) and words[j] in _BRIDGE and not is_verb(words[j]):
            j += 1
        if j < len(words) and is_verb(words[j]):
            end = _clause_end(words, j, is_verb)
            refused += toks[j:end]
            found = True
            i = end
            continue
        if j < len(words) and words[j].isalpha():
            # "pour the cup, not the mug": the negated object phrase goes, the command stays
            end = _phrase_end(words, j, is_verb)
            found = True
            i = end
            continue
        kept.append(toks[i])  # a "not" that negates nothing we read ("not quite")
        i += 1
    if not found:
        return None
    while kept and kept[0].text in _CLAUSE_OPENERS:
        kept.pop(0)
    if kept and refused and not any(is_verb(t.text) for t in kept):
        kept = []  # "don't pour it, thanks": nothing left to do
    return Negation(tuple(kept), tuple(refused))


def _clause_end(words: Sequence[str], verb_at: int, is_verb: Callable[[str], bool]) -> int:
    """Where the clause of the verb at ``verb_at`` ends: at the next verb that starts a
    clause (not one after a determiner: "the other *place*"), or a clause opener before it."""
    k = verb_at + 1
    while k < len(words):
        if is_verb(words[k]) and words[k - 1] not in DETERMINERS | {"other", "to"}:
            end = k
            while end - 1 > verb_at and words[end - 1] in _CLAUSE_OPENERS:
                end -= 1
            return end
        k += 1
    return len(words)


_PHRASE_STOPS = frozenset(DESTINATION_WORDS) | SOURCE_WORDS | _CLAUSE_OPENERS | {"not", "no"}


def _phrase_end(words: Sequence[str], start: int, is_verb: Callable[[str], bool]) -> int:
    """The end of a short noun phrase from ``start`` ("the green one", "that one", "the
    blue bowl"): determiners, then up to three words, stopping at a preposition, a clause
    opener or a verb."""
    k = start
    while k < len(words) and words[k] in DETERMINERS:
        k += 1
    n = 0
    while k < len(words) and n < 3 and words[k] not in _PHRASE_STOPS and not (
            n and (is_verb(words[k]) or words[k] in DETERMINERS)):
        k += 1
        n += 1
    return max(k, start + 1)
