"""Load behaviour trees from BehaviorTree.CPP v4 XML, checked against a node palette first.

The format: ``<root BTCPP_format="4" main_tree_to_execute="ID">`` holding ``<BehaviorTree
ID="...">`` elements (the only one may omit its ID), ``<include path="...">`` and
``<TreeNodesModel>``; each tree's one root node is built from the palette: the control nodes
of :mod:`glance_say_bt.trees.xml_nodes`, BT.CPP's built-in nodes of
:mod:`glance_say_bt.trees.btcpp` (their ``RetryUntilSuccessful`` retries within the tick, as
BT.CPP's), the registered leaves, ``<SubTree ID="..." port="{key}"/>``; any node may carry
the ``_skipIf`` ... ``_post`` condition attributes. Ports are attributes: a literal
(converted to the port's type) or a ``{key}`` / ``{@key}`` blackboard entry. The file forms
(references, includes, models, ``<Action ID=...>``) are in :mod:`.xml_forms`; docs/btcpp.md
lists what matches BT.CPP and what differs.

:func:`validate_tree` parses with defusedxml (:mod:`.xml_parse`: DTDs, entities and external
references are refused, so XML bombs never expand) while recording each element's line, and
reports every problem it finds as a :class:`Diagnostic`: every form the builder does not
support is refused here, with the line and what to write instead. :func:`load_tree`
validates, then builds (:mod:`.xml_build`: py_trees' ports wiring with BT.CPP's blackboard
rules), with the SKIPPED-aware Sequence/Fallback family when the tree can skip
(:func:`uses_skipping`).
"""

from __future__ import annotations

import difflib
import functools
import inspect
import os
import re
import typing
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import py_trees
from py_trees.ports import PortInformation, PortsMixin, get_ports_registry
from py_trees.ports_utils import convert_str_to_type

from glance_say_bt.primitives.ports import port_problem, shown
from glance_say_bt.trees import xml_forms
from glance_say_bt.trees.btcpp import (
    CONDITION_ATTRIBUTES,
    ScriptingEnumsRegistry,
    btcpp_palette,
    check_conditions,
    check_node,
)
from glance_say_bt.trees.btcpp.core import SKIP_AWARE_CONTROLS
from glance_say_bt.trees.xml_build import Builder, BuildError, assign_default_names
from glance_say_bt.trees.xml_forms import pointer_name, pointer_problem
from glance_say_bt.trees.xml_nodes import CONTROL_NODES
from glance_say_bt.trees.xml_parse import (
    MAX_INCLUDES,
    MAX_TREE_BYTES,
    Diagnostic,
    Document,
    Severity,
    expand_includes,
    parse,
    read_source,
    size_problem,
)

if TYPE_CHECKING:
    from glance_say_bt.primitives.context import PrimitiveContext

__all__ = [
    "MAX_DEPTH", "MAX_INCLUDES", "MAX_TREE_BYTES", "MAX_TREE_NODES", "RESERVED_TAGS",
    "AttributeSpec", "Diagnostic", "NodePalette", "Severity", "TreeLoadError",
    "default_palette", "load_tree", "type_name", "uses_skipping", "validate_tree",
]

_read_source = read_source  # the module's own names (tests watch them)
_parse = parse

SUPPORTED_FORMAT = "4"
MAX_DEPTH = 200
"""Deepest nesting of nodes, and longest chain of SubTrees, a tree file may have: the
validator and py_trees' builder recurse per level, and Python's stack ends near 1000."""
MAX_TREE_NODES = 2000
"""The most elements a tree file may hold: py_trees' builder takes about half a millisecond
a node, so this bounds ``load_tree`` to a second or two; a hand-written tree has tens."""
RESERVED_TAGS = frozenset({"root", "BehaviorTree", "SubTree", "TreeNodesModel", "Include",
                           "include"})
# Constructor parameters that the parser fills itself (or that are injected), never attributes.
_NOT_ATTRIBUTES = frozenset({"self", "name", "ctx", "behaviour_class_name", "child", "children"})


class TreeLoadError(ValueError):
    """A tree file failed validation or building; ``diagnostics`` says where and why."""

    def __init__(self, diagnostics: Iterable[Diagnostic], source: str = "<string>") -> None:
        self.diagnostics = list(diagnostics)
        self.source = source
        lines = [d.format(source) for d in self.diagnostics if d.severity == "error"]
        super().__init__(f"cannot load {source}:\n" + "\n".join(lines))


@dataclass(frozen=True)
class AttributeSpec:
    """An XML attribute a node accepts: an input/output port or a constructor argument."""

    name: str
    kind: Literal["input", "output", "argument"]
    data_type: Any
    required: bool
    default: Any = None
    description: str = ""
    #: the port's declaration (its range and choices, see :func:`port_problem`); None for
    #: a constructor argument
    port: PortInformation | None = None


def type_name(data_type: Any) -> str:
    """A readable name for a port type (``float``, ``list[float]``, ``str | None``)."""
    if typing.get_origin(data_type) is None and isinstance(data_type, type):
        return data_type.__name__
    return str(data_type).replace("typing.", "")


def _constructor_arguments(cls: type) -> dict[str, AttributeSpec]:
    """Keyword parameters of ``cls.__init__`` that XML attributes may set."""
    init = cls.__init__  # type: ignore[misc]
    try:
        signature = inspect.signature(init)
    except (TypeError, ValueError):
        return {}
    try:
        hints = typing.get_type_hints(init)
    except Exception:  # unresolvable annotations: check nothing rather than guess
        hints = {}
    arguments = {}
    for p in signature.parameters.values():
        if p.name in _NOT_ATTRIBUTES or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
            continue
        has_default = p.default is not inspect.Parameter.empty
        arguments[p.name] = AttributeSpec(
            name=p.name,
            kind="argument",
            data_type=hints.get(p.name, Any),
            required=not has_default,
            default=p.default if has_default else None,
        )
    return arguments


class NodePalette:
    """The nodes a tree file may use: tag -> ``PortsMixin`` behaviour class.

    Every palette holds the BT.CPP control nodes of :mod:`~glance_say_bt.trees.xml_nodes`;
    leaves come from py_trees' ports registry (:func:`py_trees.ports.get_ports_registry`)
    and/or explicit classes. Raises ``TypeError`` for a class that is not a ``PortsMixin``
    behaviour and ``ValueError`` for a reserved tag (``SubTree``, ``BehaviorTree``, ...).
    """

    def __init__(self, nodes: Mapping[str, type]) -> None:
        checked: dict[str, type[PortsMixin]] = {}
        for tag, cls in nodes.items():
            if tag in RESERVED_TAGS:
                raise ValueError(f"node tag {tag!r} is reserved by the XML format")
            if not (
                inspect.isclass(cls)
                and issubclass(cls, PortsMixin)
                and issubclass(cls, py_trees.behaviour.Behaviour)
            ):
                raise TypeError(f"palette entry {tag!r}: {cls!r} is not a PortsMixin behaviour")
            checked[tag] = cls
        self._nodes = checked

    @classmethod
    def from_registry(
        cls,
        extra: Mapping[str, type] | Iterable[type] = (),
        *,
        include_registry: bool = True,
        enums: ScriptingEnumsRegistry | Mapping[str, int] | None = None,
    ) -> NodePalette:
        """Control nodes, BehaviorTree.CPP's built-in palette (:mod:`~glance_say_bt.trees.btcpp`:
        its ``RetryUntilSuccessful`` replaces the control nodes' one; ``enums`` are the names
        its scripts know), then py_trees' ports registry (unless ``include_registry=False``),
        then ``extra`` (a tag -> class mapping, or classes under their own names); later
        entries win."""
        nodes: dict[str, type] = {**CONTROL_NODES, **btcpp_palette(enums)}
        if include_registry:
            nodes.update(
                (tag, c) for tag, c in get_ports_registry().items() if tag not in RESERVED_TAGS
            )
        if isinstance(extra, Mapping):
            nodes.update(extra)
        else:
            nodes.update((c.__name__, c) for c in extra)
        return cls(nodes)

    def with_nodes(self, extra: Mapping[str, type]) -> NodePalette:
        """This palette plus ``extra`` (tag -> class; e.g. stand-ins for unknown nodes)."""
        return NodePalette({**self._nodes, **extra})

    def __contains__(self, tag: object) -> bool:
        return tag in self._nodes

    def __getitem__(self, tag: str) -> type[PortsMixin]:
        return self._nodes[tag]

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._nodes))

    def __len__(self) -> int:
        return len(self._nodes)

    def tags(self) -> list[str]:
        """All tags, sorted."""
        return sorted(self._nodes)

    def leaf_tags(self) -> list[str]:
        """Tags that are neither composites nor decorators, sorted."""
        return [t for t in self.tags() if self.child_range(t) == (0, 0)]

    def suggest(self, tag: str, extra: Iterable[str] = ()) -> list[str]:
        """Known tags close to ``tag`` (a case-insensitive match first)."""
        candidates = [*self._nodes, *extra]
        same_case = [c for c in candidates if c.lower() == tag.lower()]
        return same_case or difflib.get_close_matches(tag, candidates, n=3, cutoff=0.6)

    def child_range(self, tag: str) -> tuple[int, int | None]:
        """(min, max) children: the class's ``XML_CHILDREN``, else 1 for a decorator, 1+ for
        a composite and none for a leaf. ``max`` None means unbounded."""
        cls = self._nodes[tag]
        declared = getattr(cls, "XML_CHILDREN", None)
        if declared is not None:
            return tuple(declared)  # type: ignore[return-value]
        if issubclass(cls, py_trees.decorators.Decorator):
            return (1, 1)
        if issubclass(cls, py_trees.composites.Composite):
            return (1, None)
        return (0, 0)

    def attributes(self, tag: str) -> dict[str, AttributeSpec]:
        """The attributes ``tag`` accepts besides ``name``: ports, then constructor arguments."""
        cls = self._nodes[tag]
        specs: dict[str, AttributeSpec] = {}
        for port, info in cls.input_ports().items():
            specs[port] = AttributeSpec(
                port, "input", info.data_type, info.required and not info.has_default,
                info.default_value, info.description, info,
            )
        for port, info in cls.output_ports().items():
            specs[port] = AttributeSpec(
                port, "output", info.data_type, False, info.default_value, info.description
            )
        for arg, spec in _constructor_arguments(cls).items():
            specs.setdefault(arg, spec)
        return specs

    def node_registry(
        self, ctx: PrimitiveContext | None = None, *, skip_aware: bool = False
    ) -> dict[str, Callable[..., Any]]:
        """The ``node_registry`` for py_trees' parser: classes that take a ``ctx`` keyword get
        ``functools.partial(cls, ctx=ctx)`` (when ``ctx`` is given), the rest go as they are.
        ``skip_aware`` swaps the control nodes' Sequence, Fallback, their reactive forms and
        Inverter (py_trees' own composites) for BT.CPP's SKIPPED-aware ports
        (:mod:`glance_say_bt.trees.btcpp.core`): a Fallback then steps over a skipped child."""
        registry: dict[str, Callable[..., Any]] = {}
        for tag, cls in self._nodes.items():
            if skip_aware and tag in SKIP_AWARE_CONTROLS and cls is CONTROL_NODES.get(tag):
                cls = SKIP_AWARE_CONTROLS[tag]
            if ctx is not None and _accepts_ctx(cls):
                registry[tag] = functools.partial(cls, ctx=ctx)
            else:
                registry[tag] = cls
        return registry


def _accepts_ctx(cls: type) -> bool:
    try:
        return "ctx" in inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return False


def default_palette() -> NodePalette:
    """The palette of this package: control nodes plus the registered leaves (importing
    :mod:`glance_say_bt.primitives.leaves` when it exists, which registers them)."""
    try:
        import glance_say_bt.primitives.leaves  # noqa: F401
    except ModuleNotFoundError as exc:
        if exc.name not in ("glance_say_bt.primitives.leaves", "glance_say_bt.primitives"):
            raise
    return NodePalette.from_registry()


# --------------------------------------------------------------------------------------------
# Parsing with line numbers
# --------------------------------------------------------------------------------------------


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _literal_problem(value: str, data_type: Any) -> str | None:
    """Why the literal ``value`` cannot become a ``data_type``, or None when it can."""
    if data_type in (Any, object, str):
        return None
    try:
        ok, converted = convert_str_to_type(value, data_type)
    except Exception:
        ok, converted = False, value
    if ok and typing.get_origin(data_type) is tuple:
        args = typing.get_args(data_type)
        if args and args[-1] is not Ellipsis and len(converted) != len(args):
            ok = False
    if ok:
        return None
    return f"expects {type_name(data_type)}, got {shown(value)}"


def _value_problem(value: str, spec: AttributeSpec) -> str | None:
    """Why the literal ``value``, converted to the attribute's type, is not one the port takes
    (not finite, out of range, not a choice: :func:`port_problem`), or None when it is."""
    if spec.data_type in (Any, object):
        return None
    converted = value if spec.data_type is str else convert_str_to_type(value, spec.data_type)[1]
    problem = port_problem(spec.port, converted)
    return None if problem is None else f"{problem}, got {shown(value)}"


def _children(n: int) -> str:
    return "child" if n == 1 else "children"


def _did_you_mean(options: list[str]) -> str:
    if not options:
        return ""
    quoted = [repr(o) for o in options]
    listed = quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]
    return f" (did you mean {listed}?)"


class _Validator:
    """Walks a parsed document and collects diagnostics."""

    def __init__(self, doc: Document, palette: NodePalette, *, allow_unknown: bool = False) -> None:
        self.doc = doc
        self.palette = palette
        self.allow_unknown = allow_unknown
        self.diagnostics = doc.diagnostics
        self.trees: dict[str, ET.Element] = {}
        self.models: dict[str, xml_forms.NodeModel] = {}
        self.main_id: str | None = None
        self.no_main: str | None = None  # why there is no main tree, when that is no error
        self._warned: set[str] = set()

    def error(self, elem: ET.Element, message: str) -> None:
        line, column = self.doc.at(elem)
        self.diagnostics.append(Diagnostic(line, column, message, source=self.doc.origin(elem)))

    def warning(self, elem: ET.Element, message: str) -> None:
        line, column = self.doc.at(elem)
        self.diagnostics.append(Diagnostic(line, column, message, "warning",
                                           self.doc.origin(elem)))

    def run(self, main_tree_id: str | None) -> None:
        root = self.doc.root
        if root is None:
            return
        if root.tag != "root":
            self.error(root, f'the document element must be <root BTCPP_format="4">, '
                             f"found <{root.tag}>")
            return
        self._check_root(root)
        for elem, problem in xml_forms.normalize_node_forms(root):
            self.error(elem, problem)
        self.models, problems = xml_forms.read_models(root)
        for elem, problem in problems:
            self.error(elem, problem)
        declared, notes = xml_forms.declared_nodes(self.models, self.palette, BUILTIN_TAGS,
                                                   replace_clashes=self.allow_unknown)
        for elem, message, is_error in notes:
            (self.error if is_error else self.warning)(elem if elem is not None else root, message)
        self.palette = self.palette.with_nodes(declared)
        if self.allow_unknown:
            extra = xml_forms.stand_ins(root, self.palette, RESERVED_TAGS, self.models)
            self.palette = self.palette.with_nodes(extra)
        bare = [c for c in root if c.tag == "BehaviorTree" and not c.attrib.get("ID")]
        if len(bare) == 1 and len(root.findall("BehaviorTree")) == 1:
            bare[0].attrib["ID"] = "BehaviorTree_0"  # BT.CPP's name for the only, ID-less tree
        for child in root:
            if child.tag == "BehaviorTree":
                self._collect_tree(child)
            elif child.tag in ("TreeNodesModel", "include"):
                continue  # read above / merged by expand_includes
            elif child.tag in ("Include", "Import"):
                self.error(child, f"<{child.tag}> is not supported: BT.CPP's form is "
                                  '<include path="other.xml"/> (relative to this file)')
            else:
                self.error(
                    child, f"unexpected element <{child.tag}> under <root> (expected "
                           "<BehaviorTree ID=...>)",
                )
        self._resolve_main(root, main_tree_id)
        for tree in self.trees.values():
            children = list(tree)
            if len(children) != 1:
                self.error(
                    tree, f"<BehaviorTree ID={shown(tree.attrib['ID'])}> must hold exactly "
                          f"one root node, found {len(children)}",
                )
            for child in children:
                self._check_node(child)
        self._check_cycles()

    def _check_root(self, root: ET.Element) -> None:
        fmt = root.attrib.get("BTCPP_format")
        if fmt is None:
            self.warning(root, '<root> lacks BTCPP_format="4": read as BehaviorTree.CPP v4 '
                               "(BT.CPP warns the same)")
        elif fmt.strip() != SUPPORTED_FORMAT:
            self.error(
                root, f'BTCPP_format="{fmt}" is not supported: this loader reads '
                      'BehaviorTree.CPP v4 (BTCPP_format="4")',
            )
        for attr in root.attrib:
            if attr not in ("BTCPP_format", "main_tree_to_execute"):
                self.warning(root, f"unknown attribute {shown(attr)} on <root> is ignored")

    def _collect_tree(self, tree: ET.Element) -> None:
        tree_id = tree.attrib.get("ID")
        if not tree_id:
            self.error(tree, "<BehaviorTree> has no ID (only the one tree of a file may omit "
                             "it): add ID=\"...\"")
        elif tree_id in self.trees:
            line, _ = self.doc.at(self.trees[tree_id])
            self.error(tree, f"duplicate BehaviorTree ID {shown(tree_id)} (first at line {line})")
        else:
            self.trees[tree_id] = tree
        for attr, value in tree.attrib.items():  # py_trees' port defaults of a SubTree
            if attr != "ID" and not attr.startswith("_") and (
                    problem := pointer_problem(value, on_subtree=True)):
                self.error(tree, f"BehaviorTree attribute {shown(attr)}: {problem}")

    def _resolve_main(self, root: ET.Element, main_tree_id: str | None) -> None:
        wanted = main_tree_id or root.attrib.get("main_tree_to_execute")
        if wanted is None:
            if len(self.trees) == 1:
                self.main_id = next(iter(self.trees))
            elif self.trees:  # BT.CPP registers such a file; creating a tree needs an ID
                self.no_main = ("several BehaviorTrees and no main_tree_to_execute on <root> "
                                f"(have: {', '.join(sorted(self.trees))}): every tree is "
                                'checked, but loading needs main_tree_to_execute="ID" or '
                                "--main-tree ID")
                self.warning(root, self.no_main)
            else:
                self.error(root, "no <BehaviorTree ID=...> in the file")
        elif wanted in self.trees:
            self.main_id = wanted
        else:
            close = difflib.get_close_matches(wanted, list(self.trees), n=3, cutoff=0.6)
            self.error(
                root, f"main tree {shown(wanted)} is not a BehaviorTree ID here "
                      f"(have: {', '.join(sorted(self.trees)) or 'none'}){_did_you_mean(close)}",
            )

    def _check_siblings(self, parent: ET.Element) -> None:
        seen: dict[str, ET.Element] = {}
        for child in parent:
            name = child.attrib.get("name")
            if name is None:
                continue
            if name in seen:
                line, _ = self.doc.at(seen[name])
                self.error(child, f"duplicate name {shown(name)} among siblings (also at line "
                                  f"{line}): py_trees needs unique node names")
            seen[name] = child

    def _check_node(self, elem: ET.Element, depth: int = 1) -> None:
        tag = elem.tag
        if depth > MAX_DEPTH:
            self.error(elem, f"nodes nest deeper than {MAX_DEPTH} levels: split the tree "
                             "into SubTrees")
            return
        self._check_siblings(elem)
        if tag == "SubTree":
            self._check_subtree(elem)
        elif tag == "SubTreePlus":
            self.error(elem, "<SubTreePlus> is BehaviorTree.CPP v3: write <SubTree ID=... "
                             '_autoremap="true"/> (v4 merged the two)')
        elif tag == "BehaviorTree":
            self.error(elem, "<BehaviorTree> may only appear directly under <root>")
        elif tag in self.palette:
            self._check_palette_node(elem)
        else:
            hint = _did_you_mean(self.palette.suggest(tag, extra=("SubTree",)))
            self.error(elem, f"unknown node {shown(tag)}{hint or ' (not in the node palette)'}"
                             "; --allow-unknown checks the rest with a stand-in")
        for child in elem:
            self._check_node(child, depth + 1)

    def _check_subtree(self, elem: ET.Element) -> None:
        sub_id = elem.attrib.get("ID")
        if not sub_id:
            self.error(elem, "<SubTree> has no ID")
        elif sub_id not in self.trees:
            close = difflib.get_close_matches(sub_id, list(self.trees), n=3, cutoff=0.6)
            self.error(elem, f"SubTree ID {shown(sub_id)} names no BehaviorTree"
                             f"{_did_you_mean(close)}")
        if len(elem):
            self.error(elem, f"<SubTree> takes no children, found {len(elem)}")
        name = elem.attrib.get("name")
        if name is not None and (not name.strip() or re.search(r"[/.\s]", name)):
            self.error(elem, f"SubTree name {shown(name)} names its blackboard namespace: "
                             "use letters, digits, '_' or '-' (no '.', '/' or spaces)")
        autoremap = elem.attrib.get("_autoremap", "false").strip().lower()
        if autoremap not in ("true", "false", "1", "0"):
            self.error(elem, f"SubTree _autoremap must be true or false, got "
                             f"{shown(elem.attrib['_autoremap'])}")
        for problem in check_conditions(elem.attrib):
            self.error(elem, f"SubTree {problem}")
        for attr, value in elem.attrib.items():
            if attr in ("ID", "name", "_autoremap") or attr in CONDITION_ATTRIBUTES:
                continue
            if attr == "__shared_blackboard":
                self.error(elem, "__shared_blackboard is BehaviorTree.CPP v3: write "
                                 '_autoremap="true"')
            elif attr.startswith("_"):
                self.warning(elem, f"attribute {shown(attr)} on <SubTree> is ignored (names "
                                   "starting with '_' are not ports)")
            elif problem := pointer_problem(value, on_subtree=True):
                self.error(elem, f"SubTree attribute {shown(attr)}: {problem}")
        model = self.models.get(sub_id or "")
        if model is not None and model.kind == "SubTree" and autoremap not in ("true", "1"):
            for port in model.ports.values():
                if port.name not in elem.attrib and port.default is None:
                    line, _ = self.doc.at(model.elem) if model.elem is not None else (0, None)
                    self.error(elem, f"<SubTree ID={shown(sub_id)}> does not remap the "
                                     f"mandatory port {port.name!r} its <TreeNodesModel> "
                                     f"declares (line {line}): add {port.name}=\"{{key}}\" "
                                     "or give the model's port a default")

    def _check_palette_node(self, elem: ET.Element) -> None:
        tag = elem.tag
        cls = self.palette[tag]
        if xml_forms.is_stand_in(cls) and not cls.DECLARED_BY and tag not in self._warned:
            self._warned.add(tag)
            self.warning(elem, f"unknown node {shown(tag)} (neither built in nor registered): "
                               "checked as an opaque stand-in")
        specs = self.palette.attributes(tag)
        arguments: dict[str, Any] = {}
        for attr, value in elem.attrib.items():
            if attr == "name" or attr in CONDITION_ATTRIBUTES:
                continue  # conditions: check_node parses them
            spec = specs.get(attr)
            if spec is None and attr.startswith("_"):
                self.warning(elem, f"attribute {shown(attr)} on {tag} is ignored (names "
                                   "starting with '_' are not ports)")
                continue
            if spec is None:
                close = difflib.get_close_matches(attr, list(specs), n=3, cutoff=0.6)
                takes = f"; it takes {', '.join(specs)}" if specs else "; it takes none"
                if not close and tag not in BUILTIN_TAGS and not xml_forms.is_stand_in(cls):
                    takes += (f" (another project's {tag}? --models FILE declares its nodes, "
                              "--plugin registers them)")
                self.error(elem, f"unknown attribute {shown(attr)} on {tag}{_did_you_mean(close)}"
                                 f"{takes}")
                continue
            if problem := pointer_problem(value):
                self.error(elem, f"{tag} {attr!r}: {problem}")
                continue
            self._check_value(elem, spec, value, arguments)
        for spec in specs.values():
            if spec.required and spec.name not in elem.attrib:
                what = "port" if spec.kind == "input" else "attribute"
                self.error(elem, f"{tag} is missing required {what} {spec.name!r} "
                                 f"({type_name(spec.data_type)})")
        self._check_children(elem, tag)
        check = getattr(cls, "check_xml", None)
        if callable(check):
            for problem in check(arguments, len(elem)):
                self.error(elem, problem)
        for problem in check_node(cls, elem.attrib, len(elem)):
            self.error(elem, problem)

    def _check_value(self, elem: ET.Element, spec: AttributeSpec, value: str,
                     arguments: dict[str, Any]) -> None:
        tag, attr = elem.tag, spec.name
        is_key = pointer_name(value) is not None
        if spec.kind == "output" and not is_key:
            self.error(elem, f"output port {attr!r} of {tag} must name a blackboard entry, "
                             f"e.g. {attr}=\"{{{attr}}}\", got {shown(value)}")
        elif spec.kind == "argument" and is_key:
            self.error(elem, f"attribute {attr!r} of {tag} is fixed when the tree is built: "
                             f"give a literal, not the blackboard entry {shown(value)}")
        elif not is_key and (problem := (_literal_problem(value, spec.data_type)
                                         or _value_problem(value, spec))):
            what = "port" if spec.kind == "input" else "attribute"
            self.error(elem, f"{what} {attr!r} of {tag} {problem}")
        elif spec.kind == "argument":
            arguments[attr] = convert_str_to_type(value, spec.data_type)[1]

    def _check_children(self, elem: ET.Element, tag: str) -> None:
        low, high = self.palette.child_range(tag)
        n = len(elem)
        if high == 0 and n:
            self.error(elem, f"{tag} is a leaf and takes no children, found {n}")
        elif low == high and n != low:
            self.error(elem, f"{tag} takes exactly {low} {_children(low)}, found {n}")
        elif n < low:
            self.error(elem, f"{tag} needs at least {low} {_children(low)}, found {n}")
        elif high is not None and n > high:
            self.error(elem, f"{tag} takes at most {high} children, found {n}")

    def _check_cycles(self) -> None:
        edges: dict[str, list[tuple[str, ET.Element]]] = {
            tree_id: [
                (e.attrib["ID"], e)
                for e in tree.iter("SubTree")
                if e.attrib.get("ID") in self.trees
            ]
            for tree_id, tree in self.trees.items()
        }
        done: set[str] = set()
        reported: set[frozenset[str]] = set()

        def visit(tree_id: str, path: list[str]) -> None:
            path.append(tree_id)
            for sub_id, elem in edges[tree_id]:
                if len(path) >= MAX_DEPTH and sub_id not in path:
                    self.error(elem, f"SubTrees nest deeper than {MAX_DEPTH} levels "
                                     f"(from {shown(path[0])})")
                elif sub_id in path:
                    cycle = [*path[path.index(sub_id):], sub_id]
                    if frozenset(cycle) not in reported:
                        reported.add(frozenset(cycle))
                        self.error(elem, f"SubTree cycle: {' -> '.join(cycle)}")
                elif sub_id not in done:
                    visit(sub_id, path)
            path.pop()
            done.add(tree_id)

        for tree_id in self.trees:
            if tree_id not in done:
                visit(tree_id, [])


def _count_problem(doc: Document) -> Diagnostic | None:
    """An error at the element past :data:`MAX_TREE_NODES`, or None when there are fewer."""
    assert doc.root is not None
    for count, elem in enumerate(doc.root.iter(), start=1):
        if count > MAX_TREE_NODES:
            line, column = doc.at(elem)
            return Diagnostic(line, column, f"the tree has more than {MAX_TREE_NODES:,} elements "
                                            "(the cap is MAX_TREE_NODES): too many to build")
    return None


def _validate(
    path_or_text: str | os.PathLike[str],
    palette: NodePalette,
    main_tree_id: str | None,
    allow_unknown: bool = False,
) -> tuple[Document, _Validator]:
    source, content = _read_source(path_or_text)
    too_big = size_problem(content)
    if too_big is not None:
        doc = Document(source, None, {}, [Diagnostic(0, None, too_big)])
    else:
        doc = _parse(source, content)
    if doc.root is not None and doc.root.tag == "root":
        base_dir = Path(source).parent if source != "<string>" else Path.cwd()
        expand_includes(doc, base_dir)
    validator = _Validator(doc, palette, allow_unknown=allow_unknown)
    validator.run(main_tree_id)  # cheap, MAX_TREE_BYTES bounds it; MAX_TREE_NODES caps the build
    if doc.root is not None and (crowded := _count_problem(doc)) is not None:
        doc.diagnostics.append(crowded)
    doc.diagnostics.sort(key=lambda d: (d.source is not None, d.source or "", d.line,
                                        d.column or 0))
    return doc, validator


validate_document = _validate
"""(the parsed document, the validator: its trees, models and palette) of a tree file: what
:mod:`.xml_export` writes from."""


def validate_tree(
    path_or_text: str | os.PathLike[str],
    *,
    palette: NodePalette,
    main_tree_id: str | None = None,
    allow_unknown: bool = False,
) -> list[Diagnostic]:
    """Check a tree file (a path, or XML text starting with ``<``) against ``palette``.

    ``allow_unknown`` checks nodes that are not in the palette as opaque stand-ins (a
    leaf, a decorator or a sequence by their child count, their ``<TreeNodesModel>`` ports
    when declared), with one warning per ID, instead of refusing them.
    Returns the diagnostics sorted by line; the file is valid when none is an error.
    Raises ``OSError`` when the file cannot be read.
    """
    doc, _ = _validate(path_or_text, palette, main_tree_id, allow_unknown)
    return doc.diagnostics


# --------------------------------------------------------------------------------------------
# Building
# --------------------------------------------------------------------------------------------


BUILTIN_TAGS = frozenset(btcpp_palette()) | frozenset(CONTROL_NODES)
"""BehaviorTree.CPP's built-in node IDs (Groot2 knows them; no project re-registers them)."""
SKIPPING_TAGS = BUILTIN_TAGS - frozenset(CONTROL_NODES)
"""Tags whose nodes (or whose children) may end a tick SKIPPED: a tree using any of them, or
a condition attribute, is built with the SKIPPED-aware Sequence/Fallback family."""


def uses_skipping(root: ET.Element) -> bool:
    """Whether the document may produce BT.CPP's SKIPPED (see :data:`SKIPPING_TAGS`)."""
    return any(elem.tag in SKIPPING_TAGS or CONDITION_ATTRIBUTES & elem.attrib.keys()
               for elem in root.iter())


def load_tree(
    path_or_text: str | os.PathLike[str],
    *,
    palette: NodePalette,
    ctx: PrimitiveContext | None = None,
    main_tree_id: str | None = None,
    allow_unknown: bool = False,
) -> py_trees.behaviour.Behaviour:
    """Validate a tree file, then build its main tree (:mod:`~glance_say_bt.trees.xml_build`:
    py_trees' ports wiring with BT.CPP's blackboard rules).

    Leaf classes taking a ``ctx`` keyword are constructed with ``ctx`` (when given).
    ``main_tree_id`` overrides ``main_tree_to_execute``. ``allow_unknown``: see
    :func:`validate_tree` (stand-ins tick FAILURE). Nodes are named as in the XML
    (default: the tag, made unique among siblings; the main tree's root: the tree's ID).
    Raises :class:`TreeLoadError` when validation finds errors or a node fails to build,
    ``OSError`` when the file cannot be read.
    """
    doc, validator = _validate(path_or_text, palette, main_tree_id, allow_unknown)
    if any(d.severity == "error" for d in doc.diagnostics):
        raise TreeLoadError(doc.diagnostics, doc.source)
    assert doc.root is not None
    if validator.main_id is None:
        line, column = doc.at(doc.root)
        raise TreeLoadError([Diagnostic(line, column, validator.no_main or "no main tree")],
                            doc.source)
    main = validator.trees[validator.main_id]
    assign_default_names(validator.trees.values(), main)
    registry = validator.palette.node_registry(ctx, skip_aware=uses_skipping(doc.root))
    builder = Builder(registry, validator.trees, validator.models)
    try:
        root = builder.main(main)
    except BuildError as exc:
        line, column = doc.at(exc.elem)
        raise TreeLoadError([Diagnostic(line, column, str(exc), source=doc.origin(exc.elem))],
                            doc.source) from exc
    except Exception as exc:  # a constructor's or the blackboard's own error
        line, column = doc.at(main)
        raise TreeLoadError(
            [Diagnostic(line, column, f"building {shown(validator.main_id)} failed: {exc}")],
            doc.source,
        ) from exc
    names: set[str] = set()
    for node in root.iterate():
        if node.name in names:
            line, column = doc.at(main)
            raise TreeLoadError(
                [Diagnostic(line, column, f"duplicate node name {shown(node.name)}: give the "
                                          "nodes distinct name attributes")],
                doc.source,
            )
        names.add(node.name)
    _shorten_names(root)
    return root


def _shorten_names(root: py_trees.behaviour.Behaviour) -> None:
    """Drop the parent's name from each child's: py_trees' parser names nodes by their
    dotted path (``pour.pick_cup.Sequence.Grasp``); displays read better with the XML name,
    prefixed only by the SubTree instance it came from (``pick_cup.Sequence``)."""
    full = {node.id: node.name for node in root.iterate()}
    for node in root.iterate():
        parent = node.parent
        if parent is not None and node.name.startswith(full[parent.id] + "."):
            node.name = node.name[len(full[parent.id]) + 1 :]
