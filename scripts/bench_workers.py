"""``--workers``: 1 process x 2 threads against 2 processes x 1 thread, side by side (issue 26).

The 45 concept-coverage tasks (localbt/data/concepts*.tsv) with their own KB entries held out
(``Pipeline(holdout=True)``, the measure of docs/evaluation.md: tasks the KB does not hold),
default model and settings, run as one batch each way, one after the other in this process.
Prints wall seconds, jobs per hour, the median and maximum per-job seconds, and whether the tree
files of the two runs are byte-identical. Needs a quiet machine: about 15 minutes each way.

    .venv/bin/python scripts/bench_workers.py                  # 45 tasks, 2 threads total
    .venv/bin/python scripts/bench_workers.py --tasks 10 --total-threads 2
"""

from __future__ import annotations

import argparse
import io
import statistics
import tempfile
import time
from pathlib import Path

from localbt.batch.generators import PipelineFactory
from localbt.batch.jobs import Job
from localbt.batch.runner import Progress, run_batch
from localbt.batch.workers import WorkerPool, threads_per_worker
from localbt.evaluation.concepts import read_concepts
from localbt.text import slug

TREE_FILES = ("tree.json", "tree.xml", "tree.txt")


def _files(out: Path) -> dict[str, bytes]:
    return {
        f"{d.name}/{n}": (d / n).read_bytes()
        for d in sorted(out.iterdir())
        if d.is_dir()
        for n in TREE_FILES
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=45)
    parser.add_argument("--total-threads", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    tasks = [c.task for c in read_concepts()][: args.tasks]
    jobs = [Job(f"{n:03d}-{slug(t, 40, empty='task')}", t, n) for n, t in enumerate(tasks, 1)]
    with tempfile.TemporaryDirectory(prefix="localbt-workers-") as tmp:
        runs = {}
        for workers in (1, args.workers):
            threads = threads_per_worker(args.total_threads, workers)
            factory = PipelineFactory(threads=threads, holdout=True)
            out = Path(tmp) / f"w{workers}"
            began = time.monotonic()
            if workers == 1:
                local = factory.open()
                report = run_batch(
                    jobs,
                    out,
                    local.generator_for,
                    model_identity=local.model_identity,
                    progress=Progress(len(jobs), io.StringIO()),
                )
            else:
                local = factory.open()
                report = run_batch(
                    jobs,
                    out,
                    local.generator_for,
                    model_identity=local.model_identity,
                    progress=Progress(len(jobs), io.StringIO()),
                    executor=WorkerPool(factory, workers),
                )
            wall = time.monotonic() - began
            seconds = [o.seconds for o in report.outcomes if o.seconds is not None]
            runs[workers] = _files(out)
            print(
                f"{workers} x {threads} threads: {len(jobs)} jobs in {wall:.0f} s "
                f"({len(jobs) / wall * 3600:.0f} jobs/h), per job median {statistics.median(seconds):.1f} s, "
                f"max {max(seconds):.1f} s, failed {len(report.failed)}"
            )
        same = runs[1] == runs[args.workers]
        print(f"tree files byte-identical between the two runs: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
