#!/usr/bin/env python3
"""A batch of 100 jobs in one process: resident memory after every job, and the cost of writing
the summary as the batch grows.

The jobs are the 30 evaluation targets, the 45 concept-coverage tasks and 25 of the targets again
asked "in 2 phases" (so that a KB entry of the task cannot be reused as it is and the model runs),
through ``localbt.batch.runner.run_batch`` with the default pipeline: what ``localbt run`` does.
Memory is the process's resident set (``/proc/self/statm``) after each job; it should stay flat
once the models are loaded. The summary part writes ``summary.json`` for synthetic reports of 1k,
10k and 100k jobs: its time should grow linearly.

    .venv/bin/python scripts/bench_memory.py                 # 100 jobs (about 15 minutes)
    .venv/bin/python scripts/bench_memory.py --jobs 20
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

from localbt.batch.jobs import Job
from localbt.batch.runner import BatchReport, JobOutcome, Progress, _write_summary, run_batch
from localbt.evaluation.concepts import read_concepts
from localbt.evaluation.tasks import read_tasks
from localbt.pipeline import Pipeline


def rss_mb() -> float:
    """Resident set size of this process now, in MB."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


class MemoryProgress(Progress):
    """Progress that also records the resident memory after every job."""

    def __init__(self, total: int) -> None:
        super().__init__(total, stream=sys.stdout)
        self.rss: list[float] = []

    def update(self, outcome: JobOutcome) -> None:
        super().update(outcome)
        self.rss.append(rss_mb())


def the_jobs(n: int) -> list[Job]:
    tasks = [t.task for t in read_tasks()] + [t.task for t in read_concepts()]
    tasks += [f"{t.task} in 2 phases" for t in read_tasks() if "phase" not in t.task][:25]
    return [Job(id=f"{i:03d}", task=task, line=i) for i, task in enumerate(tasks[:n], 1)]


def summary_seconds(n: int, folder: Path) -> float:
    report = BatchReport(
        [
            JobOutcome(
                id=f"{i:06d}",
                task=f"Task number {i}",
                line=i,
                status="ok",
                source="wheel-assembly",
                actions=12,
                seconds=1.5,
            )
            for i in range(n)
        ]
    )
    start = time.perf_counter()
    _write_summary(folder, report, total=n)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=100)
    args = ap.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    jobs = the_jobs(args.jobs)
    pipe = Pipeline()
    progress = MemoryProgress(len(jobs))
    with tempfile.TemporaryDirectory() as tmp:
        began = time.monotonic()
        report = run_batch(jobs, Path(tmp) / "batch", lambda model: pipe, progress=progress)
        elapsed = time.monotonic() - began
        rss = progress.rss
        print()
        print(f"{len(jobs)} jobs in {elapsed:.0f} s, {len(report.failed)} failed")
        marks = sorted({0, 9, len(rss) // 2, len(rss) - 1} & set(range(len(rss))))
        print("resident memory after job " + ", ".join(f"{i + 1}: {rss[i]:.0f} MB" for i in marks))
        tail = rss[min(9, len(rss) - 1) :]
        print(
            f"from job 10 on: min {min(tail):.0f} MB, max {max(tail):.0f} MB, growth "
            f"{tail[-1] - tail[0]:+.0f} MB; peak {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
        )
        for n in (1_000, 10_000, 100_000):
            print(f"summary.json of {n:,} jobs written in {summary_seconds(n, Path(tmp)):.3f} s")
    return 1 if report.failed else 0


if __name__ == "__main__":
    sys.exit(main())
