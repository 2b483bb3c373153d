"""``localbt merge DIR... --out DIR``: the shards of one batch (``--shard K/N``) as one batch.

The merged folder holds the same job folders, ``summary.json`` and ``manifest.json`` as one run
of the whole batch would (timestamps aside: ``started`` is the earliest shard's, ``finished``
the latest's; and each job's ``seconds`` are the ones its shard measured). The summary's rows
and the jobs count come back in job order from the positions each shard's manifest records.

Everything is checked before anything is written, each failure in one line: every shard 1..N
present once, all cut from the same batch (the digest of the whole job list), run with the same
program, settings and models, each finished. The result is assembled in a temporary folder
beside ``--out`` and renamed into place in one step, so ``--out`` is complete or absent.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from localbt.batch import outdir
from localbt.batch.runner import write_manifest, write_summary
from localbt.batch.shard import shard_of
from localbt.errors import LocalBTError, UsageError

#: Manifest fields that differ between shards by nature and are combined, not compared.
COMBINED = frozenset(
    {"started", "finished", "jobs", "failed", "shard", "pipelines", "jobs_file", "platform"}
)
#: What a differing field means to the user.
_MEANING = {
    "options": "different batch options",
    "version": "a different localbt version",
    "program_version": "a different localbt version",
    "seed": "a different seed",
    "packages": "different package versions",
    "python": "a different Python",
}


class MergeError(LocalBTError):
    """Shards that do not make one batch, or an output that cannot be written."""


@dataclass(frozen=True)
class ShardRun:
    """One shard's folder as read back: its manifest, summary rows and ``shard`` record."""

    folder: Path
    manifest: dict[str, Any]
    results: list[dict[str, Any]]

    @property
    def shard(self) -> dict[str, Any]:
        return self.manifest["shard"]  # type: ignore[no-any-return]

    @property
    def name(self) -> str:
        return f"shard {self.shard['index']}/{self.shard['count']} ({self.folder})"


@dataclass(frozen=True)
class MergeReport:
    shards: int
    jobs: int
    failed: int


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise MergeError(
            f"{path.parent}: no {what}: not a finished localbt run (rerun its shard with --resume)"
        ) from None
    except (OSError, ValueError) as exc:
        raise MergeError(f"{path}: cannot read {what}: {exc}") from None


def read_shard(folder: Path) -> ShardRun:
    """A shard's folder, refused unless it is a finished ``localbt run --shard`` output."""
    if not folder.is_dir():
        raise MergeError(f"{folder} is not a folder")
    manifest = _read_json(folder / "manifest.json", "manifest.json")
    summary = _read_json(folder / "summary.json", "summary.json")
    record = manifest.get("shard") if isinstance(manifest, dict) else None
    if not isinstance(record, dict) or not {"index", "count", "batch_sha256", "positions"} <= set(
        record
    ):
        raise MergeError(f"{folder} was not run with --shard: nothing to merge")
    results = summary.get("results") if isinstance(summary, dict) else None
    if not isinstance(results, list):
        raise MergeError(f"{folder / 'summary.json'}: no results")
    run = ShardRun(folder, manifest, results)
    if summary.get("done") != summary.get("jobs") or len(results) != len(record["positions"]):
        raise MergeError(
            f"{run.name} is incomplete ({len(results)} of {len(record['positions'])} jobs done): "
            "rerun it with --resume"
        )
    return run


def _check_together(runs: Sequence[ShardRun]) -> None:
    first = runs[0]
    count = first.shard["count"]
    for run in runs[1:]:
        if run.shard["count"] != count:
            raise MergeError(
                f"{run.name} is one of {run.shard['count']} shards, {first.name} one of {count}"
            )
        if run.shard["batch_sha256"] != first.shard["batch_sha256"]:
            raise MergeError(
                f"{run.name} and {first.name} were cut from different batches (another job file or jobs)"
            )
        if run.shard.get("model") != first.shard.get("model"):
            raise MergeError(
                f"{run.name} and {first.name} ran different models "
                f"({_model_name(run)} vs {_model_name(first)})"
            )
        a, b = _file_digest(first), _file_digest(run)
        if a is not None and b is not None and a != b:
            raise MergeError(
                f"{run.name} and {first.name} ran different job files (sha256 {b[:12]} vs {a[:12]})"
            )
        for key in sorted(set(first.manifest) | set(run.manifest)):
            if key in COMBINED or first.manifest.get(key) == run.manifest.get(key):
                continue
            meaning = _MEANING.get(key, "a different run")
            raise MergeError(
                f"{run.name} and {first.name} differ in the manifest's {key!r} ({meaning})"
            )
    seen: dict[int, ShardRun] = {}
    for run in runs:
        index = run.shard["index"]
        if index in seen:
            raise MergeError(
                f"shard {index}/{count} given twice: {seen[index].folder} and {run.folder}"
            )
        seen[index] = run
    missing = [str(k) for k in range(1, count + 1) if k not in seen]
    if missing:
        raise MergeError(
            f"shards missing: {', '.join(missing[:10])}{' ...' if len(missing) > 10 else ''} of {count}"
        )


def _model_name(run: ShardRun) -> str:
    model = run.shard.get("model")
    if isinstance(model, dict):
        digest = f" sha256 {str(model['sha256'])[:12]}" if "sha256" in model else ""
        return f"{model.get('name')}{digest}"
    return str(model)


def _file_digest(run: ShardRun) -> str | None:
    jobs_file = run.manifest.get("jobs_file")
    return jobs_file.get("sha256") if isinstance(jobs_file, dict) else None


def _pipelines(runs: Sequence[ShardRun]) -> dict[str, Any]:
    """The union of the models the shards loaded; one model described two ways is refused."""
    out: dict[str, Any] = {}
    owner: dict[str, ShardRun] = {}
    for run in runs:
        for name, description in (run.manifest.get("pipelines") or {}).items():
            if name in out and out[name] != description:
                keys = sorted(
                    k
                    for k in set(out[name]) | set(description)
                    if out[name].get(k) != description.get(k)
                )
                raise MergeError(
                    f"the pipeline of model {name} differs between {owner[name].name} and "
                    f"{run.name} in {', '.join(map(repr, keys))} (another model file, KB or settings)"
                )
            out.setdefault(name, description)
            owner.setdefault(name, run)
    return dict(sorted(out.items()))


def _ordered_results(runs: Sequence[ShardRun]) -> list[dict[str, Any]]:
    total = runs[0].shard["batch_jobs"]
    rows: list[dict[str, Any] | None] = [None] * total
    for run in runs:
        index, count = run.shard["index"], run.shard["count"]
        for position, row in zip(run.shard["positions"], run.results):
            if (
                not isinstance(position, int)
                or not 0 <= position < total
                or rows[position] is not None
            ):
                raise MergeError(
                    f"{run.name}: job position {position} overlaps another shard's or is out of range"
                )
            job_id = row.get("id") if isinstance(row, dict) else None
            if not isinstance(job_id, str) or shard_of(job_id, count) != index:
                raise MergeError(
                    f"{run.name}: job {job_id!r} does not belong to shard {index}/{count}"
                )
            rows[position] = row
    if any(row is None for row in rows):
        raise MergeError(
            f"the shards hold {sum(r is not None for r in rows)} of the batch's {total} jobs"
        )
    return rows  # type: ignore[return-value]


def _merged_manifest(
    runs: Sequence[ShardRun], results: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """The first shard's manifest as one run's: key order kept, ``shard`` dropped."""
    merged: dict[str, Any] = {}
    for key, value in runs[0].manifest.items():
        if key == "shard":
            continue
        merged[key] = value
    merged["started"] = min(str(r.manifest.get("started", "")) for r in runs)
    merged["finished"] = max(str(r.manifest.get("finished", "")) for r in runs)
    merged["jobs"] = len(results)
    merged["failed"] = sum(r.get("status") == "error" for r in results)
    if "pipelines" in merged:
        merged["pipelines"] = _pipelines(runs)
    platforms = sorted({str(r.manifest.get("platform")) for r in runs if "platform" in r.manifest})
    if len(platforms) > 1:  # shards on different machines: every platform is recorded
        merged["platform"] = platforms
    return merged


def _check_out(out: Path, dirs: Sequence[Path]) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UsageError(f"output {out} exists and is not an empty folder: merge into a new one")
    target = out.resolve()
    for folder in dirs:
        source = folder.resolve()
        if target == source or target.is_relative_to(source) or source.is_relative_to(target):
            raise UsageError(f"output {out} overlaps the shard folder {folder}")


def merge_runs(dirs: Sequence[Path], out: Path) -> MergeReport:
    """Merge the shard folders ``dirs`` into the new folder ``out`` (see the module docstring)."""
    if not dirs:
        raise UsageError("merge needs at least one shard folder")
    _check_out(out, dirs)
    runs = [read_shard(Path(d)) for d in dirs]
    _check_together(runs)
    results = _ordered_results(runs)
    manifest = _merged_manifest(runs, results)
    folders = _job_folders(runs)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.merge-{os.getpid()}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        tmp.mkdir()
        (tmp / outdir.LOCK_FILE).touch()  # the layout of a run's folder, lock file included
        for job_id, source in folders:
            shutil.copytree(source, tmp / job_id, symlinks=True)
        write_summary(tmp, results, total=len(results))
        write_manifest(tmp, manifest)
        if out.is_dir():
            out.rmdir()  # empty (checked above): the rename below puts the whole merge in its place
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return MergeReport(len(runs), len(results), manifest["failed"])


def _job_folders(runs: Sequence[ShardRun]) -> list[tuple[str, Path]]:
    """Each finished job's folder, checked complete before any is copied."""
    folders = []
    for run in runs:
        for row in run.results:
            if row.get("status") not in {"ok", "skipped"}:
                continue
            folder = run.folder / row["id"]
            if not outdir.is_ours(folder) or not all(
                (folder / n).is_file() for n in outdir.TREE_FILES
            ):
                raise MergeError(
                    f"{run.name}: job folder {folder} is missing or incomplete: rerun the shard with --resume"
                )
            folders.append((row["id"], folder))
    return folders
