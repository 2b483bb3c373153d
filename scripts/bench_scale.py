"""What in ``localbt run`` grows with the batch, measured with a scripted decoder (issue 26).

For each batch size: reading the jobs file, cutting one shard of 64, writing summary.json and a
shard's manifest.json (its job positions grow with the shard), the resume scan of a folder in
which every job is done (``run --resume`` skipping them all: fingerprint, completeness check,
tree.json read back), and merging 8 shard folders of the batch into one. Job folders are made
from one real job's files (copied, not fsynced: the scan is what is measured, not the writing).
Then the per-job bookkeeping of a fresh batch (render, atomic writes with fsync, the picture,
summary) with the scripted decoder, so that only localbt's own work is in the figure.

    .venv/bin/python scripts/bench_scale.py                       # 1,000 / 10,000 / 100,000
    .venv/bin/python scripts/bench_scale.py --jobs 1000 --fresh 200

Needs about 6 GB of free disk at 100,000 jobs (removed at the end).
"""

from __future__ import annotations

import argparse
import io
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from localbt.batch import outdir
from localbt.batch.jobs import Job, read_jobs
from localbt.batch.merge import merge_runs
from localbt.batch.runner import Progress, run_batch, write_manifest, write_summary
from localbt.batch.shard import Shard, select, shard_of
from localbt.generation.fragment import generate_fragment
from localbt.kb.store import load_kb
from localbt.llm.fake import FakeDecoder
from localbt.taskspec import parse_task
from localbt.tree import TaskTree

SHARDS = 8
_TARGET = re.compile(r"Target Task: (.*)\nProcedures:\n$")


def _answer(prompt: str) -> str:
    match = _TARGET.search(prompt)
    word = (re.findall(r"[A-Za-z]{3,}", match.group(1)) if match else ["item"])[-1]
    return f"Phase 1.\nStep 1. Pick the {word};\nStep 2. Lift the {word}.\nPhase 2.\nStep 1. Place the {word}.\n"


@dataclass
class _Result:
    tree: TaskTree
    calls: list[Any] = field(default_factory=list)


class ScriptedPipeline:
    """The real fragment code on the scripted decoder: no model, no encoder."""

    def __init__(self) -> None:
        self.decoder = FakeDecoder(_answer, model_id="fake")
        self.source = load_kb(None).get("wheel-assembly")

    def generate(self, task: str, **options: Any) -> _Result:
        first = len(self.decoder.calls)
        tree = generate_fragment(parse_task(task), self.source, self.decoder, score=0.5)
        return _Result(tree, list(self.decoder.calls[first:]))

    def forget_calls(self) -> None:
        self.decoder.calls.clear()


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    began = time.perf_counter()
    value = fn()
    return time.perf_counter() - began, value


def _quiet(n: int) -> Progress:
    return Progress(n, io.StringIO())


def _identity(name: str | None) -> object:
    return {"name": "fake"}


def _template(work: Path, pipeline: ScriptedPipeline) -> Path:
    """One real job folder, the model of every folder of the scan."""
    out = work / "template"
    run_batch(
        [Job("template", "Template task", 1)],
        out,
        lambda m: pipeline,
        progress=_quiet(1),
        model_identity=_identity,
    )
    return out / "template"


def _fill(folder: Path, jobs: list[Job], template: Path) -> None:
    """A done job folder per job: the template's files, with each job's own marker."""
    files = {p.name: p.read_bytes() for p in template.iterdir() if p.name != outdir.MARKER_FILE}
    folder.mkdir(parents=True, exist_ok=True)
    for job in jobs:
        job_dir = folder / job.id
        job_dir.mkdir()
        for name, data in files.items():
            (job_dir / name).write_bytes(data)
        print_ = outdir.fingerprint(job.task, {}, _identity(None))
        marker = (
            f'{{"fingerprint": "{print_}", "format": "{outdir.MARKER_FORMAT}", "id": "{job.id}"}}\n'
        )
        (job_dir / outdir.MARKER_FILE).write_text(marker, encoding="utf-8")


def _refuse(name: str | None) -> Any:
    raise AssertionError("a resumed job that is done needs no generator")


def measure(n: int, work: Path, pipeline: ScriptedPipeline, template: Path) -> None:
    jobs_file = work / f"jobs-{n}.txt"
    jobs_file.write_text(
        "".join(f"Task number {i} with the widget\n" for i in range(1, n + 1)), encoding="utf-8"
    )
    seconds, jobs = _timed(lambda: read_jobs(jobs_file))
    print(f"{n:>7} jobs: read_jobs {seconds:.3f} s")
    seconds, (part, record) = _timed(lambda: select(jobs, Shard(1, 64)))
    print(f"{n:>7} jobs: select shard 1/64 {seconds:.3f} s ({len(part)} jobs)")
    rows = [
        {
            "id": j.id,
            "task": j.task,
            "line": j.line,
            "status": "ok",
            "source": "wheel-assembly",
            "actions": 3,
            "seconds": 12.345,
        }
        for j in jobs
    ]
    top = work / f"top-{n}"
    top.mkdir()
    seconds, _ = _timed(lambda: write_summary(top, rows, total=n))
    print(
        f"{n:>7} jobs: write summary.json {seconds:.3f} s, {(top / 'summary.json').stat().st_size / 1e6:.1f} MB"
    )
    _, whole = select(jobs, Shard(1, 1))
    seconds, _ = _timed(
        lambda: write_manifest(top, {"format": "localbt.manifest/1", "shard": whole})
    )
    print(
        f"{n:>7} jobs: write manifest.json of shard 1/1 {seconds:.3f} s, "
        f"{(top / 'manifest.json').stat().st_size / 1e6:.2f} MB (a plain run's: constant)"
    )
    shutil.rmtree(top)

    scan = work / f"scan-{n}"
    seconds, _ = _timed(lambda: _fill(scan, jobs, template))
    print(f"{n:>7} jobs: made {n} done job folders in {seconds:.1f} s (setup, not localbt)")
    seconds, report = _timed(
        lambda: run_batch(
            jobs, scan, _refuse, resume=True, progress=_quiet(n), model_identity=_identity
        )
    )
    assert all(o.status == "skipped" for o in report.outcomes)
    print(f"{n:>7} jobs: resume scan, all done {seconds:.2f} s ({seconds / n * 1e3:.3f} ms a job)")

    shard_dirs = []
    for k in range(1, SHARDS + 1):
        part, record = select(jobs, Shard(k, SHARDS))
        folder = work / f"shard-{n}-{k}"
        folder.mkdir()
        for job in part:  # hard links: the shard folders cost inodes, not another copy
            (folder / job.id).mkdir()
            for f in (scan / job.id).iterdir():
                os.link(f, folder / job.id / f.name)
        run_batch(
            part,
            folder,
            _refuse,
            resume=True,
            progress=_quiet(len(part)),
            model_identity=_identity,
            manifest_fields={"shard": record},
        )
        shard_dirs.append(folder)
    assert sum(shard_of(j.id, SHARDS) == 1 for j in jobs) == len(select(jobs, Shard(1, SHARDS))[0])
    merged = work / f"merged-{n}"
    seconds, _ = _timed(lambda: merge_runs(shard_dirs, merged))
    print(
        f"{n:>7} jobs: merge of {SHARDS} shards {seconds:.2f} s ({seconds / n * 1e3:.3f} ms a job)"
    )
    for folder in [scan, merged, *shard_dirs]:
        shutil.rmtree(folder)


def fresh(n: int, work: Path, pipeline: ScriptedPipeline) -> None:
    jobs = [Job(f"{i:06d}", f"Task number {i} with the widget", i) for i in range(1, n + 1)]
    out = work / "fresh"
    seconds, report = _timed(
        lambda: run_batch(
            jobs, out, lambda m: pipeline, progress=_quiet(n), model_identity=_identity
        )
    )
    assert not report.failed
    picture = "with" if shutil.which("dot") else "without"
    print(
        f"fresh batch of {n} jobs, scripted decoder, {picture} tree.svg: {seconds:.2f} s "
        f"({seconds / n * 1e3:.1f} ms a job of localbt's own work)"
    )
    shutil.rmtree(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, nargs="+", default=[1_000, 10_000, 100_000])
    parser.add_argument("--fresh", type=int, default=500, help="jobs of the fresh batch (0: skip)")
    args = parser.parse_args()
    pipeline = ScriptedPipeline()
    with tempfile.TemporaryDirectory(prefix="localbt-scale-") as tmp:
        work = Path(tmp)
        template = _template(work, pipeline)
        for n in args.jobs:
            measure(n, work, pipeline, template)
        if args.fresh:
            fresh(args.fresh, work, pipeline)


if __name__ == "__main__":
    main()
