"""``localbt kb``: inspect, search and extend the knowledge base of source trees.

Every subcommand takes ``--kb DIR`` (default: the shipped ``kb/``, or ``$LOCALBT_KB``).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import click

from localbt.commands.options import kb_option
from localbt.config import default_kb_dir
from localbt.errors import KBError, UsageError
from localbt.files import TextFileKind, read_text_file
from localbt.formats.phasestep import render_tree
from localbt.formats.treejson import read_tree
from localbt.kb import index as kbindex
from localbt.kb.importer import import_paths, slugify
from localbt.kb.retrieve import Retriever, get_retriever
from localbt.kb.store import dumps_entry, load_kb, save_entry
from localbt.tree import actions

#: A ``kb search --queries`` file: one query a line, UTF-8.
QUERIES_FILE = TextFileKind(
    missing="queries file {path} does not exist",
    not_utf8="queries file {path}:{line}: not UTF-8 (byte 0x{byte:02x})",
    error=UsageError,
)

_FORMAT = click.option(
    "--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True
)


def _json(obj: object) -> str:
    return json.dumps(obj, ensure_ascii=False, separators=(", ", ": "))


@click.group("kb")
def kb() -> None:
    """Knowledge base: build the index, list, show, search, add and import source trees."""


@kb.command("build")
@kb_option
@click.option("--force", is_flag=True, help="Rebuild even when the persisted index is fresh.")
def build(kb_dir: Path | None, force: bool) -> None:
    """Build (or check) the persisted FAISS index of the KB."""

    store = load_kb(kb_dir)
    if force:
        manifest = kbindex.index_dir(store.path) / kbindex.MANIFEST
        manifest.unlink(missing_ok=True)
    retriever = Retriever(store)
    state = "built" if retriever.rebuilt else "up to date:"
    click.echo(
        f"{state} {retriever.index.kind} index of {len(store)} entries"
        f" (KB {store.content_hash[:12]}) in {retriever.index_path}"
    )


@kb.command("list")
@kb_option
@_FORMAT
@click.option("--domain", default=None, help="Only entries of this domain.")
def list_cmd(kb_dir: Path | None, fmt: str, domain: str | None) -> None:
    """List the entries: id, domain, phases x steps, task."""

    store = load_kb(kb_dir)
    rows = []
    for entry_id, tree in store.entries.items():
        if domain is not None and tree.domain != domain:
            continue
        rows.append(
            {
                "id": entry_id,
                "task": tree.task,
                "domain": tree.domain,
                "phases": len(tree.root.children),
                "steps": len(actions(tree.root)),
            }
        )
    if fmt == "json":
        click.echo(json.dumps(rows, ensure_ascii=False, indent=2))
        return
    width = max((len(r["id"]) for r in rows), default=2)
    for r in rows:
        shape = f"{r['phases']}x{r['steps']}"
        click.echo(f"{r['id']:<{width}}  {r['domain']:<12} {shape:<5} {r['task']}")


@kb.command("show")
@click.argument("entry_id", metavar="ID")
@kb_option
@_FORMAT
def show(entry_id: str, kb_dir: Path | None, fmt: str) -> None:
    """Print one entry as Phase-Step text (or its JSON)."""

    store = load_kb(kb_dir)
    tree = store.get(entry_id)
    if fmt == "json":
        click.echo(dumps_entry(tree), nl=False)
        return

    click.echo(f"Task: {tree.task}  [{tree.domain}]  ({store.files.get(entry_id, '')})")
    if tree.description:
        click.echo(f"Description: {tree.description}")
    click.echo(render_tree(tree.root).rstrip("\n"))


@kb.command("search")
@click.argument("query", required=False)
@kb_option
@click.option("-k", "k", type=click.IntRange(min=1), default=5, show_default=True)
@_FORMAT
@click.option(
    "--queries",
    "queries_file",
    type=click.Path(path_type=Path, dir_okay=False, exists=True),
    default=None,
    help="A file with one query a line (blank lines skipped): one result line per query.",
)
@click.option("--raw", is_flag=True, help="Search the query as given (no tool/phase stripping).")
def search(
    query: str | None, kb_dir: Path | None, k: int, fmt: str, queries_file: Path | None, raw: bool
) -> None:
    """Rank KB entries for QUERY (or for each line of --queries FILE)."""

    if (query is None) == (queries_file is None):
        raise UsageError("kb search: give either QUERY or --queries FILE, not both or neither")
    if queries_file is not None:
        lines = read_text_file(queries_file, QUERIES_FILE).splitlines()
        queries = [q.strip() for q in lines if q.strip()]
        if not queries:
            raise UsageError(f"{queries_file}: no queries (one query a line)")
    else:
        assert query is not None
        queries = [query]
    retriever = get_retriever(kb_dir)
    results = retriever.search_many(queries, k, normalize=not raw)
    for q, ranked in zip(queries, results):
        if fmt == "json":
            click.echo(_json([{"id": i, "score": s} for i, s in ranked]))
            continue
        if len(queries) > 1:
            click.echo(f"# {q}")
        for i, s in ranked:
            click.echo(f"{s:.4f}  {i}  {retriever.kb.entries[i].task}")


@kb.command("add")
@click.argument("file", type=click.Path(path_type=Path, dir_okay=False, exists=True))
@kb_option
@click.option("--id", "entry_id", default=None, help="Entry id (default: the file's id or stem).")
@click.option("--domain", default=None, help="Domain slug (default: the file's domain).")
@click.option("--force", is_flag=True, help="Replace an entry with the same id.")
def add(
    file: Path, kb_dir: Path | None, entry_id: str | None, domain: str | None, force: bool
) -> None:
    """Add a 3-layer tree (tree.json) to the KB; BT.CPP XML goes through `kb import`."""


    if file.suffix.lower() == ".xml":
        raise KBError(f"{file}: BehaviorTree.CPP XML is added with `localbt kb import {file}`")
    tree = read_tree(file)
    new_id = entry_id or tree.id or slugify(file.stem)
    new_domain = domain or tree.domain
    if not new_domain:
        raise KBError(f"{file}: no domain in the file; give one with --domain")
    extra = {k: v for k, v in tree.extra.items() if k not in ("format",)}
    tree = replace(tree, id=new_id, domain=new_domain, source=None, extra=extra)
    folder = kb_dir or default_kb_dir()
    path = save_entry(folder, tree, overwrite=force)
    click.echo(f"added {new_id} ({tree.task}) as {path}")


@kb.command("import")
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@kb_option
@click.option("--domain", default="imported", show_default=True, help="Domain of the new entries.")
@click.option("--force", is_flag=True, help="Replace entries with the same id.")
@click.option("--tree", "tree_id", default=None, metavar="ID",
              help="Files with several trees: import this BehaviorTree (default: "
                   "main_tree_to_execute, else the tree no other tree calls).")
def import_cmd(paths: tuple[Path, ...], kb_dir: Path | None, domain: str, force: bool,
               tree_id: str | None) -> None:
    """Import BehaviorTree.CPP XML files or folders (id = file stem) as 3-layer sources."""

    folder = kb_dir or default_kb_dir()
    taken: set[str] = set()
    if folder.is_dir() and not force:
        taken = {p.stem for p in folder.glob("*.json")}
    report = import_paths(paths, domain=domain, taken=taken, tree=tree_id)
    for entry in report.entries:
        path = save_entry(folder, entry, overwrite=force)
        click.echo(
            f"imported {entry.id}: {len(entry.root.children)} phases,"
            f" {len(actions(entry.root))} steps -> {path}"
        )
    for file, reason in report.errors:
        click.echo(f"skipped {file}: {reason}", err=True)
    if report.errors:
        total = len(report.errors) + len(report.entries)
        raise KBError(f"{len(report.errors)} of {total} files could not be imported (see above)")
