"""Node declarations from a separate ``<TreeNodesModel>`` file (``tree ... --models FILE``).

A BehaviorTree.CPP project that is not this one keeps its nodes' declarations in a models
file for Groot2 (Nav2's ``nav2_behavior_tree/nav2_tree_nodes.xml``, or what Groot2 exports):
``<root><TreeNodesModel><Action ID="Wait"><input_port name="wait_duration"/>...``. Giving that
file is how such a user says which nodes their trees mean, as registering them in BT.CPP's
factory would: each declared ``Action``/``Condition``/``Decorator``/``Control`` becomes an
opaque stand-in with the declared kind and ports (:func:`~.xml_forms.stand_in_class`; it ticks
FAILURE), and it takes the place of this project's registered leaf of the same ID (Nav2's
``Wait`` is not this project's ``Wait``). BT.CPP's built-in nodes are never replaced: BT.CPP
refuses to register another node under a built-in's ID.

The file is read through the same safe parser as tree files (:mod:`.xml_parse`: size cap,
DTDs and entities refused).
"""

from __future__ import annotations

import os
from collections.abc import Iterable

from glance_say_bt.trees.xml_forms import read_models, stand_in_class
from glance_say_bt.trees.xml_parse import parse, read_source, size_problem


def read_model_file(path: str | os.PathLike[str], builtins: Iterable[str] = ()
                    ) -> tuple[dict[str, type], list[str]]:
    """(tag -> stand-in class, notes) for the nodes ``path``'s ``<TreeNodesModel>`` declares;
    the notes name declarations of ``builtins`` that were left out (the built-in stays).
    Raises ``ValueError`` naming the file and line when it is not a models file (malformed
    XML, no ``<TreeNodesModel>``, a bad entry), ``OSError`` when it cannot be read."""
    source, content = read_source(path)
    too_big = size_problem(content)
    if too_big is not None:
        raise ValueError(f"{source}: {too_big}")
    doc = parse(source, content)
    errors = [d for d in doc.diagnostics if d.severity == "error"]
    if errors:
        raise ValueError(errors[0].format(source))
    assert doc.root is not None
    if doc.root.tag != "root" or doc.root.find("TreeNodesModel") is None:
        raise ValueError(f"{source}: not a models file: expected <root> holding a "
                         f"<TreeNodesModel>, found <{doc.root.tag}> without one")
    models, problems = read_models(doc.root)
    if problems:
        elem, problem = problems[0]
        raise ValueError(f"{source}:{doc.at(elem)[0]}: {problem}")
    builtin = set(builtins)
    nodes: dict[str, type] = {}
    kept: list[str] = []
    for tag, model in sorted(models.items()):
        if model.kind == "SubTree":
            continue  # a SubTree's model describes a tree of a tree file
        if tag in builtin:
            kept.append(tag)
            continue
        nodes[tag] = stand_in_class(tag, [], [], model, declared_by=source)
    notes = [f"{source}: declares BehaviorTree.CPP's built-in {', '.join(kept)}: the built-in "
             "is used"] if kept else []
    return nodes, notes
