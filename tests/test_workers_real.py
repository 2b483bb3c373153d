"""``--workers 2`` with the real packaged model: the tree files of a plain 2-thread run, from two
processes of 1 decoder thread each (llama.cpp's bytes do not depend on its thread count)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from batch_fakes import folder_bytes

pytestmark = pytest.mark.model

JOBS = [
    {
        "id": "desk",
        "task": "Desk assembly in 2 phases",
        "expand": "none",
        "source": "wheel-assembly",
    },
    {
        "id": "tea",
        "task": "Make tea with a kettle in 2 phases",
        "expand": "none",
        "source": "wheel-assembly",
    },
]


def _run(jobs: Path, out: Path, *extra: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "localbt", "run", str(jobs), "--out", str(out), "--quiet", *extra],
        capture_output=True,
        text=True,
        timeout=1800,
        stdin=subprocess.DEVNULL,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert done.returncode == 0, done.stderr


def test_two_workers_of_one_thread_write_a_plain_runs_files(tmp_path: Path) -> None:
    jobs = tmp_path / "jobs.jsonl"
    jobs.write_text("".join(json.dumps(j) + "\n" for j in JOBS), encoding="utf-8")
    _run(jobs, tmp_path / "plain", "--threads", "2")
    _run(jobs, tmp_path / "workers", "--threads", "2", "--workers", "2")
    plain, workers = folder_bytes(tmp_path / "plain"), folder_bytes(tmp_path / "workers")
    trees = sorted(k for k in plain if k.endswith(("tree.json", "tree.xml", "tree.txt")))
    assert len(trees) == 6
    assert {k: workers.get(k) for k in trees} == {k: plain[k] for k in trees}
    assert workers["summary.json"] == plain["summary.json"]
    manifest = json.loads(workers["manifest.json"])
    assert {p["threads"] for p in manifest["pipelines"].values()} == {1}
