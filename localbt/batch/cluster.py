"""A batch on a Dask cluster (``localbt run --dask ADDRESS``, or ``run_on_dask`` from Python).

Each job is one Dask task, ``run_one`` on a worker, which writes the job's folder into ``DIR``
itself: the workers must see ``DIR`` at the same path (a shared filesystem, as on a Slurm
cluster). The client, where ``run_batch`` runs, holds the folder's lock and writes the summary
and manifest in job order. A worker process keeps its pipelines loaded across tasks in a cache
keyed by the (picklable, hashable) ``GeneratorFactory``, so a model loads once per worker, not
once per job; jobs in one worker process run one at a time (a decoder is not thread-safe), so a
Dask worker should have one thread and ``--threads`` decoder threads.

Dask rather than Ray: Dask distributed is pure Python (a small install that pip resolves from
wheels, no service of its own), a test can start a real ``LocalCluster`` of processes, and its
scheduler already reschedules the task of a worker that died; a task that keeps killing workers
comes back as that job's error. Nothing is retried here that Dask has not.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from localbt.batch.generators import GeneratorFactory, Generators
from localbt.batch.jobs import Job
from localbt.batch.manifest import describe_environment
from localbt.batch.runner import BatchReport, JobOutcome, Progress, run_batch, run_one
from localbt.errors import UsageError, shown

#: Seconds to wait for a scheduler before giving up (a wrong address fails fast).
CONNECT_TIMEOUT = 10.0

_OPEN: dict[GeneratorFactory, tuple[Generators, threading.Lock]] = {}
_OPEN_LOCK = threading.Lock()


def _generators(factory: GeneratorFactory) -> tuple[Generators, threading.Lock]:
    """This worker process's pipelines for ``factory``, built on its first task."""
    with _OPEN_LOCK:
        if factory not in _OPEN:
            _OPEN[factory] = (factory.open(), threading.Lock())
        return _OPEN[factory]


def _run_task(
    factory: GeneratorFactory, job: Job, out: str, batch_options: Mapping[str, Any], resume: bool
) -> JobOutcome:
    """One job on a Dask worker, with the worker's cached pipelines."""
    generators, lock = _generators(factory)
    with lock:
        return run_one(
            job,
            Path(out),
            generators.generator_for,
            batch_options,
            resume=resume,
            model_identity=generators.model_identity,
        )


def _describe_task(factory: GeneratorFactory) -> dict[str, Any]:
    """What this worker loaded for ``factory`` (nothing when it ran no job)."""
    with _OPEN_LOCK:
        opened = _OPEN.get(factory)
    return opened[0].describe() if opened is not None else {}


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise UsageError("--dask needs Dask distributed: pip install 'localbt[cluster]'") from None
    return distributed


@dataclass
class DaskExecutor:
    """Jobs as Dask tasks, as a ``run_batch`` executor; ``describe()`` after the run."""

    client: Any
    factory: GeneratorFactory
    own_client: bool = False
    _described: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def connect(cls, address: str, factory: GeneratorFactory) -> DaskExecutor:
        """A client of the scheduler at ``address``; one line when it cannot be reached."""
        distributed = _import_distributed()
        try:
            client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UsageError(
                f"cannot reach the Dask scheduler at {shown(address)}: {exc}"
            ) from None
        return cls(client, factory, own_client=True)

    def close(self) -> None:
        if self.own_client:
            self.client.close()

    def describe(self) -> dict[str, Any]:
        """The pipelines the workers loaded, by model name (for the manifest)."""
        return dict(sorted(self._described.items()))

    def __call__(
        self,
        todo: Sequence[tuple[int, Job]],
        out: Path,
        batch_options: Mapping[str, Any],
        resume: bool,
    ) -> Iterator[tuple[int, JobOutcome]]:
        distributed = _import_distributed()
        where = str(Path(out).resolve())
        salt = hashlib.sha256(where.encode("utf-8", "backslashreplace")).hexdigest()[:12]
        futures: dict[Any, tuple[int, Job]] = {}
        try:
            for position, job in todo:
                future = self.client.submit(
                    _run_task,
                    self.factory,
                    job,
                    where,
                    dict(batch_options),
                    resume,
                    key=f"localbt-{salt}-{position}",
                    pure=False,
                )
                futures[future] = (position, job)
            for future in distributed.as_completed(list(futures), loop=self.client.loop):
                position, job = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # a worker that died with the job, a lost task
                    reason = f"{type(exc).__name__}: {shown(str(exc), 200)}"
                    outcome = JobOutcome(
                        job.id,
                        job.task,
                        job.line,
                        "error",
                        error=f"line {job.line}: on the cluster: {reason}",
                    )
                yield position, outcome
            described = self.client.run(_describe_task, self.factory)
            for per_worker in described.values():
                for name, description in per_worker.items():
                    self._described.setdefault(name, description)
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:  # interrupted: nothing more is started; --resume continues
                self.client.cancel(pending)


def run_on_dask(
    jobs: Sequence[Job],
    out: Path,
    client: Any,
    factory: GeneratorFactory,
    *,
    options: Mapping[str, Any] | None = None,
    resume: bool = False,
    force: bool = False,
    progress: Progress | None = None,
    manifest_fields: Mapping[str, Any] | None = None,
) -> BatchReport:
    """``run_batch`` with every job on the Dask ``client``'s cluster; the manifest describes the
    environment of this process and the pipelines the workers loaded."""
    executor = DaskExecutor(client, factory)
    local = factory.open()
    return run_batch(
        jobs,
        out,
        local.generator_for,
        options=options,
        resume=resume,
        force=force,
        progress=progress,
        model_identity=local.model_identity,
        executor=executor,
        manifest_extra=lambda: describe_environment(executor.describe()),
        manifest_fields=manifest_fields,
    )
