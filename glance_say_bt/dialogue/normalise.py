"""What people add to a command that says nothing about the action: hesitations, repeats,
self-corrections and the politeness of a request.

"uh, pour the, the cup into the bowl", "could you please pour the cup into the bowl" and
"I'd like you to pour the cup into the bowl" ask for the same thing as "pour the cup into the
bowl". The matchers compare the verb and its frame, so these words only blur the comparison
(a long polite preamble outweighs a short verb in a sentence embedding). :func:`normalise`
strips them by small rules over the words — fillers, immediate repeats, "X, I mean Y",
request frames at the start and courtesy at the end — and rewrites a request for an object
with no verb ("I'd like the mug", "can I have the cup", "give me the can") into the command
it is ("get the mug"). Each word keeps the time it was said, so gaze still resolves
"that" at its own time.

Nothing here knows the registry's verbs beyond the ``is_verb`` predicate the caller passes:
a frame such as "help me" is stripped only when a verb follows it ("help me pick up the cup"),
never in "help me with the mug", which names no action.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from glance_say_bt.dialogue.roles import DESTINATION_WORDS, Token

#: hesitation sounds: never words of a command
FILLERS = frozenset(
    {"uh", "um", "er", "erm", "uhm", "uhh", "umm", "uhmm", "ehm", "hmm", "hm", "mm", "mmm", "eh"}
)


def _phrases(*texts: str) -> tuple[tuple[str, ...], ...]:
    """Word tuples, longest first (so "could you please" is tried before "could you")."""
    return tuple(sorted({tuple(t.split()) for t in texts}, key=lambda p: -len(p)))


#: request frames a command may start with ("could you …", "I'd like you to …"); apostrophes
#: are gone from the words ("i'd" is "id", "let's" is "lets")
REQUEST_PREFIXES = _phrases(
    "please", "kindly", "robot", "hey robot", "hey", "now", "then", "so", "well", "alright",
    "and", "also", "oh", "ah", "ok", "okay", "ok robot", "okay robot", "right then",
    "could you", "can you", "would you", "will you", "could you possibly", "can you possibly",
    "would you mind", "do you mind", "would you be so kind as to", "would you be able to",
    "could you be so kind as to", "are you able to", "is it possible to",
    "would it be possible to", "is it possible for you to", "would it be possible for you to",
    "could i ask you to", "can i ask you to", "may i ask you to", "i want you to",
    "i need you to", "i would like you to", "id like you to", "i would love you to",
    "id love you to", "i wish you would", "i would like to ask you to", "you should",
    "you can", "you could", "you need to", "you have to", "you must", "you may", "you might",
    "go ahead and", "try to", "try and", "be a dear and", "do me a favour and",
    "do me a favor and", "lets", "let us", "dont forget to", "do not forget to",
    "remember to", "make sure to", "make sure you", "be sure to", "just", "quickly", "first",
    "its time to", "time to", "i think you should", "maybe", "perhaps", "actually",
    "never mind that", "never mind", "no wait", "wait", "sorry", "why dont you", "why not",
    "how about you", "cant you", "couldnt you", "wont you", "wouldnt you",
)
#: frames stripped only when a verb follows ("help me pick it up", but "help me with it")
VERB_PREFIXES = _phrases("help me", "you know", "no", "no no", "okay so", "ok so", "i need to",
                         "i want to", "id like to", "i would like to")
#: courtesy a command may end with
REQUEST_SUFFIXES = _phrases(
    "please", "for me", "thanks", "thank you", "thank you very much", "thanks a lot",
    "if you can", "if you could", "if you would", "if you dont mind", "if you do not mind",
    "if possible", "would you", "could you", "will you", "can you", "ok", "okay", "now",
    "right now", "real quick", "quickly", "for a second", "for a moment", "when you can",
    "when you get a chance", "robot", "then", "you know", "please robot",
)
#: a request for an object ("I'd like the mug", "can I have the cup"): a command to get it,
#: or, with a destination after it ("I want the cup in the bowl"), to put it there
OBJECT_REQUESTS = _phrases(
    "i would like", "id like", "i want", "i need", "i would love", "id love", "can i have",
    "could i have", "may i have", "can i get", "could i get", "can i please have",
    "could i please have", "give me", "hand me", "pass me", "get me", "fetch me", "bring me",
    "grab me", "ill have", "ill take", "let me have", "i would like to have", "id like to have",
    "hand over", "pass over", "pass me over", "pass",
)
#: what says that the words before it were a slip ("the cup, I mean the mug")
CORRECTIONS = _phrases("i mean", "sorry", "or rather", "rather", "no sorry", "sorry i mean")
#: the particles of phrasal command verbs ("pick up", "set down", "turn around")
PARTICLES = frozenset({"up", "down", "over", "around", "round", "away", "out", "off", "back"})
#: irregular forms of command verbs (the regular ones are folded by the matcher's stemmer)
IRREGULAR = {
    "held": "hold", "taken": "take", "took": "take", "brought": "bring", "got": "get",
    "gotten": "get", "spun": "spin", "laid": "lay", "set": "set", "put": "put", "shoved": "shove",
}


@dataclass(frozen=True)
class Normalised:
    """The words of the command, and what was taken off: ``polite`` when a request frame
    or courtesy word was there (a lone "the mug, please" is then a request for the mug)."""

    tokens: tuple[Token, ...]
    polite: bool = False
    requested: bool = False  # an object request ("give me the can") was rewritten


def _at(words: Sequence[str], i: int, phrase: Sequence[str]) -> bool:
    return tuple(words[i:i + len(phrase)]) == tuple(phrase)


def drop_fillers(toks: Sequence[Token]) -> list[Token]:
    """Without hesitation sounds and immediate repeats ("pour the, the cup": one "the";
    "pick up pick up the cup": one "pick up"); numbers are never folded ("10 10")."""
    out = [t for t in toks if t.text not in FILLERS]
    i = 0
    while i < len(out):
        for n in (3, 2, 1):
            a = [t.text for t in out[i:i + n]]
            b = [t.text for t in out[i + n:i + 2 * n]]
            if len(a) == n and a == b and not any(w[0].isdigit() for w in a):
                del out[i:i + n]  # keep the second saying: its times are the later ones
                break
        else:
            i += 1
    return out


def drop_slips(toks: Sequence[Token], is_verb: Callable[[str], bool]) -> list[Token]:
    """"put the cup, I mean the mug, in the bowl" → "put the mug in the bowl"; "pour, I mean
    put the cup …" → "put the cup …": what the correction replaces is the phrase of the same
    kind (a verb, or a noun phrase from its determiner) just before the marker."""
    out = list(toks)
    i = 1
    while i < len(out):
        words = [t.text for t in out]
        marker = next((p for p in CORRECTIONS if _at(words, i, p)), None)
        if marker is None:
            i += 1
            continue
        after = i + len(marker)
        if after >= len(words):
            break
        if is_verb(words[after]):
            start = next((k for k in range(i - 1, -1, -1) if is_verb(words[k])), None)
        elif words[after] in ("the", "a", "an", "that", "this"):
            start = next((k for k in range(i - 1, -1, -1) if words[k] in ("the", "a", "an",
                                                                         "that", "this")), None)
        else:
            start = None
        if start is None:
            i += 1
            continue
        del out[start:after]
        i = max(start, 1)
    return out


def _strip_prefixes(toks: list[Token], is_verb: Callable[[str], bool]) -> tuple[list[Token], bool]:
    polite = False
    changed = True
    while changed and len(toks) > 1:
        changed = False
        words = [t.text for t in toks]
        for phrase in REQUEST_PREFIXES:
            if _at(words, 0, phrase) and len(words) > len(phrase):
                toks, polite, changed = toks[len(phrase):], True, True
                break
        else:
            for phrase in VERB_PREFIXES:
                n = len(phrase)
                if _at(words, 0, phrase) and len(words) > n and is_verb(words[n]):
                    toks, polite, changed = toks[n:], True, True
                    break
    return toks, polite


def _strip_suffixes(toks: list[Token]) -> tuple[list[Token], bool]:
    polite = False
    changed = True
    while changed and len(toks) > 1:
        changed = False
        words = [t.text for t in toks]
        for phrase in REQUEST_SUFFIXES:
            n = len(phrase)
            if len(words) > n and tuple(words[-n:]) == phrase:
                toks, polite, changed = toks[:-n], True, True
                break
    return toks, polite


def base_verb(word: str, is_verb: Callable[[str], bool]) -> str | None:
    """``word`` as a command verb's base form when it is a form of one ("poured", "held",
    "emptied"), else ``None``."""
    if word in IRREGULAR and is_verb(IRREGULAR[word]):
        return IRREGULAR[word]
    if word.endswith("ied") and is_verb(word[:-3] + "y"):
        return word[:-3] + "y"
    return word if is_verb(word) else None


def _object_request(toks: list[Token], is_verb: Callable[[str], bool]) -> list[Token] | None:
    """"I'd like the mug" → "get the mug"; "I want the cup in the bowl" → "put the cup in
    the bowl"; "I'd like the cup moved next to the plate" → "moved the cup next to the
    plate" (the participle said later is the verb); ``None`` when no request frame starts
    the words."""
    words = [t.text for t in toks]
    frame = next((p for p in OBJECT_REQUESTS if _at(words, 0, p) and len(words) > len(p)), None)
    if frame is None:
        return None
    rest = toks[len(frame):]
    rest_words = [t.text for t in rest]
    if rest_words[:2] == ["you", "to"] or is_verb(rest_words[0]):
        return None  # "I want you to …" is a request frame; "I need pick …" is not an object
    for k, w in enumerate(rest_words[1:], start=1):
        verb = base_verb(w, is_verb)
        if verb is None or not (w.endswith(("ed", "en")) or w in IRREGULAR):
            continue  # only a participle said after the object is its verb
        particle = [rest[k + 1]] if k + 1 < len(rest) and rest_words[k + 1] in PARTICLES else []
        return [replace(rest[k], text=verb), *particle, *rest[:k],
                *rest[k + 1 + len(particle):]]
    first_t = rest[0].t_s
    verb = "put" if any(w in DESTINATION_WORDS and w not in ("to",) for w in rest_words) \
        else "get"
    return [Token(verb, first_t), *rest]


def normalise(toks: Sequence[Token], is_verb: Callable[[str], bool]) -> Normalised:
    """The command's words without fillers, repeats, slips and politeness, an object
    request rewritten as the command it is. ``is_verb``: whether a word is a verb of some
    primitive (inflected forms included)."""
    out = drop_slips(drop_fillers(toks), is_verb)
    if not out:
        return Normalised(())
    out, polite_start = _strip_prefixes(out, is_verb)
    out, polite_end = _strip_suffixes(out)
    requested = _object_request(out, is_verb)
    if requested is not None:
        out = requested
        out, _ = _strip_prefixes(out, is_verb)
    return Normalised(tuple(out), polite_start or polite_end, requested is not None)
