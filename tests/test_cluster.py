"""A batch on a real Dask cluster: a LocalCluster of 2 worker processes (1 thread each) started
here, on localhost only, running the scripted decoder; shards merged, compared byte for byte."""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path

import distributed  # the `cluster` extra, which `make setup` installs
import pytest
from batch_fakes import ScriptedFactory, folder_bytes

from localbt.batch.cluster import run_on_dask
from localbt.batch.jobs import Job
from localbt.batch.manifest import describe_environment
from localbt.batch.merge import merge_runs
from localbt.batch.runner import Progress, run_batch
from localbt.batch.shard import Shard, select
from localbt.cli import main

JOBS = [
    Job("desk", "Desk assembly SLOW", 1),
    Job("tea", "Make tea with a kettle", 2),
    Job("fail", "FAIL this one", 3),
    Job("boxes", "Pack shoes into boxes", 4, {"phases": 2}),
    Job("bad", "", 5, error="jobs.jsonl:5: blank or missing 'task'"),
    Job("wheel", "Wheel assembly", 6),
    Job("cups", "Stack the cups", 7, {"model": "other"}),
]


@pytest.fixture(scope="module")
def client() -> Iterator[object]:
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            worker_dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as client,
    ):
        yield client


def _plain(out: Path) -> None:
    gens = ScriptedFactory().open()
    run_batch(
        JOBS,
        out,
        gens.generator_for,
        model_identity=gens.model_identity,
        progress=Progress(len(JOBS), io.StringIO()),
        manifest_extra=lambda: describe_environment(gens.describe()),
    )


def test_dask_run_equals_one_process_byte_for_byte(client: object, tmp_path: Path) -> None:
    _plain(tmp_path / "plain")
    report = run_on_dask(
        JOBS,
        tmp_path / "dask",
        client,
        ScriptedFactory(),
        progress=Progress(len(JOBS), io.StringIO()),
    )
    assert [o.status for o in report.outcomes] == ["ok", "ok", "error", "ok", "error", "ok", "ok"]
    plain, dask = folder_bytes(tmp_path / "plain"), folder_bytes(tmp_path / "dask")
    assert sorted(plain) == sorted(dask)
    for name in plain:
        assert dask[name] == plain[name], name


def test_dask_shards_merged_equal_one_process_byte_for_byte(client: object, tmp_path: Path) -> None:
    _plain(tmp_path / "plain")
    dirs = []
    for k in (1, 2):
        part, record = select(JOBS, Shard(k, 2))
        out = tmp_path / f"shard-{k}"
        run_on_dask(
            part,
            out,
            client,
            ScriptedFactory(),
            manifest_fields={"shard": record},
            progress=Progress(len(part), io.StringIO()),
        )
        dirs.append(out)
    merge_runs(dirs, tmp_path / "merged")
    assert folder_bytes(tmp_path / "merged") == folder_bytes(tmp_path / "plain")


def test_workers_keep_their_pipelines_between_jobs(client: object, tmp_path: Path) -> None:
    from localbt.batch import cluster

    run_on_dask(
        JOBS,
        tmp_path / "out",
        client,
        ScriptedFactory(),
        progress=Progress(len(JOBS), io.StringIO()),
    )
    opened = client.run(lambda: [len(g.made) for g, _ in cluster._OPEN.values()])  # type: ignore[attr-defined]
    # Two models at most per worker, however many jobs it ran: loaded once, kept.
    assert all(counts and max(counts) <= 2 for counts in opened.values())


def test_unreachable_scheduler_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Desk assembly\n", encoding="utf-8")
    assert (
        main(["run", str(jobs_file), "--out", str(tmp_path / "out"), "--dask", "tcp://127.0.0.1:9"])
        == 2
    )
    err = capsys.readouterr().err
    assert (
        err.startswith("localbt: error: cannot reach the Dask scheduler at")
        and err.count("\n") == 1
    )
