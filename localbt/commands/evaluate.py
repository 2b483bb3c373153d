"""``localbt eval``: the paper's ablation with local models, and the measures beyond it."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from localbt.commands.options import settings_option, source_ranking_option
from localbt.evaluation.concepts import concept_targets, read_concepts
from localbt.evaluation.report import markdown, write_outputs
from localbt.evaluation.results import TreeResult
from localbt.evaluation.runner import Context, run_eval
from localbt.evaluation.tasks import parse_prompts, read_tasks, spread
from localbt.generation.settings import settings_from_pairs
from localbt.llm import presets


@click.command("eval")
@click.option("--tasks", "tasks_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Targets file: '<domain><TAB><task>' lines (default: the shipped 30).")
@click.option("--prompts", default="ps-none,ps-wheel,ps-desktop,auto", show_default=True,
              help="Comma list of ps-none, ps-wheel, ps-desktop, auto, auto-kN (best of N).")
@click.option("--models", default=None,
              help="Comma list of model names or GGUF paths (default: the default model).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("eval-out"), show_default=True, help="Folder for the results.")
@click.option("--limit", type=click.IntRange(min=1), default=None,
              help="Only the first N targets of the file.")
@click.option("--sample", type=click.IntRange(min=1), default=None,
              help="Only N targets spread evenly over the file (all domains), after --limit.")
@click.option("--determinism", type=click.IntRange(min=0), default=3, show_default=True,
              help="Jobs per model run a second time to check identical output.")
@settings_option
@click.option("--concepts", "concepts_file", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Reference concepts 'task<TAB>concept; ...' for concept coverage "
              "(default: the shipped set); without --tasks its tasks are the targets.")
@click.option("--holdout", is_flag=True,
              help="auto/auto-kN never pick a KB entry whose task is the target itself.")
@source_ranking_option
@click.option("--threads", type=click.IntRange(min=1), default=None, help="Decoder threads.")
@click.option("--quiet", is_flag=True, help="No progress lines on stderr.")
def eval_cmd(
    tasks_file: Path | None,
    prompts: str,
    models: str | None,
    out_dir: Path,
    limit: int | None,
    sample: int | None,
    determinism: int,
    settings: tuple[str, ...],
    concepts_file: Path | None,
    holdout: bool,
    source_ranking: str,
    threads: int | None,
    quiet: bool,
) -> None:
    """Reproduce the paper's ablation (Tables 4 and 5) and measure quality beyond it."""

    references = read_concepts(concepts_file)
    if tasks_file is None and concepts_file is not None:
        tasks = concept_targets(references)
    else:
        tasks = read_tasks(tasks_file)
    if limit is not None:
        tasks = tasks[:limit]
    if sample is not None:
        tasks = spread(tasks, sample)
    prompt_names = parse_prompts(prompts)
    names = [m.strip() for m in models.split(",") if m.strip()] if models else [None]
    ctx = Context(settings=settings_from_pairs(settings), holdout=holdout,
                  source_ranking=source_ranking,
                  concepts={ref.task.lower(): ref.concepts for ref in references})
    decoders = [presets.load_decoder(name, threads=threads) for name in names]

    out_dir.mkdir(parents=True, exist_ok=True)
    log = out_dir / "progress.jsonl"
    log.write_text("", encoding="utf-8")

    def progress(r: TreeResult) -> None:
        # One line per finished tree, so a long run that is stopped still leaves its figures.
        with log.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(r.to_json(), sort_keys=True) + "\n")
        if quiet:
            return
        m = r.measures
        state = "ok" if r.parse_ok else f"FAILED ({r.error})"
        click.echo(
            f"{r.model} {r.prompt} {r.task_id}: {state} coverage={m.get('concept_coverage')} "
            f"R={m.get('R', 0) or 0:.2f} "
            f"N={m.get('N_total')} copy={m.get('source_copy_rate')} "
            f"dup={m.get('duplicate_step_rate')} {r.seconds:.1f}s",
            err=True,
        )
        sys.stderr.flush()

    report = run_eval(tasks, prompt_names, decoders, ctx=ctx,
                      determinism_sample=determinism, progress=progress)
    written = write_outputs(report, out_dir)
    click.echo(markdown(report))
    click.echo(f"wrote {', '.join(str(p) for p in written.values())}")
