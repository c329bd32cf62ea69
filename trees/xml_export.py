"""Write trees as BehaviorTree.CPP v4 XML with a complete ``<TreeNodesModel>``, for Groot2.

Groot2 draws a tree file's nodes from the file's ``<TreeNodesModel>``: each node that is not
one of BT.CPP's built-ins must be declared there (``<Action ID>``, ``<Condition ID>``,
``<Decorator ID>``, ``<Control ID>``) with its ports (``input_port``/``output_port``/
``inout_port``, ``type``, ``default``, the description as text), or Groot2 shows it as
unknown and cannot edit its ports. Two sources:

* :func:`export_document` — a tree file, as this loader reads it: ``<include>``\\ d trees
  merged in, ``<Action ID="X">`` spellings written ``<X>``, ``main_tree_to_execute`` set,
  the file's ``<SubTree>`` models kept, and a model for every non-built-in node of the
  palette (the registered leaves), so Groot2 offers them all. Validating and loading the
  output gives the tree the file gives.
* :func:`export_root` — an already built py_trees tree (the project's root tree): its
  composites as BT.CPP's controls (memory: ``Sequence``/``Fallback``; without:
  ``Reactive*``), ``PortsMixin`` leaves with their wired ports, every other class under its
  own name, declared in the model (a leaf as an Action, a decorator or a composite by kind).
  Such classes are Python objects built with arguments XML cannot give: the file loads back
  with ``allow_unknown`` (stand-ins shaped by the model), for a look in Groot2.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable

import py_trees
from py_trees.ports import CONST_PREFIX, PortsMixin

from glance_say_bt.trees.btcpp import btcpp_palette, port_specs
from glance_say_bt.trees.xml_forms import is_stand_in
from glance_say_bt.trees.xml_loader import NodePalette, TreeLoadError, validate_document
from glance_say_bt.trees.xml_nodes import CONTROL_NODES

BUILTINS = frozenset(CONTROL_NODES) | frozenset(btcpp_palette())
"""Tags Groot2 knows without a model (BT.CPP's built-in nodes)."""


def node_kind(cls: type) -> str:
    """``Decorator``, ``Control``, ``Condition`` (a leaf named like a check) or ``Action``."""
    if issubclass(cls, py_trees.decorators.Decorator):
        return "Decorator"
    if issubclass(cls, py_trees.composites.Composite):
        return "Control"
    declared = getattr(cls, "BTCPP_KIND", None)
    if declared in ("Action", "Condition"):
        return str(declared)
    name = cls.__name__
    return "Condition" if name.startswith(("Is", "Has", "Can")) or "Condition" in name \
        else "Action"


def model_entry(tag: str, cls: type) -> ET.Element:
    """The ``<TreeNodesModel>`` declaration of the node ``tag`` (class ``cls``)."""
    entry = ET.Element(node_kind(cls), ID=tag)
    if isinstance(cls, type) and issubclass(cls, PortsMixin):
        for spec in port_specs(tag, cls):
            port = ET.SubElement(entry, f"{spec.direction}_port", name=spec.name,
                                 type=spec.type_name)
            if spec.default is not None:
                port.set("default", _text(spec.default))
            if spec.description:
                port.text = spec.description
    return entry


def tree_nodes_model(nodes: Iterable[tuple[str, type]]) -> ET.Element:
    """A ``<TreeNodesModel>`` declaring ``nodes`` (tag, class), BT.CPP's built-ins left out."""
    model = ET.Element("TreeNodesModel")
    seen: set[str] = set()
    for tag, cls in sorted(nodes, key=lambda item: item[0]):
        if tag in BUILTINS or tag in seen:
            continue
        seen.add(tag)
        model.append(model_entry(tag, cls))
    return model


def _text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return ";".join(_text(v) for v in value)
    return str(value)


def _serialise(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="unicode") + "\n"


def export_document(
    path_or_text: str | os.PathLike[str],
    *,
    palette: NodePalette,
    main_tree_id: str | None = None,
    allow_unknown: bool = False,
) -> str:
    """The tree file as BT.CPP v4 XML with a full ``<TreeNodesModel>`` (see the module).
    Raises :class:`~glance_say_bt.trees.xml_loader.TreeLoadError` when it does not
    validate, ``OSError`` when it cannot be read."""
    doc, validator = validate_document(path_or_text, palette, main_tree_id, allow_unknown)
    if any(d.severity == "error" for d in doc.diagnostics) or doc.root is None:
        raise TreeLoadError(doc.diagnostics, doc.source)
    out = ET.Element("root", BTCPP_format="4")
    if validator.main_id is not None:
        out.set("main_tree_to_execute", validator.main_id)
    model = tree_nodes_model(
        [(t, palette[t]) for t in palette if not is_stand_in(palette[t])]
        + [(t, validator.palette[t]) for t in validator.palette
           if not is_stand_in(validator.palette[t])])
    for tag in sorted(validator.palette):
        cls = validator.palette[tag]
        declared = validator.models.get(tag)
        if is_stand_in(cls) and declared is not None and declared.elem is not None:
            model.append(declared.elem)  # an unknown node: its own declaration, as given
        elif is_stand_in(cls):
            model.append(model_entry(tag, cls))
    for _, declared in sorted(validator.models.items()):
        if declared.kind == "SubTree" and declared.elem is not None:
            model.append(declared.elem)
    # one order, by ID (SubTrees last), whatever was declared where: the export of an
    # export is the same file
    model[:] = sorted(model, key=lambda e: (e.tag == "SubTree", e.attrib.get("ID", "")))
    for tree in validator.trees.values():
        out.append(tree)
    out.append(model)
    return _serialise(out)


# --------------------------------------------------------------------------------------------
# From a built tree
# --------------------------------------------------------------------------------------------


def _control_tag(node: py_trees.behaviour.Behaviour) -> tuple[str, dict[str, str]] | None:
    """BT.CPP's tag and attributes for a py_trees composite or decorator of its own kind."""
    cls = type(node)
    if cls in (py_trees.composites.Sequence, CONTROL_NODES["Sequence"],
               CONTROL_NODES["ReactiveSequence"]):
        return ("Sequence" if node.memory else "ReactiveSequence"), {}  # type: ignore[attr-defined]
    if cls in (py_trees.composites.Selector, CONTROL_NODES["Fallback"],
               CONTROL_NODES["ReactiveFallback"]):
        return ("Fallback" if node.memory else "ReactiveFallback"), {}  # type: ignore[attr-defined]
    if cls in (py_trees.composites.Parallel, CONTROL_NODES["Parallel"]):
        policy = node.policy  # type: ignore[attr-defined]
        n = len(node.children)
        if isinstance(policy, py_trees.common.ParallelPolicy.SuccessOnOne):
            return "Parallel", {"success_count": "1", "failure_count": str(max(n, 1))}
        counts = (getattr(node, "success_count", -1), getattr(node, "failure_count", 1))
        return "Parallel", {"success_count": str(counts[0]), "failure_count": str(counts[1])}
    if cls in (py_trees.decorators.Inverter, CONTROL_NODES["Inverter"]):
        return "Inverter", {}
    return None


def _port_attributes(node: PortsMixin) -> dict[str, str]:
    """A built ``PortsMixin`` node's ports as XML attributes: ``{key}`` for an entry of the
    root namespace (``{@key}`` for one deeper), the literal for a constant."""
    attributes: dict[str, str] = {}
    for port in {**node.input_ports(), **node.output_ports()}:
        key = node._get_blackboard_key(port)
        if str(node.id) in key:  # the node's own storage: a literal, or nothing wired
            value = py_trees.blackboard.Blackboard.storage.get(key)
            if key.endswith("__const") and value is not None:
                attributes[port] = _text(value)
        elif CONST_PREFIX not in key:
            attributes[port] = "{" + key.lstrip("/") + "}"
    return attributes


def export_root(root: py_trees.behaviour.Behaviour, *, palette: NodePalette) -> str:
    """A built tree as one ``<BehaviorTree ID="MainTree">`` with a full ``<TreeNodesModel>``
    (the palette's non-built-in nodes and every class the tree uses; see the module)."""
    used: dict[str, type] = {}

    def element(node: py_trees.behaviour.Behaviour) -> ET.Element:
        control = _control_tag(node)
        if control is not None:
            tag, attributes = control
        else:
            tag = (node.behaviour_class_name if isinstance(node, PortsMixin)
                   else type(node).__name__)
            attributes = _port_attributes(node) if isinstance(node, PortsMixin) else {}
            used[tag] = palette[tag] if tag in palette else type(node)
        conditions = getattr(node, "btcpp_conditions", None)
        if conditions is not None:  # _skipIf ... as written
            attributes.update({a: script.source for a, script in conditions.scripts.items()})
        elem = ET.Element(tag, name=node.name, **attributes)
        for child in node.children:
            elem.append(element(child))
        return elem

    out = ET.Element("root", BTCPP_format="4", main_tree_to_execute="MainTree")
    tree = ET.SubElement(out, "BehaviorTree", ID="MainTree")
    tree.append(element(root))
    out.append(tree_nodes_model([*((t, palette[t]) for t in palette), *used.items()]))
    return _serialise(out)
