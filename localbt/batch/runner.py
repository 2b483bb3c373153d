"""``localbt run``: a batch of jobs into one output folder, resumable and reproducible.

Layout of the output folder::

    DIR/<job-id>/tree.json tree.xml tree.txt calls.jsonl [tree.svg]
    DIR/summary.json  DIR/manifest.json

Nothing is ever half-written: a job's files are written into ``DIR/.partial-<id>/`` and the
folder is renamed to ``DIR/<id>/`` in one step, so a job folder exists only when complete. A
killed batch rerun with ``--resume`` removes partial folders, skips jobs whose folder is complete
and made from the same inputs (``localbt.batch.outdir``) and redoes the rest. One job's failure,
whatever it is, is recorded in the summary and the batch goes on. The tree files depend only on
the inputs; timestamps live in ``manifest.json`` alone.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from localbt.batch import outdir
from localbt.batch.jobs import Job, check_options
from localbt.config import VERSION
from localbt.errors import LocalBTError, UsageError, shown
from localbt.files import atomic_write_bytes, atomic_write_text
from localbt.formats import render, treejson
from localbt.formats.dispatch import render_text
from localbt.tree import TaskTree, actions

TREE_FILES = outdir.TREE_FILES
#: The summary is rewritten after a job at most this often (seconds), and once at the end, so a
#: batch of many instant jobs (invalid lines, skipped jobs) costs linear time, not quadratic.
SUMMARY_EVERY = 1.0
#: ... and no sooner than this many times as long as the last rewrite took: a summary of 100,000
#: rows takes most of a second to write (fsync included), so a fixed interval alone would let
#: the rewrites take a share of the batch that grows with its size (scripts/bench_scale.py).
SUMMARY_BACKOFF = 10.0
PARTIAL_PREFIX = ".partial-"
OLD_PREFIX = ".old-"


class GenerationResultLike(Protocol):
    tree: TaskTree
    calls: Sequence[Any]


class TreeGenerator(Protocol):
    """What a batch needs of the pipeline: one call per job (see ``localbt.pipeline``)."""

    def generate(self, task: str, **options: Any) -> GenerationResultLike: ...


@dataclass
class JobOutcome:
    """What the summary says of one job."""

    id: str
    task: str
    line: int
    status: str  # "ok", "error", "skipped" (finished in an earlier run)
    error: str | None = None
    source: str | None = None
    actions: int | None = None
    seconds: float | None = None
    #: Lines for stderr, not the summary: what repair changed in the tree (``plan_lines``).
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"id": self.id, "task": self.task, "line": self.line, "status": self.status}
        for key in ("error", "source", "actions", "seconds"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        return out


@dataclass
class BatchReport:
    outcomes: list[JobOutcome] = field(default_factory=list)

    @property
    def failed(self) -> list[JobOutcome]:
        return [o for o in self.outcomes if o.status == "error"]


def plan_lines(plan: Any) -> list[str]:
    """What the physical check did to a tree, one stderr line each: every node repair inserted
    or removed, or (``--no-repair``) every violation left in it."""
    if plan is None:
        return []
    if plan.repaired:
        lines = [f"repair: {c.line()}" for c in plan.changes]
        return lines + [f"repair: left: {v.line()}" for v in plan.remaining]
    return [f"note: cannot run where it stands (--no-repair): {v.line()}" for v in plan.violations]


def _dumps(obj: object) -> str:
    return json.dumps(obj, indent=2, ensure_ascii=False, sort_keys=False) + "\n"


def render_job_files(result: GenerationResultLike) -> dict[str, str]:
    """The text of every tree file of a job; the same result always gives the same bytes."""
    fragment = getattr(result, "fragment", None) or result.tree
    palette = getattr(getattr(result, "construction", None), "palette", None)
    files = {
        "tree.json": render_text(result.tree, "json"),
        "tree.xml": render_text(result.tree, "xml", palette=palette),
        "tree.txt": render_text(fragment, "txt"),
        "calls.jsonl": "".join(
            json.dumps(call.to_json(), ensure_ascii=False, sort_keys=True) + "\n" for call in result.calls
        ),
    }
    return files


def _picture(tree: TaskTree) -> tuple[str, bytes] | None:
    """An SVG of the tree where Graphviz is installed; ``None`` where it is not."""
    if shutil.which("dot") is None:
        return None
    try:
        return "tree.svg", render.render_image(tree, "svg")
    except LocalBTError:
        return None


def prepare_out_dir(out: Path, *, resume: bool, force: bool) -> None:
    """Refuse to mix a new batch into an old one unless asked; make the folder."""
    if resume and force:
        raise UsageError("--resume and --force contradict each other: choose one")
    if out.exists() and not out.is_dir():
        raise UsageError(f"output {out} exists and is not a folder")
    if out.is_dir() and not (resume or force) and any(p.name != outdir.LOCK_FILE for p in out.iterdir()):
        raise UsageError(f"output folder {out} is not empty: pass --resume to continue it or --force to overwrite")
    out.mkdir(parents=True, exist_ok=True)


def _commit_job_dir(partial: Path, final: Path) -> None:
    """Move a finished job folder into place (replacing an older one localbt made)."""
    if final.exists() or final.is_symlink():
        outdir.check_replaceable(final)
        old = final.with_name(f"{OLD_PREFIX}{final.name}")
        outdir.remove_own(old)
        os.rename(final, old)
        os.rename(partial, final)
        shutil.rmtree(old)
    else:
        os.rename(partial, final)
    _fsync_dir(final.parent)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_job_files(
    folder: Path, result: GenerationResultLike, files: Mapping[str, str] | None = None
) -> None:
    """Every file of one result (``files``: already rendered) into ``folder``, each atomically."""
    for name, text in (files if files is not None else render_job_files(result)).items():
        atomic_write_text(folder / name, text)
    picture = _picture(result.tree)
    if picture is not None:
        name, data = picture
        atomic_write_bytes(folder / name, data)


def write_job(out: Path, job: Job, result: GenerationResultLike, print_: str | None = None) -> Path:
    """Write every file of ``job`` into a marked partial folder, then rename it into place.

    The files are rendered first (a tree no format can carry fails before a folder exists), and
    a write that fails (a full disk) removes the partial folder: a failed job leaves nothing."""
    final = out / job.id
    outdir.check_replaceable(final)  # before the work of writing, not after
    files = render_job_files(result)
    partial = out / f"{PARTIAL_PREFIX}{job.id}"
    if partial.is_dir() and not partial.is_symlink() and not any(partial.iterdir()):
        partial.rmdir()  # killed between mkdir and marking
    outdir.remove_own(partial)
    partial.mkdir(parents=True)
    try:
        outdir.mark(partial, job.id, print_)
        write_job_files(partial, result, files)
    except Exception:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    _commit_job_dir(partial, final)
    return final


def _outcome_from_folder(job: Job, job_dir: Path) -> JobOutcome:
    return _tree_outcome(job, "skipped", treejson.read_tree(job_dir / "tree.json"))


def _tree_outcome(job: Job, status: str, tree: TaskTree, **extra: Any) -> JobOutcome:
    """The outcome of a job that has a tree: its source and Action count go in the summary."""
    return JobOutcome(
        job.id,
        job.task,
        job.line,
        status,
        source=tree.source.id if tree.source else None,
        actions=len(actions(tree.root)),
        **extra,
    )


class Progress:
    """A bar with ETA on a terminal, plain lines otherwise (logs, CI)."""

    def __init__(self, total: int, stream: Any = None) -> None:
        self.total = total
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self.start = time.monotonic()

    def update(self, outcome: JobOutcome) -> None:
        self.done += 1
        elapsed = time.monotonic() - self.start
        rate = elapsed / self.done if self.done else 0.0
        eta = rate * (self.total - self.done)
        label = f"{outcome.id} {outcome.status}"
        if outcome.error:
            label += f": {outcome.error}"
        if self.tty:
            width = 24
            filled = int(width * self.done / max(1, self.total))
            bar = "#" * filled + "-" * (width - filled)
            self.stream.write(f"\r[{bar}] {self.done}/{self.total} ETA {eta:5.0f}s  {label[:60]:<60}")
            if self.done == self.total:
                self.stream.write("\n")
        else:
            self.stream.write(f"[{self.done}/{self.total}] {label} (ETA {eta:.0f}s)\n")
        self.stream.flush()

    def notes(self, outcome: JobOutcome) -> None:
        """A job's notes (repairs), also under ``--quiet``, as ``generate`` prints them."""
        for line in outcome.notes:
            self.stream.write(f"localbt: {outcome.id}: {line}\n")
        if outcome.notes:
            self.stream.flush()


def run_batch(
    jobs: Sequence[Job],
    out: Path,
    generator_for: Callable[[str | None], TreeGenerator],
    *,
    options: Mapping[str, Any] | None = None,
    resume: bool = False,
    force: bool = False,
    manifest_extra: Callable[[], Mapping[str, Any]] | None = None,
    progress: Progress | None = None,
    model_identity: Callable[[str | None], object] | None = None,
    executor: Executor | None = None,
    manifest_fields: Mapping[str, Any] | None = None,
) -> BatchReport:
    """Run ``jobs`` into ``out``. ``generator_for(model)`` returns the (cached) pipeline of a
    model name, so each model loads once per batch. Batch-wide ``options`` are overridden by
    a job's own. Errors of one job are recorded, never raised. ``model_identity(model)`` says
    what a model name stands for (its file and digest) in the jobs' fingerprints.

    ``executor`` runs the jobs elsewhere (worker processes, ``localbt.batch.workers``) and
    yields their outcomes in any order; the summary and manifest are written here, in job order,
    whatever order the jobs finish in. ``manifest_fields`` go into the manifest as they are
    (``shard``: which part of a larger batch this run is)."""
    try:
        batch_options = check_options(dict(options or {}))
    except ValueError as exc:
        raise UsageError(f"batch option: {exc}") from None
    prepare_out_dir(out, resume=resume, force=force)
    identity = model_identity or (lambda name: name)
    if executor is None:
        executor = _serial_executor(generator_for, identity)
    with outdir.locked(out):
        outdir.clear_leftovers(out, PARTIAL_PREFIX, OLD_PREFIX)
        return _run_locked(jobs, out, executor, batch_options, resume=resume,
                           manifest_extra=manifest_extra, progress=progress or Progress(len(jobs)),
                           manifest_fields=manifest_fields or {})


#: Runs jobs (each with its position in the batch) into ``out`` and yields each one's position
#: and outcome as it finishes, in any order. Arguments: the jobs, ``out``, the batch-wide options
#: and ``resume``.
Executor = Callable[
    [Sequence[tuple[int, Job]], Path, Mapping[str, Any], bool], Iterator[tuple[int, "JobOutcome"]]
]


def _serial_executor(
    generator_for: Callable[[str | None], TreeGenerator], model_identity: Callable[[str | None], object]
) -> Executor:
    """The jobs one after the other in this process, in job order."""

    def execute(
        todo: Sequence[tuple[int, Job]], out: Path, batch_options: Mapping[str, Any], resume: bool
    ) -> Iterator[tuple[int, JobOutcome]]:
        for position, job in todo:
            yield position, run_one(job, out, generator_for, batch_options, resume=resume,
                                    model_identity=model_identity)

    return execute


def _run_locked(
    jobs: Sequence[Job],
    out: Path,
    executor: Executor,
    batch_options: Mapping[str, Any],
    *,
    resume: bool,
    manifest_extra: Callable[[], Mapping[str, Any]] | None,
    progress: Progress,
    manifest_fields: Mapping[str, Any],
) -> BatchReport:
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    slots: list[JobOutcome | None] = [None] * len(jobs)
    last_summary = float("-inf")
    last_cost = 0.0

    def done() -> BatchReport:
        return BatchReport([o for o in slots if o is not None])

    try:
        for position, outcome in executor(list(enumerate(jobs)), out, batch_options, resume):
            slots[position] = outcome
            progress.update(outcome)
            progress.notes(outcome)
            if time.monotonic() - last_summary >= max(SUMMARY_EVERY, SUMMARY_BACKOFF * last_cost):
                began = time.monotonic()
                _write_summary(out, done(), total=len(jobs))
                last_summary = time.monotonic()
                last_cost = last_summary - began
    except KeyboardInterrupt:
        # Ctrl-C: the summary says what is done; ``--resume`` does the rest.
        _write_summary(out, done(), total=len(jobs))
        raise
    report = done()
    _write_summary(out, report, total=len(jobs))
    manifest = {
        "format": "localbt.manifest/1",
        "program": "localbt",
        "version": VERSION,
        "started": started,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "options": batch_options,
        "jobs": len(jobs),
        "failed": len(report.failed),
        **manifest_fields,
    }
    if manifest_extra is not None:
        try:
            manifest.update(manifest_extra())
        except Exception as exc:  # the manifest is written whatever the environment says
            manifest["environment_error"] = f"{type(exc).__name__}: {shown(str(exc), 200)}"
    write_manifest(out, manifest)
    return report


def write_manifest(out: Path, manifest: Mapping[str, Any]) -> None:
    """``DIR/manifest.json``, atomically, in the one layout every run and merge uses."""
    atomic_write_text(out / "manifest.json", _dumps(manifest))


def run_one(
    job: Job,
    out: Path,
    generator_for: Callable[[str | None], TreeGenerator],
    batch_options: Mapping[str, Any],
    *,
    resume: bool,
    model_identity: Callable[[str | None], object],
) -> JobOutcome:
    """One job into ``out/<id>/`` (or skipped, under ``resume``, when done before); its outcome.
    Public so that worker processes run a job exactly as the batch itself does."""
    if job.error is not None:
        return JobOutcome(job.id, job.task, job.line, "error", error=job.error)
    job_dir = out / job.id
    merged = {**batch_options, **job.options}
    model = merged.pop("model", None)
    began = time.monotonic()
    try:
        print_ = outdir.fingerprint(job.task, merged, model_identity(model))
        if resume and outdir.is_complete(job_dir, print_):
            try:
                return _outcome_from_folder(job, job_dir)
            except (LocalBTError, ValueError, RecursionError):
                pass  # a folder we cannot read back is redone
        outdir.check_replaceable(job_dir)  # before the work, not after
        generator = generator_for(model)
        try:
            result = generator.generate(job.task, **merged)
        finally:
            # The job's calls are in its result: the generator's own record of them would grow
            # with every job of a long batch (measured: scripts/bench_memory.py).
            forget = getattr(generator, "forget_calls", None)
            if forget is not None:
                forget()
        write_job(out, job, result, print_)
    except LocalBTError as exc:
        return JobOutcome(job.id, job.task, job.line, "error", error=f"line {job.line}: {exc}")
    except OSError as exc:
        where = exc.filename or job_dir
        return JobOutcome(job.id, job.task, job.line, "error", error=f"line {job.line}: {where}: {exc.strerror or exc}")
    except Exception as exc:  # one job's bug or bad input never ends the batch
        reason = f"{type(exc).__name__}: {shown(str(exc), 200)}"
        return JobOutcome(job.id, job.task, job.line, "error", error=f"line {job.line}: internal error: {reason}")
    return _tree_outcome(
        job,
        "ok",
        result.tree,
        seconds=round(time.monotonic() - began, 3),
        notes=plan_lines(getattr(result, "plan", None)),
    )


def _write_summary(out: Path, report: BatchReport, *, total: int) -> None:
    write_summary(out, [o.to_json() for o in report.outcomes], total=total)


def write_summary(out: Path, results: Sequence[Mapping[str, Any]], *, total: int) -> None:
    """``DIR/summary.json`` from the jobs' summary rows (``JobOutcome.to_json``), in job order;
    a merge of shards writes its summary through here too, so the bytes cannot drift."""
    summary = {
        "format": "localbt.summary/1",
        "jobs": total,
        "done": len(results),
        "ok": sum(r["status"] in {"ok", "skipped"} for r in results),
        "failed": sum(r["status"] == "error" for r in results),
        "results": list(results),
    }
    # A lone surrogate that slipped into a message is escaped, never a reason to lose the summary.
    atomic_write_bytes(out / "summary.json", _dumps(summary).encode("utf-8", "backslashreplace"))


def summary_table(report: BatchReport) -> str:
    """The table printed at the end of a batch."""
    rows = [("id", "status", "actions", "source", "seconds")]
    for o in report.outcomes:
        rows.append(
            (
                o.id,
                o.status if not o.error else f"error: {o.error}"[:70],
                "" if o.actions is None else str(o.actions),
                o.source or "",
                "" if o.seconds is None else f"{o.seconds:.1f}",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]
    ok = sum(o.status in {"ok", "skipped"} for o in report.outcomes)
    lines.append(f"{ok} ok, {len(report.failed)} failed, {len(report.outcomes)} jobs")
    return "\n".join(lines)
