"""``localbt export``, ``tick`` and ``validate``: the tree formats on the command line.

TREE is a ``tree.json`` (``localbt.tree/1``) or a BehaviorTree.CPP XML file (v3 or v4), told apart
by extension, else by content.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from localbt.construction.palette import load_palette
from localbt.construction.skills import unbound_steps
from localbt.errors import UsageError
from localbt.files import atomic_write_bytes, atomic_write_text, read_text_file
from localbt.formats.dispatch import render
from localbt.formats.ticking import ENGINES
from localbt.formats.ticking import tick as run_tick
from localbt.formats.treejson import TREE_FILE, looks_like_xml, read_tree
from localbt.tree import depth, walk

FORMATS = ("json", "xml", "txt", "ascii", "dot", "svg", "png")
_BY_SUFFIX = {".json": "json", ".xml": "xml", ".txt": "txt", ".dot": "dot", ".gv": "dot",
              ".svg": "svg", ".png": "png"}


@click.command("export")
@click.argument("tree_path", metavar="TREE", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--to", "fmt", type=click.Choice(FORMATS), default=None,
              help="Output format (default: from the -o file's extension).")
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Write here (atomically) instead of standard output.")
@click.option("--portable", is_flag=True,
              help="xml: map custom nodes to built-ins so a stock BehaviorTree.CPP loads the file.")
def export(tree_path: Path, fmt: str | None, output: Path | None, portable: bool) -> None:
    """Write TREE as json, xml (BehaviorTree.CPP v4), txt (Phase-Step), ascii, dot, svg or png."""
    if fmt is None:
        fmt = _BY_SUFFIX.get(output.suffix.lower()) if output is not None else None
        if fmt is None:
            raise UsageError("say which format with --to (json, xml, txt, ascii, dot, svg, png)")
    if portable and fmt != "xml":
        raise UsageError("--portable only applies to --to xml")
    result = render(read_tree(tree_path), fmt, portable=portable)
    if output is not None:
        if isinstance(result, bytes):
            atomic_write_bytes(output, result)
        else:
            atomic_write_text(output, result)
        return
    if isinstance(result, bytes):
        if sys.stdout.isatty():
            raise UsageError(f"{fmt} is binary: write it to a file with -o FILE")
        click.get_binary_stream("stdout").write(result)
    else:
        click.echo(result, nl=False)


@click.command("tick")
@click.argument("tree_path", metavar="TREE", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--engine", type=click.Choice(ENGINES), default="pytrees",
              show_default=True, help="py_trees, or the real BehaviorTree.CPP (behaviortreepy).")
@click.option("--conditions", "condition_status", type=click.Choice(["failure", "success"]),
              default="failure", show_default=True, help="What every stub Condition returns.")
@click.option("--max-ticks", type=click.IntRange(1, 100_000), default=100, show_default=True,
              help="Stop ticking the root after this many ticks.")
@click.option("--profile", "palette_path", default=None, metavar="FILE",
              type=click.Path(path_type=Path, dir_okay=False),
              help="btcpp: register only this skill palette's nodes (YAML, JSON or TreeNodesModel XML).")
def tick(tree_path: Path, engine: str, condition_status: str, max_ticks: int,
         palette_path: Path | None) -> None:
    """Tick TREE with stub leaves (Actions succeed) and print every leaf's status in order."""
    tree = read_tree(tree_path)
    palette = load_palette(palette_path) if palette_path is not None else None
    result = run_tick(tree, engine=engine, condition_status=condition_status.upper(),
                      max_ticks=max_ticks, palette=palette)
    for line in result.lines():
        click.echo(line)


@click.command("validate")
@click.argument("file_path", metavar="FILE", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--profile", "palette_path", default=None, metavar="PALETTE",
              type=click.Path(path_type=Path, dir_okay=False),
              help="Also list the leaves no skill of this palette covers (one line each).")
def validate(file_path: Path, palette_path: Path | None) -> None:
    """Check that FILE (tree JSON or BehaviorTree.CPP XML) reads as a valid tree: one line."""
    palette = load_palette(palette_path) if palette_path is not None else None
    tree = read_tree(file_path)
    is_xml = looks_like_xml(file_path, read_text_file(file_path, TREE_FILE))
    version = 2 if any(n.skill is not None for _, n in walk(tree.root)) else 1
    kind = "BehaviorTree.CPP XML" if is_xml else f"localbt.tree/{version}"
    nodes = sum(1 for _ in walk(tree.root))
    notes = tree.extra.get("import_notes") or []
    repaired = f", {len(notes)} repair{'s' if len(notes) != 1 else ''}" if notes else ""
    click.echo(f"{file_path}: OK ({kind}, {nodes} nodes, depth {depth(tree.root)}{repaired})")
    if palette is not None:
        uncovered = unbound_steps(tree.root, palette)
        click.echo(f"{len(uncovered)} leaf/leaves not covered by palette {palette.name!r}"
                   + (":" if uncovered else ""))
        for line in uncovered:
            click.echo(f"  {line}")
