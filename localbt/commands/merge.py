"""``localbt merge DIR... --out DIR``: the folders of ``run --shard`` as one batch's folder."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("merge")
@click.argument(
    "shard_dirs", metavar="DIR...", nargs=-1, required=True, type=click.Path(path_type=Path)
)
@click.option(
    "--out",
    "out_dir",
    required=True,
    metavar="DIR",
    type=click.Path(path_type=Path),
    help="The merged folder (new, or an empty folder).",
)
def merge(shard_dirs: tuple[Path, ...], out_dir: Path) -> None:
    """Merge the output folders of `run --shard K/N` (all N of them) into one batch folder.

    The merged folder holds the same job folders, summary.json and manifest.json (job order,
    timestamps aside) as one `localbt run` of the whole job file. Shards of different job
    files, settings or models, a missing, repeated or unfinished shard are refused before
    anything is written; the merge appears in DIR complete or not at all.
    """
    from localbt.batch.merge import merge_runs

    report = merge_runs(list(shard_dirs), out_dir)
    click.echo(
        f"merged {report.shards} shards: {report.jobs} jobs, {report.failed} failed; "
        f"summary: {out_dir}/summary.json"
    )
