"""The BehaviorTree.CPP v4 file forms the XML loader reads besides plain nodes, on the parsed
element tree, before it is validated and built.

* **Blackboard references**: a value is an entry reference when, stripped of spaces, it is
  ``{name}`` with no other brace (BT.CPP's ``isBlackboardPointer``; ``{ key }`` is ``key``);
  anything else is a literal, braces included (``x{a}y``, ``json:{"a": 1}`` stay text).
  ``{@key}`` names the root blackboard's entry, ``{=}`` on a ``<SubTree>`` port the parent's
  entry of the same name.
* **Node forms**: ``<Action ID="X" .../>`` (and ``Condition``/``Decorator``/``Control``)
  are read as ``<X .../>``.
* **``<include path="...">``** is merged by :mod:`.xml_parse` (relative to the including
  file, through the same safe parser, include cycles refused).
* **``<TreeNodesModel>``**: its ``<SubTree>`` port declarations (defaults, and mandatory ports
  without one, applied to every instance that does not remap them, as BT.CPP does) and its
  ``<Action>``/``<Condition>``/``<Decorator>``/``<Control>`` declarations (the ports of nodes
  this package does not know, for ``allow_unknown`` stand-ins).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import py_trees
from py_trees.common import Status
from py_trees.ports import PortInformation, PortsMixin

from glance_say_bt.primitives.ports import Port

NODE_KINDS = ("Action", "Condition", "Decorator", "Control")
"""BT.CPP's generic element names: ``<Action ID="X"/>`` is the node ``X``."""

_POINTER = re.compile(r"^\s*\{\s*([^{}]*?)\s*\}\s*$")


def pointer_name(value: str) -> str | None:
    """The entry a ``{name}`` value references (spaces around it trimmed), or None for a
    literal (which may hold braces: only a whole-value ``{...}`` with no other brace counts).
    An empty ``{}`` gives ``""``."""
    match = _POINTER.match(value)
    return None if match is None else match.group(1)


def pointer_problem(value: str, *, on_subtree: bool = False) -> str | None:
    """Why a ``{...}`` value is not a usable entry reference, or None (literals are fine)."""
    name = pointer_name(value)
    if name is None:
        return None
    if name == "":
        return "an empty blackboard reference {} (write {key}, or drop the braces)"
    if name == "=":
        if on_subtree:
            return None
        return "{=} only means something on a <SubTree> port (write {key})"
    bare = name[1:] if name.startswith("@") else name
    if not bare:
        return "a root blackboard reference needs a name after @ (write {@key})"
    if re.search(r"[\s/]", bare) or bare.startswith("@"):
        return (f"blackboard entry name {name!r} holds a space, a '/' or a second '@' "
                "(write {key} or {@key}; a value all in braces is an entry reference, as in "
                "BT.CPP: for JSON text write json:{...})")
    return None


@dataclass(frozen=True)
class ModelPort:
    """One port of a ``<TreeNodesModel>`` declaration."""

    name: str
    direction: Literal["input", "output", "inout"]
    default: str | None
    type_name: str = ""
    description: str = ""


@dataclass
class NodeModel:
    """A ``<TreeNodesModel>`` entry: ``<SubTree ID>`` or ``<Action ID>`` ... with its ports."""

    kind: str
    node_id: str
    ports: dict[str, ModelPort] = field(default_factory=dict)
    elem: ET.Element | None = None


def read_models(root: ET.Element) -> tuple[dict[str, NodeModel], list[tuple[ET.Element, str]]]:
    """(ID -> model, problems at elements) of every ``<TreeNodesModel>`` under ``root``."""
    models: dict[str, NodeModel] = {}
    problems: list[tuple[ET.Element, str]] = []
    for block in root.findall("TreeNodesModel"):
        for entry in block:
            node_id = entry.attrib.get("ID")
            if entry.tag not in (*NODE_KINDS, "SubTree"):
                problems.append((entry, f"unexpected <{entry.tag}> in <TreeNodesModel> "
                                        "(expected SubTree, Action, Condition, Decorator or "
                                        "Control)"))
                continue
            if not node_id:
                problems.append((entry, f"<{entry.tag}> in <TreeNodesModel> has no ID"))
                continue
            model = NodeModel(entry.tag, node_id, elem=entry)
            for port in entry:
                direction = {"input_port": "input", "output_port": "output",
                             "inout_port": "inout",  # Nav2's models file: bidirectional_port
                             "bidirectional_port": "inout"}.get(port.tag)
                name = port.attrib.get("name")
                if direction is None:
                    problems.append((port, f"unexpected <{port.tag}> in the model of "
                                           f"{node_id!r} (expected input_port, output_port "
                                           "or inout_port)"))
                elif not name:
                    problems.append((port, f"<{port.tag}> of {node_id!r} has no name"))
                else:
                    model.ports[name] = ModelPort(
                        name, direction, port.attrib.get("default"),  # type: ignore[arg-type]
                        port.attrib.get("type", ""), (port.text or "").strip())
            models[node_id] = model
    return models, problems


def normalize_node_forms(root: ET.Element) -> list[tuple[ET.Element, str]]:
    """Rewrite ``<Action ID="X" a="1"/>`` (any of :data:`NODE_KINDS`) under the trees to
    ``<X a="1"/>``, in place. Returns problems (a generic element without an ID)."""
    problems = []
    for tree in root.findall("BehaviorTree"):
        for elem in tree.iter():
            if elem.tag in NODE_KINDS:
                node_id = elem.attrib.get("ID")
                if not node_id:
                    problems.append((elem, f"<{elem.tag}> needs ID=\"...\" naming the node "
                                           f"(or write the node's own tag, e.g. <MyAction/>)"))
                    continue
                elem.tag = node_id
                del elem.attrib["ID"]
    return problems


# --------------------------------------------------------------------------------------------
# Stand-ins for unknown nodes
# --------------------------------------------------------------------------------------------

_ANY: Any = str | object


class _StandIn(PortsMixin, register=False):
    """What an unknown node becomes with ``allow_unknown``: its shape, its ports, no logic."""

    INPUT_PORTS: ClassVar[dict[str, PortInformation]] = {}
    OUTPUT_PORTS: ClassVar[dict[str, PortInformation]] = {}
    XML_CHILDREN: ClassVar[tuple[int, int | None]] = (0, 0)
    STAND_IN: ClassVar[bool] = True
    #: where the node is declared (a ``<TreeNodesModel>``); "" for one guessed from its use
    DECLARED_BY: ClassVar[str] = ""


class _StandInLeaf(_StandIn, py_trees.behaviour.Behaviour, register=False):
    def __init__(self, name: str = "", *, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or type(self).__name__,
                         behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        self.feedback_message = f"stand-in for the unknown node {type(self).__name__}"
        return Status.FAILURE


class _StandInDecorator(_StandIn, py_trees.decorators.Decorator, register=False):
    XML_CHILDREN = (1, 1)

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, *,
                 behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name, child=child, behaviour_class_name=behaviour_class_name)

    def update(self) -> Status:
        return self.decorated.status


class _StandInSequence(_StandIn, py_trees.composites.Sequence, register=False):
    XML_CHILDREN = (0, None)

    def __init__(self, name: str = "", children: list[py_trees.behaviour.Behaviour] | None = None,
                 *, behaviour_class_name: str | None = None) -> None:
        super().__init__(name=name or type(self).__name__, memory=True, children=children,
                         behaviour_class_name=behaviour_class_name)


def stand_in_class(tag: str, child_counts: Iterable[int], attributes: Iterable[str],
                   model: NodeModel | None = None, declared_by: str = "") -> type:
    """An opaque ``PortsMixin`` class for the unknown node ``tag``: a leaf (FAILURE when
    ticked), a pass-through decorator or a sequence, by the child counts it is used with (or
    its model's kind); its ports are the model's, else every attribute it is used with (any
    value, optional). ``declared_by`` names the model's file (see ``DECLARED_BY``)."""
    counts = list(child_counts) or [0]
    kind = model.kind if model is not None else None
    if kind == "Decorator" or (kind is None and min(counts) == max(counts) == 1):
        base: type = _StandInDecorator
    elif kind == "Control" or (kind is None and max(counts) > 0):
        base = _StandInSequence
    else:
        base = _StandInLeaf
    inputs: dict[str, PortInformation] = {}
    outputs: dict[str, PortInformation] = {}
    if model is not None:
        for port in model.ports.values():
            info = Port(_ANY, required=False, default_value=port.default,
                        description=port.description)
            (outputs if port.direction == "output" else inputs)[port.name] = info
    else:
        for attr in sorted(set(attributes)):
            inputs[attr] = Port(_ANY, required=False, description="stand-in port")
    namespace = {"INPUT_PORTS": inputs, "OUTPUT_PORTS": outputs, "__module__": __name__,
                 "DECLARED_BY": declared_by,
                 "__doc__": f"Opaque stand-in for the unknown node {tag!r}."}
    return type(tag, (base,), namespace, register=False)


def stand_ins(
    root: ET.Element, known: Mapping[str, Any] | Iterable[str], reserved: Iterable[str],
    models: Mapping[str, NodeModel],
) -> dict[str, type]:
    """tag -> :func:`stand_in_class` for every node tag under the trees that is neither in
    ``known`` nor ``reserved``."""
    known_tags = set(known) | set(reserved) | {"SubTree", "BehaviorTree"}
    counts: dict[str, list[int]] = {}
    attributes: dict[str, set[str]] = {}
    for tree in root.findall("BehaviorTree"):
        for elem in tree.iter():
            if elem is tree or elem.tag in known_tags:
                continue
            counts.setdefault(elem.tag, []).append(len(elem))
            attributes.setdefault(elem.tag, set()).update(
                a for a in elem.attrib if a != "name" and not a.startswith("_"))
    stand: dict[str, type] = {}
    for tag in counts:
        model = models.get(tag)
        if model is not None and model.kind == "SubTree":
            model = None  # a SubTree's model describes a tree, not this node
        stand[tag] = stand_in_class(tag, counts[tag], attributes[tag], model)
    return stand


def is_stand_in(cls: Any) -> bool:
    """Whether ``cls`` is one of :func:`stand_in_class`'s."""
    return isinstance(cls, type) and issubclass(cls, _StandIn)


def declared_nodes(
    models: Mapping[str, NodeModel], palette: Any, builtins: Iterable[str], *,
    replace_clashes: bool, declared_by: str = "the file's <TreeNodesModel>",
) -> tuple[dict[str, type], list[tuple[ET.Element | None, str, bool]]]:
    """Groot2's reading of a ``<TreeNodesModel>``: every ``Action``/``Condition``/
    ``Decorator``/``Control`` it declares that ``palette`` lacks is a node of the file, a
    stand-in with the declared kind and ports (it ticks FAILURE). A declaration of a
    registered leaf (not one of BT.CPP's ``builtins``, which no project re-registers) with a
    port that leaf does not take names another project's node of the same ID (Nav2's
    ``Wait``): with ``replace_clashes`` the declaration wins, else the clash is an error.

    Returns (tag -> stand-in class, [(element, message, is_error)]): one warning naming the
    declared stand-ins, and one message per clash."""
    stand: dict[str, type] = {}
    notes: list[tuple[ET.Element | None, str, bool]] = []
    builtin = set(builtins)
    for tag, model in sorted(models.items()):
        if model.kind == "SubTree":
            continue
        if tag not in palette:
            stand[tag] = stand_in_class(tag, [], [], model, declared_by)
            continue
        cls = palette[tag]
        if tag in builtin or is_stand_in(cls):
            continue
        extra = sorted(set(model.ports) - set(palette.attributes(tag)))
        if not extra:
            continue
        takes = ", ".join(palette.attributes(tag)) or "no ports"
        clash = (f"{declared_by} declares {tag!r} with port(s) {', '.join(extra)} that this "
                 f"project's registered {tag} ({cls.__module__}.{cls.__qualname__}, which takes "
                 f"{takes}) does not take: another project's node of the same ID")
        if replace_clashes:
            stand[tag] = stand_in_class(tag, [], [], model, declared_by)
            notes.append((model.elem, f"{clash}; checked as the declared node (a stand-in)",
                          False))
        else:
            notes.append((model.elem, f"{clash}: --allow-unknown checks it as the declared "
                                      "node, --plugin registers your own", True))
    fresh = sorted(t for t in stand if t not in palette)
    if fresh:
        first = models[fresh[0]].elem
        named = ", ".join(fresh[:12]) + (f" and {len(fresh) - 12} more" if len(fresh) > 12
                                         else "")
        notes.append((first, f"{len(fresh)} node(s) declared in {declared_by} are neither "
                             f"built in nor registered ({named}): checked against their "
                             "declarations as opaque stand-ins (they tick FAILURE)", False))
    return stand, notes
