"""``localbt generate TASK``: one task sentence to one behavior tree, printed (and saved)."""

from __future__ import annotations

from pathlib import Path

import click

FORMATS = ("ascii", "json", "xml", "txt")


def _ascii(tree) -> str:  # type: ignore[no-untyped-def]
    """An indented outline; py_trees' renderer when the formats area provides it."""
    try:
        from localbt.export.pytrees import ascii as pt_ascii
    except ImportError:
        pt_ascii = None
    if pt_ascii is not None:
        return str(pt_ascii(tree)).rstrip("\n") + "\n"
    from localbt.tree import walk

    lines = []
    for path, node in walk(tree.root):
        level = path.count("/")
        mark = {"Sequence": "[-]", "Fallback": "[?]", "Action": "-->", "Condition": "-?-"}.get(
            node.type, f"[{node.type}]"
        )
        lines.append(f"{'    ' * level}{mark} {node.name}")
    return "\n".join(lines) + "\n"


def render(tree, fmt: str) -> str:  # type: ignore[no-untyped-def]
    if fmt == "json":
        from localbt.export.treejson import dumps

        return dumps(tree)
    if fmt == "xml":
        from localbt.export.btcpp import to_xml

        return to_xml(tree)
    if fmt == "txt":
        from localbt.phasestep import render_tree

        return render_tree(tree.root)
    return _ascii(tree)


def _show_call(i: int, call) -> None:  # type: ignore[no-untyped-def]
    click.echo(
        f"--- LLM call {i}: {call.purpose} | {call.model} | {call.prompt_tokens} prompt + "
        f"{call.completion_tokens} completion tokens | {call.seconds:.2f} s | "
        f"finish {call.finish_reason} | grammar {(call.grammar_sha256 or 'none')[:12]}",
        err=True,
    )
    click.echo("--- prompt:", err=True)
    click.echo(call.prompt.rstrip("\n"), err=True)
    click.echo("--- output:", err=True)
    click.echo(call.output.rstrip("\n"), err=True)


@click.command("generate")
@click.argument("task")
@click.option("--source", "source_id", metavar="KB_ID", default=None,
              help="Source tree of the prompt, by knowledge-base id (default: retrieval picks it).")
@click.option("--model", default=None, metavar="NAME|PATH",
              help="Preset name, a .gguf path, or a file in models/ (default: gemma-3-270m).")
@click.option("--phases", type=click.IntRange(1, 12), default=None,
              help="Exactly this many phases (same as '... in N phases').")
@click.option("--expand", type=click.Choice(["recursive", "verbs", "none"]), default=None,
              help="How non-primitive steps are expanded (default: recursive).")
@click.option("--verbs", default=None, metavar="LIST",
              help="Robot capability verbs, comma-separated (default: pick,drop,push,pull,rotate,move,place).")
@click.option("--profile", default=None, type=click.Path(dir_okay=False), metavar="FILE",
              help="Robot capability profile (YAML or JSON: name, verbs, threshold).")
@click.option("--best-of", "best_of", type=click.IntRange(1, 10), default=None,
              help="Try this many retrieved sources and keep the best answer (default: 3).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="ascii", show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Also write tree.json, tree.xml, tree.txt and calls.jsonl into this folder.")
@click.option("--verbose", is_flag=True, help="Show every LLM call (prompt, output, tokens).")
@click.option("--threads", type=click.IntRange(1, 256), default=None,
              help="Decoder threads (default: $LOCALBT_THREADS or 2).")
@click.option("--kb", "kb_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Knowledge-base folder (default: the shipped kb/).")
def generate(
    task: str,
    source_id: str | None,
    model: str | None,
    phases: int | None,
    expand: str | None,
    verbs: str | None,
    profile: str | None,
    best_of: int | None,
    fmt: str,
    out_dir: Path | None,
    verbose: bool,
    threads: int | None,
    kb_dir: Path | None,
) -> None:
    """Generate the behavior tree of TASK, e.g. "Make coffee with coffee machine in 5 phases"."""
    from localbt.config import force_offline
    from localbt.taskspec import parse_task

    force_offline()
    parse_task(task)  # refuse a bad task before loading a model
    from localbt.pipeline import DEFAULT_BEST_OF, Pipeline

    pipeline = Pipeline(model=model, kb_dir=kb_dir, threads=threads,
                        best_of=best_of or DEFAULT_BEST_OF)
    first = len(pipeline.decoder.calls)
    try:
        result = pipeline.generate(task, source=source_id, phases=phases, expand=expand,
                                   verbs=verbs, profile=profile)
    finally:
        if verbose:
            for i, call in enumerate(pipeline.decoder.calls[first:], 1):
                _show_call(i, call)
    tree = result.tree
    if result.fragment.extra.get("generation", {}).get("truncated"):
        click.echo("localbt: note: the answer was cut by the token budget; kept the complete "
                   "prefix", err=True)
    if out_dir is not None:
        from localbt.batch import write_job_files

        write_job_files(out_dir, result)
    if fmt == "txt":
        from localbt.phasestep import render_tree

        click.echo(render_tree(result.fragment.root), nl=False)
    else:
        click.echo(render(tree, fmt), nl=False)
