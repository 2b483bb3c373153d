"""``localbt run JOBS --out DIR``: batch generation (see ``localbt.batch.runner``)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import click

from localbt.batch.runner import JobOutcome, Progress
from localbt.commands.options import generation_options, kb_option, quiet_option, threads_option
from localbt.files import read_text_file

#: Upper bound of ``--workers`` (each worker loads every model it uses).
MAX_WORKERS = 64


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity), the default total of ``--workers``."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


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
@click.option("--shard", "shard_text", metavar="K/N", default=None,
              help="Run only shard K of N (jobs split by a hash of their id; merge the shards' "
                   "folders with `localbt merge`).")
@click.option("--workers", type=click.IntRange(1, MAX_WORKERS), default=1, show_default=True,
              help="Worker processes on this machine, each loading the models once and decoding "
                   "with T // N threads (T: --threads, else $LOCALBT_THREADS, else the cores).")
@click.option("--dask", "dask_address", metavar="ADDRESS", default=None,
              help="Run the jobs on a Dask cluster (scheduler address, e.g. tcp://host:8786); "
                   "its workers must see DIR. Needs the `cluster` extra.")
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
    shard_text: str | None,
    workers: int,
    dask_address: str | None,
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
    from localbt.batch.generators import PipelineFactory
    from localbt.batch.manifest import describe_environment
    from localbt.batch.shard import parse_shard, select
    from localbt.config import force_offline

    force_offline()
    if workers > 1 and dask_address is not None:
        raise click.UsageError("--workers and --dask contradict each other: choose one")
    shard = parse_shard(shard_text) if shard_text is not None else None
    job_list = jobs.read_jobs(jobs_file)
    if not job_list:
        raise click.UsageError(f"jobs file {jobs_file} holds no jobs")
    fields: dict[str, Any] = {}
    if shard is not None:
        job_list, fields["shard"] = select(job_list, shard)
    factory = PipelineFactory(model, kb_dir, threads)
    local = factory.open()
    if shard is not None:  # so that a merge refuses shards run with another --model
        fields["shard"]["model"] = local.model_identity(None)
    executor: Any = None
    described = local.describe
    if workers > 1:
        from localbt.batch.workers import WorkerPool, threads_per_worker
        from localbt.config import THREADS_ENV
        from localbt.config import threads as env_threads

        # The machine's budget: --threads, else $LOCALBT_THREADS, else every core we may use.
        total = threads or (env_threads() if os.environ.get(THREADS_ENV) else available_cores())
        pool = WorkerPool(PipelineFactory(model, kb_dir, threads_per_worker(total, workers)), workers)
        executor, described = pool, pool.describe
    elif dask_address is not None:
        from localbt.batch.cluster import DaskExecutor

        dask = DaskExecutor.connect(dask_address, factory)
        executor, described = dask, dask.describe

    def manifest_extra() -> dict[str, Any]:
        return describe_environment(described(), jobs_file=jobs_file)

    try:
        report = batch.run_batch(
            job_list,
            out_dir,
            local.generator_for,
            options=job_options,
            resume=resume,
            force=force,
            manifest_extra=manifest_extra,
            model_identity=local.model_identity,
            progress=_Silent(len(job_list)) if quiet else None,
            executor=executor,
            manifest_fields=fields,
        )
    finally:
        if dask_address is not None:
            executor.close()
    if fmt == "json":
        click.echo(read_text_file(out_dir / "summary.json"), nl=False)
    else:
        click.echo(batch.summary_table(report))
        click.echo(f"results: {out_dir}/<job-id>/tree.json, tree.xml, tree.txt, calls.jsonl; summary: {out_dir}/summary.json")
        click.echo(f"look at one: localbt export {out_dir}/<job-id>/tree.json --to ascii")
    if report.failed:
        raise click.exceptions.Exit(1)
