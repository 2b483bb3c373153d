"""``localbt export``, ``tick`` and ``validate``: the tree formats on the command line.

TREE is a ``tree.json`` (``localbt.tree/1``) or a BehaviorTree.CPP XML file (v3 or v4), told apart
by extension, else by content; ``-`` reads standard input, so ``localbt generate ... --format json
| localbt export - --to xml`` works. ``--tree ID`` picks one tree of an XML file with several.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from localbt.construction.palette import load_palette
from localbt.construction.skills import unbound_steps
from localbt.errors import UsageError
from localbt.files import atomic_write_bytes, atomic_write_text, read_text_file
from localbt.formats.btcpp_write import SUBTREE_MODES
from localbt.formats.dispatch import render
from localbt.formats.ticking import ENGINES
from localbt.formats.ticking import tick as run_tick
from localbt.formats.treejson import TREE_FILE, looks_like_xml, parse_tree
from localbt.tree import TaskTree, depth, walk

FORMATS = ("json", "xml", "txt", "ascii", "dot", "svg", "png")
_BY_SUFFIX = {".json": "json", ".xml": "xml", ".txt": "txt", ".dot": "dot", ".gv": "dot",
              ".svg": "svg", ".png": "png"}
#: The name that stands for standard input (TREE) and standard output (``-o``).
STDIO = "-"
#: How standard input is named in messages.
STDIN_SOURCE = "<stdin>"

_tree_option = click.option(
    "--tree", "tree_id", default=None, metavar="ID",
    help="XML with several trees: import this BehaviorTree (default: main_tree_to_execute, "
         "else the tree no other tree calls).")
_json_format_option = click.option(
    "--format", "out_fmt", type=click.Choice(["text", "json"]), default="text",
    show_default=True, help="Plain lines, or one JSON object.")


def _source(path: Path) -> tuple[str, str]:
    """(text, source name) of TREE: the file, or standard input for ``-``."""
    if str(path) != STDIO:
        return read_text_file(path, TREE_FILE), str(path)
    data = sys.stdin.buffer.read(TREE_FILE.max_bytes + 1)
    if TREE_FILE.max_bytes is not None and len(data) > TREE_FILE.max_bytes:
        raise UsageError(f"{STDIN_SOURCE}: more than {TREE_FILE.max_bytes} bytes is too large for "
                         "a tree file")
    try:
        return data.decode("utf-8-sig"), STDIN_SOURCE
    except UnicodeDecodeError as exc:
        raise UsageError(f"{STDIN_SOURCE}: not UTF-8 at byte {exc.start}") from None


def _read(path: Path, tree_id: str | None) -> tuple[TaskTree, str, str]:
    """(tree, source name, text) of TREE."""
    text, source = _source(path)
    return parse_tree(text, source=source, tree=tree_id), source, text


@click.command("export")
@click.argument("tree_path", metavar="TREE", type=click.Path(path_type=Path, dir_okay=False))
@click.option("--to", "fmt", type=click.Choice(FORMATS), default=None,
              help="Output format (default: from the -o file's extension).")
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False), default=None,
              help="Write here (atomically) instead of standard output ('-': standard output).")
@click.option("--portable", is_flag=True,
              help="xml: map custom nodes to built-ins so a stock BehaviorTree.CPP loads the file.")
@click.option("--subtrees", type=click.Choice(SUBTREE_MODES), default="inline",
              show_default=True,
              help="xml: keep = the SubTrees an imported tree had, phases = every phase, each as "
                   "its own <BehaviorTree> called by <SubTree>.")
@click.option("--profile", "palette_path", default=None, metavar="PALETTE",
              type=click.Path(path_type=Path, dir_okay=False),
              help="xml: declare the skills with this palette's ports and descriptions (the "
                   "palette the tree was generated with; default: the default palette).")
@_tree_option
def export(tree_path: Path, fmt: str | None, output: Path | None, portable: bool,
           subtrees: str, palette_path: Path | None, tree_id: str | None) -> None:
    """Write TREE as json, xml (BehaviorTree.CPP v4), txt (Phase-Step), ascii, dot, svg or png."""
    if output is not None and str(output) == STDIO:
        output = None
    if fmt is None:
        fmt = _BY_SUFFIX.get(output.suffix.lower()) if output is not None else None
        if fmt is None:
            raise UsageError("say which format with --to (json, xml, txt, ascii, dot, svg, png)")
    if portable and fmt != "xml":
        raise UsageError("--portable only applies to --to xml")
    if subtrees != "inline" and fmt != "xml":
        raise UsageError(f"--subtrees {subtrees} only applies to --to xml")
    if palette_path is not None and fmt != "xml":
        raise UsageError("--profile only applies to --to xml")
    palette = load_palette(palette_path) if palette_path is not None else None
    tree = _read(tree_path, tree_id)[0]
    result = render(tree, fmt, portable=portable, subtrees=subtrees, palette=palette)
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
@_tree_option
@_json_format_option
@click.option("--profile", "palette_path", default=None, metavar="FILE",
              type=click.Path(path_type=Path, dir_okay=False),
              help="btcpp: register only this skill palette's nodes (YAML, JSON or TreeNodesModel "
                   "XML); with --world: the palette whose semantics the stubs honour.")
@click.option("--world", is_flag=True,
              help="Stateful stubs that honour the skills' declared semantics (default palette "
                   "unless --profile): a Place of an object not held FAILS; --conditions is "
                   "what a neutral Condition guarding a Fallback answers.")
def tick(tree_path: Path, engine: str, condition_status: str, max_ticks: int,
         tree_id: str | None, out_fmt: str, palette_path: Path | None, world: bool) -> None:
    """Tick TREE with stub leaves (Actions succeed) and print every leaf's status in order."""
    tree = _read(tree_path, tree_id)[0]
    palette = load_palette(palette_path) if palette_path is not None else None
    failures: list[str] | None = None
    if world:
        from localbt.construction.palette import default_palette
        from localbt.formats.world import world_tick

        run = world_tick(tree, engine=engine, palette=palette or default_palette(),
                         condition_status=condition_status.upper(), max_ticks=max_ticks)
        result, failures = run.result, run.failures
    else:
        result = run_tick(tree, engine=engine, condition_status=condition_status.upper(),
                          max_ticks=max_ticks, palette=palette)
    if out_fmt == "json":
        report = {
            "engine": result.engine, "status": result.status, "ticks": result.ticks,
            "complete": result.complete,
            "trace": [{"node": name, "status": status} for name, status in result.trace],
        }
        if failures is not None:
            report["world_failures"] = failures
        click.echo(json.dumps(report, indent=2))
        return
    for line in result.lines():
        click.echo(line)
    for line in failures or ():
        click.echo(f"world: {line}")


@click.command("validate")
@click.argument("file_path", metavar="FILE", type=click.Path(path_type=Path, dir_okay=False))
@_tree_option
@_json_format_option
@click.option("--profile", "palette_path", default=None, metavar="PALETTE",
              type=click.Path(path_type=Path, dir_okay=False),
              help="Also list the leaves no skill of this palette covers (one line each); with "
                   "--plan: the palette whose semantics are checked.")
@click.option("--plan", is_flag=True,
              help="Also follow the tree's success path and list every step that cannot run "
                   "where it stands (a Place with nothing held); exit 1 when there is one.")
def validate(file_path: Path, tree_id: str | None, out_fmt: str, palette_path: Path | None,
             plan: bool) -> None:
    """Check that FILE (tree JSON or BehaviorTree.CPP XML) reads as a valid tree: one line."""
    palette = load_palette(palette_path) if palette_path is not None else None
    tree, source, text = _read(file_path, tree_id)
    # What validate accepts, export --to xml writes: the readers keep an ID BehaviorTree.CPP 4
    # forbids ("move to", from a v3 file) so that json and tick still work, but the writer
    # refuses it; written here and thrown away, the writer's refusal is validate's too.
    render(tree, "xml", palette=palette)
    version = 2 if any(n.skill is not None for _, n in walk(tree.root)) else 1
    kind = "BehaviorTree.CPP XML" if looks_like_xml(source, text) else f"localbt.tree/{version}"
    nodes = sum(1 for _ in walk(tree.root))
    notes = list(tree.extra.get("import_notes") or [])
    uncovered = unbound_steps(tree.root, palette) if palette is not None else None
    violations = None
    if plan:
        from localbt.construction.palette import default_palette
        from localbt.construction.plan_check import check

        violations = check(tree.root, palette or default_palette())
    if out_fmt == "json":
        report = {"file": source, "ok": not violations, "format": kind, "nodes": nodes,
                  "depth": depth(tree.root), "repairs": notes}
        if uncovered is not None:
            report["uncovered"] = uncovered
        if violations is not None:
            report["violations"] = [v.to_json() for v in violations]
        click.echo(json.dumps(report, indent=2))
        if violations:
            raise click.exceptions.Exit(1)
        return
    repaired = f", {len(notes)} repair{'s' if len(notes) != 1 else ''}" if notes else ""
    click.echo(f"{source}: OK ({kind}, {nodes} nodes, depth {depth(tree.root)}{repaired})")
    if palette is not None and uncovered is not None:
        click.echo(f"{len(uncovered)} leaf/leaves not covered by palette {palette.name!r}"
                   + (":" if uncovered else ""))
        for line in uncovered:
            click.echo(f"  {line}")
    if violations is not None:
        name = (palette.name if palette is not None else "default")
        click.echo(f"{len(violations)} violation(s) of the semantics of palette {name!r}"
                   + (":" if violations else ""))
        for v in violations:
            click.echo(f"  {v.line()}")
        if violations:
            raise click.exceptions.Exit(1)
