"""``localbt generate TASK``: one task sentence to one behavior tree, printed (and saved)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from localbt.batch.runner import plan_lines, write_job_files
from localbt.commands.options import (
    best_of_option,
    generation_options,
    kb_option,
    quiet_option,
    settings_option,
    source_ranking_option,
    stderr_progress,
    threads_option,
)
from localbt.config import force_offline
from localbt.formats.dispatch import render_text
from localbt.generation.settings import settings_from_pairs
from localbt.pipeline import DEFAULT_BEST_OF, Pipeline
from localbt.taskspec import parse_task

FORMATS = ("ascii", "json", "xml", "txt")

#: ``--format ascii`` prints py_trees' drawing (``export --to ascii`` prints localbt's own).
_DISPATCH_NAME = {"ascii": "pytrees"}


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
@generation_options
@best_of_option
@source_ranking_option
@click.option("--ranker", "ranker", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A source ranker file of `localbt train-ranker` (default: the shipped one).")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="ascii", show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Also write tree.json, tree.xml, tree.txt and calls.jsonl into this folder.")
@click.option("--verbose", is_flag=True, help="Show every LLM call (prompt, output, tokens).")
@settings_option
@quiet_option
@threads_option
@kb_option
def generate(
    task: str,
    model: str | None,
    job_options: dict[str, Any],
    best_of: int | None,
    source_ranking: str,
    ranker: Path | None,
    fmt: str,
    out_dir: Path | None,
    verbose: bool,
    settings: tuple[str, ...],
    quiet: bool,
    threads: int | None,
    kb_dir: Path | None,
) -> None:
    """Generate the behavior tree of TASK, e.g. "Make coffee with coffee machine in 5 phases"."""
    force_offline()
    spec = parse_task(task)  # refuse a bad task or setting before loading a model
    chosen = settings_from_pairs(settings)
    pipeline = Pipeline(model=model, kb_dir=kb_dir, threads=threads, settings=chosen,
                        best_of=best_of or DEFAULT_BEST_OF,
                        source_ranking=source_ranking, ranker=ranker,
                        progress=None if quiet else stderr_progress)
    first = len(pipeline.decoder.calls)
    try:
        result = pipeline.generate(spec, **job_options)
    finally:
        if verbose:
            for i, call in enumerate(pipeline.decoder.calls[first:], 1):
                _show_call(i, call)
    tree = result.tree
    if result.fragment.extra.get("generation", {}).get("truncated"):
        click.echo("localbt: note: the answer was cut by the token budget; kept the complete "
                   "prefix", err=True)
    for line in plan_lines(result.plan):
        click.echo(f"localbt: {line}", err=True)
    if out_dir is not None:
        write_job_files(out_dir, result)
    # Phase-Step text is the 3-layer fragment the model wrote, before construction grew it.
    shown = result.fragment if fmt == "txt" else tree
    palette = result.construction.palette if result.construction is not None else None
    click.echo(render_text(shown, _DISPATCH_NAME.get(fmt, fmt), palette=palette), nl=False)
