"""``localbt run JOBS --out DIR``: batch generation (see ``localbt.batch``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click


@click.command("run")
@click.argument("jobs_file", metavar="JOBS", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", required=True, type=click.Path(path_type=Path), help="Output folder.")
@click.option("--resume", is_flag=True, help="Continue a batch in DIR: skip finished jobs, redo the rest.")
@click.option("--force", is_flag=True, help="Run into a non-empty DIR, replacing the jobs' folders.")
@click.option("--model", default=None, help="Preset name, GGUF path or file name in models/.")
@click.option("--source", default=None, help="KB id of the source tree (default: retrieval).")
@click.option("--phases", type=click.IntRange(1, 10), default=None, help="Exact phase count.")
@click.option(
    "--expand",
    type=click.Choice(["recursive", "verbs", "none"]),
    default=None,
    help="Expansion of non-primitive steps (default: the pipeline's).",
)
@click.option("--verbs", default=None, help="Robot capability verbs, comma-separated.")
@click.option("--profile", default=None, help="Robot capability profile file (YAML or JSON).")
@click.option("--kb", "kb_dir", default=None, type=click.Path(path_type=Path), help="Knowledge-base folder.")
@click.option("--threads", type=click.IntRange(1, 256), default=None, help="Decoder threads (default 2).")
def run(
    jobs_file: Path,
    out_dir: Path,
    resume: bool,
    force: bool,
    model: str | None,
    source: str | None,
    phases: int | None,
    expand: str | None,
    verbs: str | None,
    profile: str | None,
    kb_dir: Path | None,
    threads: int | None,
) -> None:
    """Generate a tree for every job of JOBS (.txt, .jsonl or .yaml) into DIR.

    Per-job options in a .jsonl/.yaml file (source, phases, expand, verbs, model, profile)
    override the ones given here. The exit code is 1 when any job failed.
    """
    from localbt import batch, jobs
    from localbt.config import force_offline

    force_offline()
    job_list = jobs.read_jobs(jobs_file)
    if not job_list:
        raise click.UsageError(f"jobs file {jobs_file} holds no jobs")
    options = {"source": source, "phases": phases, "expand": expand, "verbs": verbs, "profile": profile}
    pipelines: dict[str | None, Any] = {}

    def generator_for(name: str | None) -> Any:
        from localbt.pipeline import Pipeline

        key = name or model
        if key not in pipelines:
            pipelines[key] = Pipeline(model=key, kb_dir=kb_dir, threads=threads)
        return pipelines[key]

    def manifest_extra() -> dict[str, Any]:
        from localbt.manifest import describe_environment

        described = {k: p.describe() for k, p in sorted(pipelines.items(), key=lambda kv: str(kv[0]))}
        return describe_environment(described, jobs_file=jobs_file)

    report = batch.run_batch(
        job_list,
        out_dir,
        generator_for,
        options=options,
        resume=resume,
        force=force,
        manifest_extra=manifest_extra,
    )
    click.echo(batch.summary_table(report))
    click.echo(f"results: {out_dir}/<job-id>/tree.json, tree.xml, tree.txt, calls.jsonl; summary: {out_dir}/summary.json")
    click.echo(f"look at one: localbt export {out_dir}/<job-id>/tree.json --to ascii")
    if report.failed:
        raise click.exceptions.Exit(1)
