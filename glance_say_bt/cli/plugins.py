"""A designer's own primitives and leaves in the CLI: plugins.

A plugin is a Python module (or a ``module:function``). Importing it registers its leaves
(every ``PortsMixin`` behaviour class it defines goes into py_trees' ports registry, which the
node palette reads); its ``register(registry)`` function, when it has one, adds primitives
to the :class:`~glance_say_bt.registry.PrimitiveRegistry` the command uses. Plugins come
from two places, both used by every command that reads the registry (``primitives``,
``parse``, ``listen``, ``tree validate|render|export``, ``demo``, ``live``, ``bench
language``):

* the entry-point group :data:`ENTRY_POINT_GROUP` of every installed distribution, e.g. in
  the designer's ``pyproject.toml``::

      [project.entry-points."glance_say_bt.plugins"]
      my_tasks = "my_tasks.glance"          # or "my_tasks.glance:register"

* ``--plugin MODULE`` (repeatable), for a module on ``sys.path`` that is not installed.

What a plugin names wins over this project's own: its leaf ``Wait`` is the ``Wait`` of the
palette (:func:`plugin_palette`), as registering one's own nodes in BT.CPP's factory is how
its user says what a tree's IDs mean. The tree commands' ``--models FILE`` does the same
from a ``<TreeNodesModel>`` file (another project's declarations, e.g. Nav2's).

A plugin that cannot be imported, or whose ``register`` raises, is a ``ValueError`` naming
it (the CLI prints it and exits 2).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import types
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from glance_say_bt.registry import PrimitiveRegistry
    from glance_say_bt.trees.xml_loader import NodePalette

ENTRY_POINT_GROUP = "glance_say_bt.plugins"

_LOADED: dict[str, Plugin] = {}


@dataclass(frozen=True)
class Plugin:
    """A loaded plugin: where it came from, its ``register(registry)``, if any, and the
    leaves its module registered (tag -> class)."""

    name: str
    origin: str  # "entry point <dist>" or "--plugin"
    register: Callable[[Any], None] | None
    leaves: dict[str, type] = field(default_factory=dict)


def _leaves_of(module_name: str) -> dict[str, type]:
    """The ports registry's classes defined in ``module_name`` or below it: a plugin's own
    leaves, found whatever was imported first (py_trees' registry is process-wide and its
    last registration of a tag wins, so it alone cannot say whose ``Wait`` a tag is)."""
    from py_trees.ports import get_ports_registry

    return {tag: cls for tag, cls in get_ports_registry().items()
            if cls.__module__ == module_name or cls.__module__.startswith(module_name + ".")}


def _resolve(obj: Any, name: str, origin: str) -> Plugin:
    module_name = name.partition(":")[0]
    if isinstance(obj, types.ModuleType):
        register = getattr(obj, "register", None)
        return Plugin(name, origin, register if callable(register) else None,
                      _leaves_of(obj.__name__))
    if callable(obj):
        return Plugin(name, origin, obj, _leaves_of(module_name))
    raise ValueError(f"plugin {name!r} ({origin}) is neither a module nor a callable: {obj!r}")


def _import(spec: str, origin: str) -> Plugin:
    if spec in _LOADED:
        return _LOADED[spec]
    module_name, _, attr = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
        obj = getattr(module, attr) if attr else module
    except ImportError as exc:
        raise ValueError(f"plugin {spec!r} ({origin}): cannot import it: {exc}") from None
    except AttributeError:
        raise ValueError(f"plugin {spec!r} ({origin}): {module_name} has no {attr!r}") from None
    plugin = _resolve(obj, spec, origin)
    _LOADED[spec] = plugin
    return plugin


def entry_point_plugins() -> list[Plugin]:
    """The plugins of every installed distribution's :data:`ENTRY_POINT_GROUP`, imported."""
    plugins = []
    for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP),
                     key=lambda e: e.name):
        dist = getattr(ep.dist, "name", None) or "?"
        key = f"{ep.value}"
        if key in _LOADED:
            plugins.append(_LOADED[key])
            continue
        origin = f"entry point {ep.name!r} of {dist}"
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin is the designer's input: name it
            raise ValueError(f"plugin {ep.value!r} ({origin}): cannot load it: {exc}") from None
        _LOADED[key] = _resolve(obj, ep.value, origin)
        plugins.append(_LOADED[key])
    return plugins


def load_plugins(modules: Iterable[str] = ()) -> list[Plugin]:
    """The entry-point plugins, then ``modules`` (``--plugin``), imported once per process."""
    return [*entry_point_plugins(), *(_import(m, "--plugin") for m in modules)]


def apply_plugins(registry: PrimitiveRegistry, plugins: Sequence[Plugin]) -> PrimitiveRegistry:
    """Let each plugin's ``register`` add its primitives to ``registry``; returns it."""
    for plugin in plugins:
        if plugin.register is None:
            continue
        try:
            plugin.register(registry)
        except Exception as exc:  # a designer's code: its error, named, is bad input
            raise ValueError(f"plugin {plugin.name!r} ({plugin.origin}): register() failed: "
                             f"{type(exc).__name__}: {exc}") from exc
    return registry


def plugin_registry(modules: Iterable[str] = ()) -> PrimitiveRegistry:
    """The built-in primitives plus every plugin's."""
    from glance_say_bt.primitives.library import builtin_registry

    return apply_plugins(builtin_registry(), load_plugins(modules))


def plugin_palette(modules: Iterable[str] = (), *, builtins_only: bool = False,
                   models: Iterable[str | Path] = (),
                   base: Callable[[], NodePalette] | None = None,
                   notes: list[str] | None = None) -> NodePalette:
    """The node palette once the plugins are imported: ``base()`` (default: this package's
    :func:`~glance_say_bt.trees.xml_loader.default_palette`; with ``builtins_only``,
    BehaviorTree.CPP's built-in nodes only, none of this project's leaves), then every
    plugin's leaves, then the nodes the ``models`` files declare
    (:func:`~glance_say_bt.trees.xml_models.read_model_file`). What the designer names wins:
    a plugin's or a models file's ``Wait`` replaces this project's ``Wait``, as registering
    one's own nodes in BT.CPP's factory does; ``notes`` gets what the CLI should warn about
    (a models file's declarations of built-ins, left out). Raises ``ValueError`` for a bad
    models file."""
    from glance_say_bt.trees.xml_loader import BUILTIN_TAGS, NodePalette, default_palette
    from glance_say_bt.trees.xml_models import read_model_file

    plugins = load_plugins(modules)
    if builtins_only:
        palette = NodePalette.from_registry(include_registry=False)
    else:
        palette = base() if base is not None else default_palette()
    extra: dict[str, type] = {}
    for plugin in plugins:
        extra.update(plugin.leaves)
    for path in models:
        try:
            declared, kept = read_model_file(path, BUILTIN_TAGS)
        except OSError as exc:
            raise ValueError(f"--models {path}: cannot read it: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"--models {exc}") from None
        extra.update(declared)
        if notes is not None:
            notes.extend(kept)
    return palette.with_nodes(extra) if extra else palette


def add_models_option(parser: argparse.ArgumentParser) -> None:
    """``--models FILE`` (repeatable) on a tree command: another project's node models."""
    parser.add_argument(
        "--models", action="append", default=[], metavar="FILE", type=Path,
        help="a <TreeNodesModel> file (Groot2's, or e.g. Nav2's nav2_tree_nodes.xml): its "
        "nodes are checked as declared (opaque stand-ins that tick FAILURE) and replace "
        "this project's leaves of the same IDs; BehaviorTree.CPP's built-ins stay",
    )


def add_plugin_option(parser: argparse.ArgumentParser) -> None:
    """``--plugin MODULE`` (repeatable) on a command that uses the registry."""
    parser.add_argument(
        "--plugin", action="append", default=[], metavar="MODULE",
        help="import MODULE (or MODULE:FUNCTION) first: its leaves join the node palette and "
        f"its register(registry) adds primitives; installed '{ENTRY_POINT_GROUP}' entry "
        "points are always loaded",
    )
