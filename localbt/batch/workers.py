"""``localbt run --workers N``: the jobs of one batch over N worker processes on one machine.

Each worker is a fresh ``spawn`` process (no inherited llama.cpp or torch state, no forked
threads) that builds its pipelines once (``GeneratorFactory.open``) and runs jobs one at a time
with ``runner.run_one``, exactly as a one-process batch does, writing the job's folder itself.
The parent hands out jobs in job order, one per idle worker, and yields outcomes as they come;
``run_batch`` writes the summary and manifest in job order. So a job's bytes do not depend on N
or on the order in which jobs finish.

Failures: a job's error is its outcome, as always. A worker that dies (a crash in native code,
the OOM killer) loses only the job it was running, which is recorded as that job's error; a new
worker takes its place. Workers run in sessions of their own and ignore Ctrl-C: the parent stops
them, writes the summary of what is done and leaves a folder that ``--resume`` continues.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from localbt.batch.generators import GeneratorFactory
from localbt.batch.jobs import Job
from localbt.batch.runner import JobOutcome, run_one

#: Seconds a stopping worker gets to exit before it is terminated.
STOP_GRACE = 10.0


def threads_per_worker(total: int, workers: int) -> int:
    """Each worker's share of ``total`` decoder threads: ``total // workers``, at least 1."""
    return max(1, total // max(1, workers))


def _worker_main(conn: Connection, factory: GeneratorFactory) -> None:
    """A worker's loop: run each job sent, answer with its outcome; describe; stop."""
    # The parent decides what Ctrl-C stops. A session of its own keeps a terminal's Ctrl-C from
    # this worker's children too: Graphviz's dot exits on SIGINT, and the job would be written
    # without its picture and count as complete.
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    generators = factory.open()
    while True:
        try:
            message = conn.recv()
        except EOFError:  # the parent is gone
            return
        kind = message[0]
        if kind == "job":
            _, position, job, out, batch_options, resume = message
            outcome = run_one(
                job,
                Path(out),
                generators.generator_for,
                batch_options,
                resume=resume,
                model_identity=generators.model_identity,
            )
            conn.send(("done", position, outcome))
        elif kind == "describe":
            conn.send(("described", generators.describe()))
        else:
            return


@dataclass
class _Worker:
    process: Any  # multiprocessing's SpawnProcess
    conn: Connection
    busy: tuple[int, Job] | None = None


@dataclass
class WorkerPool:
    """N spawned workers as a ``run_batch`` executor; ``describe()`` after the run."""

    factory: GeneratorFactory
    workers: int
    context: str = "spawn"
    _described: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """The pipelines the workers loaded, by model name (for the manifest)."""
        return dict(sorted(self._described.items()))

    def _start(self) -> _Worker:
        ctx = multiprocessing.get_context(self.context)
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_worker_main, args=(child, self.factory), daemon=True)
        process.start()
        child.close()
        return _Worker(process, parent)

    def __call__(
        self,
        todo: Sequence[tuple[int, Job]],
        out: Path,
        batch_options: Mapping[str, Any],
        resume: bool,
    ) -> Iterator[tuple[int, JobOutcome]]:
        queue: list[tuple[int, Job]] = []
        for position, job in todo:
            if job.error is not None:  # a bad line needs no model: answered here, at once
                yield (
                    position,
                    run_one(
                        job,
                        out,
                        _no_generator,
                        batch_options,
                        resume=resume,
                        model_identity=lambda name: name,
                    ),
                )
            else:
                queue.append((position, job))
        queue.reverse()  # pop() from the end hands jobs out in job order
        pool: list[_Worker] = []
        try:
            pool = [self._start() for _ in range(min(self.workers, len(queue)))]
            while queue or any(w.busy for w in pool):
                for worker in pool:
                    if worker.busy is None and queue:
                        worker.busy = queue.pop()
                        position, job = worker.busy
                        self._send(
                            worker, ("job", position, job, str(out), dict(batch_options), resume)
                        )
                ready = wait(
                    [w.conn for w in pool if w.busy] + [w.process.sentinel for w in pool if w.busy]
                )
                for n, worker in enumerate(pool):
                    if worker.busy is None:
                        continue
                    if worker.conn in ready or worker.process.sentinel in ready:
                        result = self._receive(worker)
                        if result is None:  # the worker died with its job
                            yield self._lost(worker)
                            worker.conn.close()
                            pool[n] = self._start() if queue else worker
                            continue
                        worker.busy = None
                        yield result
            for worker in pool:
                self._collect_description(worker)
        finally:
            self._stop(pool)

    @staticmethod
    def _send(worker: _Worker, message: tuple[Any, ...]) -> None:
        try:
            worker.conn.send(message)
        except (BrokenPipeError, OSError):
            pass  # a dead worker shows up at its sentinel, with the job still ``busy``

    @staticmethod
    def _receive(worker: _Worker) -> tuple[int, JobOutcome] | None:
        try:
            kind, position, outcome = worker.conn.recv()
        except (EOFError, OSError):
            return None
        return position, outcome

    @staticmethod
    def _lost(worker: _Worker) -> tuple[int, JobOutcome]:
        worker.process.join(STOP_GRACE)
        assert worker.busy is not None
        position, job = worker.busy
        worker.busy = None
        code = worker.process.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        error = f"line {job.line}: worker process ended ({how}) while running this job"
        return position, JobOutcome(job.id, job.task, job.line, "error", error=error)

    def _collect_description(self, worker: _Worker) -> None:
        if not worker.process.is_alive():
            return
        try:
            worker.conn.send(("describe",))
            kind, described = worker.conn.recv()
        except (EOFError, OSError):
            return
        for name, description in described.items():
            self._described.setdefault(name, description)

    @staticmethod
    def _stop(pool: Sequence[_Worker]) -> None:
        for worker in pool:
            try:
                worker.conn.send(("stop",))
            except (BrokenPipeError, OSError):
                pass
        for worker in pool:
            worker.process.join(STOP_GRACE if not worker.busy else 0.5)
            if worker.process.is_alive():  # interrupted mid-job: --resume redoes that job
                worker.process.terminate()
                worker.process.join(STOP_GRACE)
            worker.conn.close()


def _no_generator(name: str | None) -> Any:
    raise AssertionError("a job with an error needs no generator")
