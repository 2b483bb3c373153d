"""``localbt run JOBS --out DIR``: batch generation (see ``localbt.batch.runner``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from localbt.batch.runner import JobOutcome, Progress
from localbt.commands.options import generation_options, kb_option, quiet_option, threads_option
from localbt.files import read_text_file


class _Silent(Progress):
    """``--quiet``: no progress lines."""

    def update(self, outcome: JobOutcome) -> None:
        self.done += 1


@click.command("run")
@click.argument("jobs_file", metavar="JOBS", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", required=True, metavar="DIR", type=click.Path(path_type=Path),
              help="Output folder.")
@click.option("--resume", is_flag=True, help="Continue a batch in DIR: skip finished jobs, redo the rest.")
@click.option("--force", is_flag=True, help="Run into a non-empty DIR, replacing the jobs' folders.")
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text",
              show_default=True, help="The closing summary as a table, or summary.json's content.")
@quiet_option
@generation_options
@kb_option
@threads_option
def run(
    jobs_file: Path,
    out_dir: Path,
    resume: bool,
    force: bool,
    fmt: str,
    quiet: bool,
    model: str | None,
    job_options: dict[str, Any],
    kb_dir: Path | None,
    threads: int | None,
) -> None:
    """Generate a tree for every job of JOBS (.txt, .jsonl or .yaml) into DIR.

    Per-job options in a .jsonl/.yaml file (source, phases, expand, verbs, model, profile,
    repair) override the ones given here. The exit code is 1 when any job failed.
    """
    from localbt.batch import jobs
    from localbt.batch import runner as batch
    from localbt.config import force_offline

    force_offline()
    job_list = jobs.read_jobs(jobs_file)
    if not job_list:
        raise click.UsageError(f"jobs file {jobs_file} holds no jobs")
    pipelines: dict[str | None, Any] = {}

    def generator_for(name: str | None) -> Any:
        from localbt.pipeline import Pipeline

        key = name or model
        if key not in pipelines:
            pipelines[key] = Pipeline(model=key, kb_dir=kb_dir, threads=threads)
        return pipelines[key]

    def model_identity(name: str | None) -> Any:
        """A model name in a job's fingerprint: its name and its file's content hash."""
        from localbt.llm import presets

        return presets.identity(name or model)

    def manifest_extra() -> dict[str, Any]:
        from localbt.batch.manifest import describe_environment

        described = {k: p.describe() for k, p in sorted(pipelines.items(), key=lambda kv: str(kv[0]))}
        return describe_environment(described, jobs_file=jobs_file)

    report = batch.run_batch(
        job_list,
        out_dir,
        generator_for,
        options=job_options,
        resume=resume,
        force=force,
        manifest_extra=manifest_extra,
        model_identity=model_identity,
        progress=_Silent(len(job_list)) if quiet else None,
    )
    if fmt == "json":
        click.echo(read_text_file(out_dir / "summary.json"), nl=False)
    else:
        click.echo(batch.summary_table(report))
        click.echo(f"results: {out_dir}/<job-id>/tree.json, tree.xml, tree.txt, calls.jsonl; summary: {out_dir}/summary.json")
        click.echo(f"look at one: localbt export {out_dir}/<job-id>/tree.json --to ascii")
    if report.failed:
        raise click.exceptions.Exit(1)
