"""``--workers N``: the same bytes as one process, whatever N and the finishing order; a crash
or a bad job loses nothing else; Ctrl-C leaves a folder that ``--resume`` finishes."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from batch_fakes import ScriptedFactory, folder_bytes

from localbt.batch.jobs import Job
from localbt.batch.runner import BatchReport, Progress, run_batch
from localbt.batch.workers import WorkerPool, threads_per_worker
from localbt.cli import main

TESTS = Path(__file__).resolve().parent
JOBS = [
    Job("desk", "Desk assembly SLOW", 1),
    Job("tea", "Make tea with a kettle", 2),
    Job("fail", "FAIL this one", 3),
    Job("boxes", "Pack shoes into boxes", 4, {"phases": 2}),
    Job("bad", "", 5, error="jobs.jsonl:5: blank or missing 'task'"),
    Job("wheel", "Wheel assembly SLOW", 6),
    Job("cups", "Stack the cups", 7),
    Job("plates", "Sort the plates", 8, {"model": "other"}),
]

PLAIN = ScriptedFactory()


def _plain(out: Path, jobs: list[Job] = JOBS, factory: ScriptedFactory = PLAIN) -> BatchReport:
    gens = factory.open()
    return run_batch(
        jobs,
        out,
        gens.generator_for,
        model_identity=gens.model_identity,
        progress=Progress(len(jobs), io.StringIO()),
        manifest_extra=lambda: {"pipelines": gens.describe()},
    )


def _workers(
    out: Path, n: int, jobs: list[Job] = JOBS, factory: ScriptedFactory = PLAIN, **kw: object
) -> BatchReport:
    pool = WorkerPool(factory, n)
    gens = factory.open()
    return run_batch(
        jobs,
        out,
        gens.generator_for,
        model_identity=gens.model_identity,
        progress=Progress(len(jobs), io.StringIO()),
        executor=pool,
        manifest_extra=lambda: {"pipelines": pool.describe()},
        **kw,
    )  # type: ignore[arg-type]


@pytest.mark.parametrize("n", [2, 3])
def test_workers_give_the_bytes_of_one_process(tmp_path: Path, n: int) -> None:
    _plain(tmp_path / "plain")
    report = _workers(tmp_path / "workers", n)
    assert [o.id for o in report.outcomes] == [j.id for j in JOBS]  # job order, not finishing order
    assert [o.status for o in report.outcomes] == [
        "ok",
        "ok",
        "error",
        "ok",
        "error",
        "ok",
        "ok",
        "ok",
    ]
    plain, workers = folder_bytes(tmp_path / "plain"), folder_bytes(tmp_path / "workers")
    assert sorted(plain) == sorted(workers)
    for name in plain:
        assert workers[name] == plain[name], name
    manifest = json.loads((tmp_path / "workers" / "manifest.json").read_text())
    assert sorted(manifest["pipelines"]) == ["None", "other"]


def test_jobs_finish_out_of_order_and_the_summary_stays_in_job_order(tmp_path: Path) -> None:
    seen: list[str] = []

    class Record(Progress):
        def update(self, outcome):  # type: ignore[no-untyped-def]
            seen.append(outcome.id)

    pool = WorkerPool(ScriptedFactory(), 2)
    jobs = [j for j in JOBS if j.error is None and "FAIL" not in j.task]
    run_batch(
        jobs, tmp_path / "out", None, executor=pool, progress=Record(len(jobs), io.StringIO())
    )  # type: ignore[arg-type]
    assert seen != [j.id for j in jobs]  # "desk" (slow) finished after the jobs behind it
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [r["id"] for r in summary["results"]] == [j.id for j in jobs]


def test_a_worker_crash_loses_only_its_job(tmp_path: Path) -> None:
    jobs = [*JOBS[:3], Job("crash", "CRASH here", 9), *JOBS[3:]]
    factory = ScriptedFactory(crash=True)
    report = _workers(tmp_path / "workers", 2, jobs, factory)
    crashed = next(o for o in report.outcomes if o.id == "crash")
    assert crashed.status == "error"
    assert crashed.error == "line 9: worker process ended (exit code 3) while running this job"
    assert [o.status for o in report.outcomes if o.id != "crash"] == [
        "ok",
        "ok",
        "error",
        "ok",
        "error",
        "ok",
        "ok",
        "ok",
    ]
    _plain(tmp_path / "plain", [j for j in jobs if j.id != "crash"], factory)
    plain, workers = folder_bytes(tmp_path / "plain"), folder_bytes(tmp_path / "workers")
    assert {k: v for k, v in workers.items() if not k.endswith(".json") or "/" in k} == {
        k: v for k, v in plain.items() if not k.endswith(".json") or "/" in k
    }


def test_workers_resume_a_finished_folder_without_redoing_it(tmp_path: Path) -> None:
    _workers(tmp_path / "out", 2)
    before = folder_bytes(tmp_path / "out")
    report = _workers(tmp_path / "out", 2, resume=True)
    assert [o.status for o in report.outcomes if o.status != "error"] == ["skipped"] * 6
    after = folder_bytes(tmp_path / "out")
    assert {k: v for k, v in after.items() if "/" in k} == {
        k: v for k, v in before.items() if "/" in k
    }


def test_threads_per_worker_share_the_cores() -> None:
    assert [threads_per_worker(8, n) for n in (1, 2, 3, 8, 16)] == [8, 4, 2, 1, 1]
    assert threads_per_worker(2, 2) == 1


_INTERRUPTED_RUN = """
import io, sys
from pathlib import Path
sys.path.insert(0, {tests!r})
from batch_fakes import ScriptedFactory
from localbt.batch.jobs import Job
from localbt.batch.runner import Progress, run_batch
from localbt.batch.workers import WorkerPool

if __name__ == "__main__":
    jobs = [Job(f"j{{i}}", f"Task number {{i}} SLOW", i) for i in range(1, 9)]
    pool = WorkerPool(ScriptedFactory(), 2)
    resume = sys.argv[2] == "resume"
    run_batch(jobs, Path(sys.argv[1]), None, executor=pool, resume=resume,
              progress=Progress(len(jobs), sys.stderr))
"""


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_leaves_a_folder_that_resume_finishes(tmp_path: Path) -> None:
    script = tmp_path / "interrupted.py"
    script.write_text(_INTERRUPTED_RUN.format(tests=str(TESTS)), encoding="utf-8")
    out = tmp_path / "out"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(TESTS.parent), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.Popen(
        [sys.executable, str(script), str(out), "fresh"],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # A terminal's program takes Ctrl-C by default; a test run started in the background
        # (``cmd &`` in a script) inherits SIGINT ignored, and so would its child.
        preexec_fn=_default_sigint,
    )
    assert proc.stderr is not None
    line = proc.stderr.readline()  # the first finished job: "[1/8] j... ok"
    assert "[1/8]" in line, line
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    summary = json.loads((out / "summary.json").read_text())
    assert 1 <= summary["done"] < 8
    done = subprocess.run(
        [sys.executable, str(script), str(out), "resume"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads((out / "summary.json").read_text())["ok"] == 8
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [".localbt.lock"]
    fresh = tmp_path / "fresh"
    again = subprocess.run(
        [sys.executable, str(script), str(fresh), "fresh"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert again.returncode == 0, again.stderr
    resumed, plain = folder_bytes(out), folder_bytes(fresh)
    assert {k: v for k, v in resumed.items() if "/" in k} == {
        k: v for k, v in plain.items() if "/" in k
    }


def test_cli_refuses_workers_with_dask_and_bad_counts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Desk assembly\n", encoding="utf-8")
    out = str(tmp_path / "out")
    assert (
        main(["run", str(jobs_file), "--out", out, "--workers", "2", "--dask", "tcp://127.0.0.1:1"])
        == 2
    )
    assert "contradict" in capsys.readouterr().err
    assert main(["run", str(jobs_file), "--out", out, "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("localbt: error: ") and "--workers" in err and "Traceback" not in err
    assert main(["run", str(jobs_file), "--out", out, "--shard", "9/4"]) == 2
    assert "K must be from 1 to N" in capsys.readouterr().err
