"""The ``glance-say primitives`` and ``glance-say tree validate|render|export`` commands.

``cmd_*`` functions do the work and return the exit code; ``add_*_subcommand(s)`` add the
argparse parsers, each with ``handler(args, console) -> int`` set as a default, and
:func:`add_parsers` adds both, so the CLI wires the group with one call and dispatches with
``args.handler(args, console)``.
"""

from __future__ import annotations

import argparse
import functools
import inspect
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table
from rich.text import Text

from glance_say_bt.cli.common import check_output_file, print_verbatim
from glance_say_bt.cli.plugins import (
    ENTRY_POINT_GROUP,
    add_models_option,
    add_plugin_option,
    apply_plugins,
    load_plugins,
    plugin_palette,
)

# The tree machinery (py_trees, the palette, the primitives) is imported where a command
# runs, not here: every `glance-say` start builds this module's parsers, and `parse` or
# `listen` must not pay for the trees (issue 23's cold-start budget).
RENDER_SUFFIXES = (".txt", ".dot", ".svg")  # trees.render.SUFFIXES (tests/test_cli.py)

if TYPE_CHECKING:
    import py_trees

    from glance_say_bt.primitives.context import PrimitiveContext
    from glance_say_bt.registry import PrimitiveRegistry
    from glance_say_bt.trees.xml_loader import NodePalette

RootBuilder = Callable[[], "py_trees.behaviour.Behaviour"]
PaletteFactory = Callable[[], "NodePalette"]


def _format_param(param: Any) -> str:
    text = f"{param.name}: {getattr(param.type, '__name__', str(param.type))}"
    if not param.required:
        text += f" = {param.default!r}"
    return text


#: the end of a sentence: a full stop, then a space or the end (not "e.g." inside a word run)
_SENTENCE_END = re.compile(r"(?<=[.!?])(?=\s+[A-Z(`]|$)")


#: a reST cross-reference, ``:meth:`~pkg.Name```: shown as its target
_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")


def describe_primitive(spec: Any) -> str:
    """The first sentence of what the primitive does: its ``description`` when given, else
    the first paragraph of its factory's docstring, whole lines joined (the registry keeps
    the docstring's first line only, which often stops mid-sentence)."""
    doc = inspect.getdoc(spec.factory) or ""
    first_line = doc.split("\n", 1)[0].strip()
    if spec.description and spec.description.strip() != first_line:
        return str(spec.description)  # set on purpose at registration: shown as given
    paragraph = " ".join(doc.split("\n\n", 1)[0].split())
    paragraph = _ROLE.sub(r"\1", paragraph).replace("``", "")  # reST markup, for a terminal
    if not paragraph:
        return str(spec.description)
    depth, end = 0, len(paragraph)
    for i, ch in enumerate(paragraph):  # the first sentence end outside brackets
        depth += (ch in "([") - (ch in ")]")
        if depth == 0 and ch in ".!?" and _SENTENCE_END.match(paragraph, i + 1):
            end = i + 1
            break
    return paragraph[:end]


def cmd_primitives(registry: PrimitiveRegistry, console: Console) -> int:
    """Print the primitives with their ports (type, default), pre/postconditions and phrases."""
    if len(registry) == 0:
        print_verbatim(console, "no primitives registered")
        return 0
    table = Table(title=f"{len(registry)} primitives", show_lines=True)
    for column in ("primitive", "ports", "pre", "post", "phrases"):
        table.add_column(column, overflow="fold")
    for spec in sorted(registry, key=lambda s: s.name):
        summary = describe_primitive(spec)
        name = f"{spec.name}\n{summary}" if summary else spec.name
        cells = (
            name,
            "\n".join(_format_param(p) for p in spec.params) or "-",
            "\n".join(spec.pre) or "-",
            "\n".join(spec.post) or "-",
            "\n".join(spec.phrases) or "-",
        )
        table.add_row(*(Text(cell) for cell in cells))  # verbatim: no rich markup
    console.print(table)
    return 0


def cmd_tree_validate(
    paths: str | Path | Sequence[str | Path],
    console: Console,
    *,
    palette: NodePalette | None = None,
    main_tree_id: str | None = None,
    allow_unknown: bool = False,
) -> int:
    """Print each file's diagnostics as ``path:line: message`` and a verdict line per file;
    0 when all are valid, 1 when any is not, 2 when a file cannot be read (bad input, as
    every command answers it)."""
    from glance_say_bt.trees.xml_loader import default_palette

    palette = palette if palette is not None else default_palette()
    files = [paths] if isinstance(paths, str | Path) else list(paths)
    worst = 0
    for path in files:
        worst = max(worst, _validate_one(path, console, palette, main_tree_id, allow_unknown))
    return worst


def _validate_one(path: str | Path, console: Console, palette: NodePalette,
                  main_tree_id: str | None, allow_unknown: bool) -> int:
    from glance_say_bt.trees.xml_loader import validate_tree

    try:
        diagnostics = validate_tree(path, palette=palette, main_tree_id=main_tree_id,
                                    allow_unknown=allow_unknown)
    except OSError as exc:
        print_verbatim(console, f"{path}: cannot read: {exc}", style="bold red")
        return 2
    for d in diagnostics:
        style = "red" if d.severity == "error" else "yellow"
        print_verbatim(console, d.format(str(path)), style=style)
    errors = sum(d.severity == "error" for d in diagnostics)
    if errors:
        plural = "s" if errors != 1 else ""
        print_verbatim(console, f"{path}: {errors} error{plural}", style="bold red")
        return 1
    print_verbatim(console, f"{path}: valid", style="bold green")
    return 0


def cmd_tree_render(
    path_or_none: str | Path | None,
    root_builder: RootBuilder | None,
    out_path: str | Path,
    console: Console,
    *,
    palette: NodePalette | None = None,
    ctx: PrimitiveContext | None = None,
    main_tree_id: str | None = None,
    allow_unknown: bool = False,
) -> int:
    """Render a tree file (or, with ``path_or_none=None``, the tree ``root_builder`` builds)
    to ``out_path`` (.txt, .dot or .svg); 0 on success, 2 when the tree file or ``out_path``
    is bad (checked before the tree is built), 1 when rendering fails (no Graphviz)."""
    from glance_say_bt.trees.render import SUFFIXES, render_tree
    from glance_say_bt.trees.xml_loader import TreeLoadError, default_palette, load_tree

    try:
        check_output_file(Path(out_path), "-o", SUFFIXES)
    except ValueError as exc:
        print_verbatim(console, f"error: {exc}", style="bold red")
        return 2
    if path_or_none is not None:
        palette = palette if palette is not None else default_palette()
        try:
            root = load_tree(path_or_none, palette=palette, ctx=ctx, main_tree_id=main_tree_id,
                             allow_unknown=allow_unknown)
        except TreeLoadError as exc:
            for d in exc.diagnostics:
                print_verbatim(console, d.format(exc.source), style="red")
            return 2
        except OSError as exc:
            print_verbatim(console, f"{path_or_none}: cannot read: {exc}", style="bold red")
            return 2
    elif root_builder is not None:
        root = root_builder()
    else:
        print_verbatim(console, "no built-in root tree is available to render", style="bold red")
        return 1
    try:
        Path(out_path).parent.mkdir(parents=True, exist_ok=True)
        written = render_tree(root, out_path)
    except ValueError as exc:
        print_verbatim(console, f"error: {exc}", style="bold red")
        return 2
    except (RuntimeError, OSError) as exc:
        print_verbatim(console, f"error: {exc}", style="bold red")
        return 1
    print_verbatim(console, f"wrote {written}")
    return 0


def cmd_tree_export(
    path_or_none: str | Path | None,
    root_builder: RootBuilder | None,
    out_path: str | Path,
    console: Console,
    *,
    palette: NodePalette | None = None,
    main_tree_id: str | None = None,
    allow_unknown: bool = False,
) -> int:
    """Write a tree file (or, with ``path_or_none=None``, the tree ``root_builder`` builds)
    as BehaviorTree.CPP v4 XML with a full ``<TreeNodesModel>`` for Groot2 (see
    :mod:`glance_say_bt.trees.xml_export`); 0 on success, 2 when the tree file or ``out_path``
    is bad, 1 when there is no built-in tree to export."""
    from glance_say_bt.trees.xml_export import export_document, export_root
    from glance_say_bt.trees.xml_loader import TreeLoadError, default_palette

    try:
        check_output_file(Path(out_path), "-o")
    except ValueError as exc:
        print_verbatim(console, f"error: {exc}", style="bold red")
        return 2
    palette = palette if palette is not None else default_palette()
    if path_or_none is not None:
        try:
            text = export_document(path_or_none, palette=palette, main_tree_id=main_tree_id,
                                   allow_unknown=allow_unknown)
        except TreeLoadError as exc:
            for d in exc.diagnostics:
                if d.severity == "error":
                    print_verbatim(console, d.format(exc.source), style="red")
            return 2
        except OSError as exc:
            print_verbatim(console, f"{path_or_none}: cannot read: {exc}", style="bold red")
            return 2
    elif root_builder is not None:
        text = export_root(root_builder(), palette=palette)
    else:
        print_verbatim(console, "no built-in root tree is available to export", style="bold red")
        return 1
    Path(out_path).parent.mkdir(parents=True, exist_ok=True)
    Path(out_path).write_text(text, encoding="utf-8")
    print_verbatim(console, f"wrote {out_path}")
    return 0


# --------------------------------------------------------------------------------------------
# argparse wiring
# --------------------------------------------------------------------------------------------


def _default_registry() -> PrimitiveRegistry:
    """The built-in primitives, registered here, explicitly."""
    from glance_say_bt.primitives.library import builtin_registry

    return builtin_registry()


def _handle_primitives(
    args: argparse.Namespace, console: Console, *, registry_factory: Callable[[], Any]
) -> int:
    registry = apply_plugins(registry_factory(), load_plugins(args.plugin))
    return cmd_primitives(registry, console)


def _palette(args: argparse.Namespace, palette_factory: PaletteFactory | None,
             console: Console | None = None) -> NodePalette:
    """The palette a tree command checks against: the injected one (else the default one)
    after the plugins (``--plugin`` and the entry points) are imported, their leaves and the
    ``--models`` files' nodes on top (:func:`~glance_say_bt.cli.plugins.plugin_palette`)."""
    notes: list[str] = []
    palette = plugin_palette(args.plugin, builtins_only=getattr(args, "builtins_only", False),
                             models=getattr(args, "models", ()), base=palette_factory,
                             notes=notes)
    for note in notes:
        if console is not None:
            print_verbatim(console, f"warning: {note}", style="yellow")
    return palette


def _handle_validate(
    args: argparse.Namespace, console: Console, *, palette_factory: PaletteFactory | None
) -> int:
    return cmd_tree_validate(args.files, console, palette=_palette(args, palette_factory, console),
                             main_tree_id=args.main_tree, allow_unknown=args.allow_unknown)


def _handle_render(
    args: argparse.Namespace,
    console: Console,
    *,
    root_builder: RootBuilder | None,
    palette_factory: PaletteFactory | None,
) -> int:
    palette = _palette(args, palette_factory, console)  # a bad --plugin/--models: exit 2
    if args.root:
        if root_builder is None:
            print_verbatim(console, "--root: no built-in root tree is wired in", style="bold red")
            return 1
        return cmd_tree_render(None, root_builder, args.out, console)
    from glance_say_bt.clock import FakeClock

    # built only to be drawn: Sleep, Timeout and Delay need a clock to be built, a still one
    drawing = SimpleNamespace(clock=FakeClock())
    return cmd_tree_render(args.file, None, args.out, console,
                           palette=palette, ctx=drawing,  # type: ignore[arg-type]
                           main_tree_id=args.main_tree, allow_unknown=args.allow_unknown)


def _handle_export(
    args: argparse.Namespace,
    console: Console,
    *,
    root_builder: RootBuilder | None,
    palette_factory: PaletteFactory | None,
) -> int:
    palette = _palette(args, palette_factory, console)
    if args.root:
        if root_builder is None:
            print_verbatim(console, "--root: no built-in root tree is wired in", style="bold red")
            return 1
        return cmd_tree_export(None, root_builder, args.out, console, palette=palette)
    return cmd_tree_export(args.file, None, args.out, console, palette=palette,
                           main_tree_id=args.main_tree, allow_unknown=args.allow_unknown)


def add_primitives_subcommand(
    subparsers: Any, *, registry_factory: Callable[[], PrimitiveRegistry] | None = None
) -> argparse.ArgumentParser:
    """Add ``primitives``: list the primitive registry (``registry_factory`` gives it;
    default: the built-in primitives), with the plugins' primitives added."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "primitives",
        help="list the primitives: ports with types and defaults, pre/postconditions, phrases",
        description="Lists every registered primitive: its ports (name: type = default), "
        "the topology preconditions it needs, the postconditions it achieves, and example "
        "phrases that command it. A designer's own come from plugins (--plugin, or the "
        f"'{ENTRY_POINT_GROUP}' entry points).",
    )
    add_plugin_option(parser)
    parser.set_defaults(
        handler=functools.partial(
            _handle_primitives, registry_factory=registry_factory or _default_registry
        )
    )
    return parser


def _add_tree_options(parser: argparse.ArgumentParser, *, unknown: bool = True) -> None:
    parser.add_argument("--main-tree", metavar="ID", default=None,
                        help="the BehaviorTree to load (overrides main_tree_to_execute)")
    if unknown:
        parser.add_argument(
            "--allow-unknown", action="store_true",
            help="treat node IDs that are neither built in nor registered as opaque stand-ins "
            "(a leaf, a decorator or a sequence by child count; warned once per ID) and check "
            "everything else: to lint a tree written for another project",
        )
        parser.add_argument(
            "--builtins-only", action="store_true",
            help="check against BehaviorTree.CPP's built-in nodes (and the plugins' and "
            "--models' nodes) only, not this project's registered leaves",
        )
    add_plugin_option(parser)
    add_models_option(parser)


def add_tree_subcommands(
    subparsers: Any,
    *,
    root_builder: RootBuilder | None = None,
    palette_factory: PaletteFactory | None = None,
) -> argparse.ArgumentParser:
    """Add ``tree validate FILE...``, ``tree render FILE|--root -o OUT`` and ``tree export
    FILE|--root -o OUT.xml``; ``root_builder`` builds the tree ``--root`` uses,
    ``palette_factory`` the node palette tree files are checked against (default:
    :func:`~glance_say_bt.trees.xml_loader.default_palette` after the plugins)."""
    tree: argparse.ArgumentParser = subparsers.add_parser(
        "tree",
        help="check, draw and export BehaviorTree.CPP v4 XML tree files",
        description="Behaviour trees as BehaviorTree.CPP v4 XML (<root BTCPP_format=\"4\">): "
        "validate them against the node palette, render them, or export them for Groot2.",
    )
    tree_sub = tree.add_subparsers(dest="tree_command", metavar="ACTION", required=True)

    validate = tree_sub.add_parser(
        "validate",
        help="check tree files; prints FILE:LINE: problem and a verdict per file",
        description="Checks XML syntax (DTDs and entities refused), the BT.CPP v4 root, "
        "BehaviorTree IDs and main_tree_to_execute, includes, unknown nodes, SubTree IDs, "
        "remaps and cycles, missing, unknown and mistyped ports, scripts, and child counts. "
        "Exit 0 when all are valid, 1 when any is not, 2 when a file cannot be read.",
    )
    validate.add_argument("files", metavar="FILE", type=Path, nargs="+",
                          help="the XML tree files")
    _add_tree_options(validate)
    validate.set_defaults(
        handler=functools.partial(_handle_validate, palette_factory=palette_factory)
    )

    for action, what, suffixes in (
        ("render", "draw a tree file, or the built-in root tree, as .txt, .dot or .svg",
         ", ".join(RENDER_SUFFIXES)),
        ("export", "write a tree file, or the built-in root tree, as BT.CPP v4 XML with a "
         "full <TreeNodesModel> for Groot2", ".xml"),
    ):
        sub = tree_sub.add_parser(action, help=what, description=what[0].upper() + what[1:]
                                  + ".")
        which = sub.add_mutually_exclusive_group(required=True)
        which.add_argument("file", metavar="FILE", type=Path, nargs="?", help="the XML tree file")
        which.add_argument("--root", action="store_true", help=f"{action} the built-in root tree")
        sub.add_argument("-o", "--out", type=Path, required=True, metavar="OUT",
                         help=f"output file ({suffixes})")
        _add_tree_options(sub)
        handler = _handle_render if action == "render" else _handle_export
        sub.set_defaults(handler=functools.partial(
            handler, root_builder=root_builder, palette_factory=palette_factory))
    return tree


def add_parsers(subparsers: Any, *, root_builder: RootBuilder | None = None) -> None:
    """Add ``primitives`` and ``tree`` (``tree render|export --root`` use what ``root_builder``
    builds) to the top-level subparsers, with the built-in registry and palette."""
    add_primitives_subcommand(subparsers)
    add_tree_subcommands(subparsers, root_builder=root_builder)
