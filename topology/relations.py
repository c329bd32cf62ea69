"""The condition language of primitives' pre- and postconditions (paper §III-D).

A condition is a topology relation over the scene graph, written as text so that a designer
states what a primitive needs and achieves in one line::

    on(x, y) | in(x, y)      holding(x)      not clear(y)      hand_empty()

Grammar (``|`` binds loosest; ``not`` applies to one atom)::

    condition := term ("|" term)*
    term      := ["not"] atom
    atom      := PREDICATE "(" [arg ("," arg)*] ")"
    arg       := NAME            a variable: a primitive parameter, bound with Condition.bind
               | "'" TEXT "'"    a constant object or support id (also '"' quotes)

Predicates (arity): ``on`` (2), ``in`` (2), ``holding`` (1), ``hand_empty`` (0),
``clear`` (1), ``container`` (1), ``graspable`` (1), ``upright`` (1), ``room`` (2:
``room(x, y)``, y is no container or its opening has a spot for x clear of the solid things
already standing in it, see :meth:`SceneGraph.spot_in`). ``holding`` and
``hand_empty`` read the scene graph's gripper (``scene.held()``), so a condition is judged
from the scene alone.

Failure modes: :func:`parse_condition` raises ``ValueError`` with the text and the 1-based
column; :meth:`Condition.bind` raises ``ValueError`` naming an unknown variable;
:meth:`Condition.holds` raises ``ValueError`` on an unbound variable and ``KeyError`` naming
an id the scene does not know.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from glance_say_bt.spatial import quat_rotate

if TYPE_CHECKING:
    from glance_say_bt.topology.scene_graph import SceneGraph

#: predicate -> number of arguments
PREDICATES: dict[str, int] = {
    "on": 2,
    "in": 2,
    "holding": 1,
    "hand_empty": 0,
    "clear": 1,
    "container": 1,
    "graspable": 1,
    "upright": 1,
    "room": 2,
}

#: predicates that are properties of an object itself, not of the scene's current state
STATIC_PREDICATES: frozenset[str] = frozenset({"container", "graspable"})

#: tilt from the vertical (rad) below which an object counts as upright
UPRIGHT_TOL_RAD = 0.15


@dataclass(frozen=True)
class Var:
    """A variable: a primitive parameter name, replaced by an id in :meth:`Condition.bind`."""

    name: str

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Const:
    """A concrete object or support id."""

    id: str

    def __str__(self) -> str:
        # Bare in a fully bound atom, so explanations read "on(cup, plate)"; quoted by
        # Atom.__str__ while the atom still has variables, so a template re-parses.
        return self.id


Term = Var | Const


class Condition:
    """A relation that holds or not in a scene; immutable and hashable (planner memo keys)."""

    @property
    def variables(self) -> frozenset[str]:
        """The variable names still unbound."""
        raise NotImplementedError

    def bind(self, params: Mapping[str, str]) -> Condition:
        """Replace variables by ids; a variable missing from ``params`` is a ``ValueError``."""
        raise NotImplementedError

    def holds(self, scene: SceneGraph) -> bool:
        """Whether the (bound) condition is true in ``scene``."""
        raise NotImplementedError

    def literals(self) -> tuple[Literal, ...]:
        """The alternatives, any one of which makes the condition true."""
        raise NotImplementedError

    @property
    def ids(self) -> frozenset[str]:
        """The constant ids mentioned."""
        return frozenset(i for lit in self.literals() for i in lit.atom.ids)


@dataclass(frozen=True)
class Atom(Condition):
    """``predicate(arg, ...)``."""

    predicate: str
    args: tuple[Term, ...] = ()

    @property
    def variables(self) -> frozenset[str]:
        return frozenset(a.name for a in self.args if isinstance(a, Var))

    @property
    def ids(self) -> frozenset[str]:
        return frozenset(a.id for a in self.args if isinstance(a, Const))

    @property
    def arg_ids(self) -> tuple[str, ...]:
        """The bound arguments as ids; ``ValueError`` if any is still a variable."""
        unbound = [a.name for a in self.args if isinstance(a, Var)]
        if unbound:
            raise ValueError(f"{self}: unbound variable(s) {unbound}; call bind() first")
        return tuple(a.id for a in self.args if isinstance(a, Const))

    def bind(self, params: Mapping[str, str]) -> Atom:
        args: list[Term] = []
        for a in self.args:
            if isinstance(a, Var):
                if a.name not in params:
                    raise ValueError(
                        f"{self}: unknown variable {a.name!r}; known: {sorted(params)}"
                    )
                args.append(Const(str(params[a.name])))
            else:
                args.append(a)
        return Atom(self.predicate, tuple(args))

    def holds(self, scene: SceneGraph) -> bool:
        ids = self.arg_ids
        for i in ids:
            if not scene.has(i):
                raise KeyError(f"{self}: the scene has no {i!r}")
        p = self.predicate
        if p == "on":
            return scene.relation_of(ids[0]) == ("on", ids[1])
        if p == "in":
            return scene.relation_of(ids[0]) == ("in", ids[1])
        if p == "holding":
            return scene.held() == ids[0]
        if p == "hand_empty":
            return scene.held() is None
        if p == "clear":
            # A support (the table, a region) is never "covered": whether a given object
            # fits on it is a free-spot question, answered when placing.
            if any(sup.id == ids[0] for sup in scene.supports()):
                return True
            return scene.is_clear(ids[0])
        if p == "room":
            box = _object_or_none(scene, ids[1])
            if box is None or not box.is_container or ids[0] == ids[1]:
                return True
            return scene.spot_in(ids[1], ids[0]) is not None
        obj = _object_or_none(scene, ids[0])
        if p == "container":
            return obj is not None and obj.is_container
        if p == "graspable":
            return obj is not None and obj.graspable
        if p == "upright":
            if obj is None:  # supports are fixed and level
                return True
            z_axis = quat_rotate(obj.pose.quat_xyzw, (0.0, 0.0, 1.0))
            return math.acos(max(-1.0, min(1.0, float(z_axis[2])))) < UPRIGHT_TOL_RAD
        raise ValueError(f"unknown predicate {p!r}")  # unreachable: parse() checks

    def literals(self) -> tuple[Literal, ...]:
        return (Literal(self, False),)

    def __str__(self) -> str:
        # While variables remain (a template), constants are quoted so the text re-parses.
        quote = any(isinstance(a, Var) for a in self.args)
        args = (f"'{a}'" if quote and isinstance(a, Const) else str(a) for a in self.args)
        return f"{self.predicate}({', '.join(args)})"


@dataclass(frozen=True)
class Literal(Condition):
    """An atom or its negation: the unit the planner expands."""

    atom: Atom
    negated: bool = False

    @property
    def variables(self) -> frozenset[str]:
        return self.atom.variables

    def bind(self, params: Mapping[str, str]) -> Literal:
        return Literal(self.atom.bind(params), self.negated)

    def holds(self, scene: SceneGraph) -> bool:
        return self.atom.holds(scene) != self.negated

    def literals(self) -> tuple[Literal, ...]:
        return (self,)

    def __str__(self) -> str:
        return f"not {self.atom}" if self.negated else str(self.atom)


@dataclass(frozen=True)
class AnyOf(Condition):
    """``a | b | ...``: true when any alternative is."""

    options: tuple[Literal, ...]

    @property
    def variables(self) -> frozenset[str]:
        return frozenset().union(*(o.variables for o in self.options))

    def bind(self, params: Mapping[str, str]) -> AnyOf:
        return AnyOf(tuple(o.bind(params) for o in self.options))

    def holds(self, scene: SceneGraph) -> bool:
        return any(o.holds(scene) for o in self.options)

    def literals(self) -> tuple[Literal, ...]:
        return self.options

    def __str__(self) -> str:
        return " | ".join(str(o) for o in self.options)


def _object_or_none(scene: SceneGraph, node_id: str):  # -> SceneObject | None
    supports = {s.id for s in scene.supports()}
    return None if node_id in supports else scene.object(node_id)


# --- parsing ------------------------------------------------------------------------------


class _Parser:
    """Recursive descent over a hand-rolled tokenizer; errors carry the 1-based column."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = self._tokenize(text)
        self.i = 0

    def error(self, col0: int, what: str) -> ValueError:
        caret = " " * col0 + "^"
        return ValueError(
            f"condition {self.text!r}, column {col0 + 1}: {what}\n  {self.text}\n  {caret}"
        )

    def _tokenize(self, text: str) -> list[tuple[str, str, int]]:
        tokens: list[tuple[str, str, int]] = []
        i = 0
        while i < len(text):
            c = text[i]
            if c.isspace():
                i += 1
            elif c in "(),|":
                tokens.append((c, c, i))
                i += 1
            elif c.isalpha() or c == "_":
                j = i
                while j < len(text) and (text[j].isalnum() or text[j] == "_"):
                    j += 1
                tokens.append(("name", text[i:j], i))
                i = j
            elif c in "'\"":
                j = text.find(c, i + 1)
                if j < 0:
                    raise self.error(i, "unterminated quoted id")
                if j == i + 1:
                    raise self.error(i, "empty quoted id")
                tokens.append(("const", text[i + 1 : j], i))
                i = j + 1
            else:
                raise self.error(i, f"unexpected character {c!r}")
        tokens.append(("end", "", len(text)))
        return tokens

    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.i]

    def take(self, kind: str, what: str) -> tuple[str, str, int]:
        tok = self.peek()
        if tok[0] != kind:
            found = "end of text" if tok[0] == "end" else repr(tok[1])
            raise self.error(tok[2], f"expected {what}, found {found}")
        self.i += 1
        return tok

    def parse(self) -> Condition:
        options = [self.term()]
        while self.peek()[0] == "|":
            self.i += 1
            options.append(self.term())
        self.take("end", "'|' or end of condition")
        if len(options) == 1:
            lit = options[0]
            return lit if lit.negated else lit.atom
        return AnyOf(tuple(options))

    def term(self) -> Literal:
        negated = False
        tok = self.peek()
        if tok[0] == "name" and tok[1] == "not":
            negated = True
            self.i += 1
        return Literal(self.atom(), negated)

    def atom(self) -> Atom:
        _, pred, col = self.take("name", "a predicate")
        if pred not in PREDICATES:
            raise self.error(col, f"unknown predicate {pred!r}; known: {sorted(PREDICATES)}")
        self.take("(", f"'(' after {pred}")
        args: list[Term] = []
        if self.peek()[0] != ")":
            args.append(self.arg())
            while self.peek()[0] == ",":
                self.i += 1
                args.append(self.arg())
        self.take(")", "',' or ')'")
        if len(args) != PREDICATES[pred]:
            raise self.error(
                col, f"{pred} takes {PREDICATES[pred]} argument(s), got {len(args)}"
            )
        return Atom(pred, tuple(args))

    def arg(self) -> Term:
        kind, value, col = self.peek()
        if kind == "const":
            self.i += 1
            return Const(value)
        if kind == "name" and value != "not":
            self.i += 1
            return Var(value)
        raise self.error(col, "expected a variable name or a quoted id")


def parse_condition(text: str) -> Condition:
    """Parse one condition; ``ValueError`` with the text and column on any mistake."""
    if not isinstance(text, str):
        raise ValueError(f"a condition must be text, got {text!r}")
    return _Parser(text).parse()


def parse_conditions(texts: tuple[str, ...] | list[str]) -> tuple[Condition, ...]:
    """Parse a primitive's ``pre`` or ``post`` list (a conjunction)."""
    return tuple(parse_condition(t) for t in texts)


def bind_all(conditions: tuple[Condition, ...], params: Mapping[str, object]) -> tuple[
    Condition, ...
]:
    """Bind each condition with ``params`` (non-string values are ignored as variables)."""
    ids = {k: v for k, v in params.items() if isinstance(v, str)}
    return tuple(c.bind(ids) for c in conditions)


def all_hold(conditions: tuple[Condition, ...], scene: SceneGraph) -> bool:
    """A conjunction: every condition holds."""
    return all(c.holds(scene) for c in conditions)
