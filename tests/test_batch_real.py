"""`localbt run` end to end, as a user runs it: real subprocesses, the real packaged model.

One uninterrupted batch is the reference; a second run must match it byte for byte, and a run
killed with SIGKILL then resumed must end with the same files.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from localbt.batch import outdir

pytestmark = pytest.mark.model

GOOD = [
    {"id": "desk", "task": "Desk assembly in 2 phases", "expand": "none"},
    {"id": "tea", "task": "Make tea with kettle in 2 phases", "expand": "none"},
    {"id": "boxes", "task": "Pack shoes into boxes in 2 phases", "expand": "verbs"},
]
BAD_LINES = [
    '{"id": "../../x", "task": "Escape the output folder"}',
    '{"id": "blank", "task": "   "}',
    '{"id": "opt", "task": "Pack boxes", "colour": "red"}',
    "{broken json",
]
TREE_FILES = ("tree.json", "tree.xml", "tree.txt")


def localbt(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "localbt", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def tree_bytes(out: Path) -> dict[str, bytes]:
    return {
        f"{d.name}/{name}": (d / name).read_bytes()
        for d in sorted(out.iterdir())
        if d.is_dir()
        for name in TREE_FILES
    }


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("batch")


@pytest.fixture(scope="module")
def mixed_jobs(workdir: Path) -> Path:
    p = workdir / "jobs.jsonl"
    lines = [json.dumps(GOOD[0]), BAD_LINES[0], json.dumps(GOOD[1]), *BAD_LINES[1:], json.dumps(GOOD[2])]
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def reference(workdir: Path, mixed_jobs: Path) -> Path:
    out = workdir / "ref"
    proc = localbt("run", str(mixed_jobs), "--out", str(out), cwd=workdir)
    assert proc.returncode == 1, proc.stderr  # bad lines make the batch fail...
    assert "Traceback" not in proc.stderr
    return out


def test_mixed_batch_good_jobs_finish_and_bad_lines_are_recorded(reference: Path, workdir: Path) -> None:
    assert sorted(d.name for d in reference.iterdir() if d.is_dir()) == ["boxes", "desk", "tea"]
    for job in ("boxes", "desk", "tea"):
        for name in (*TREE_FILES, "calls.jsonl"):
            assert (reference / job / name).stat().st_size > 0
        calls = [json.loads(line) for line in (reference / job / "calls.jsonl").read_text().splitlines()]
        assert calls and all(
            {"prompt", "output", "prompt_tokens", "completion_tokens", "seconds"} <= set(c) for c in calls
        )
    summary = json.loads((reference / "summary.json").read_text())
    errors = {r["line"]: r["error"] for r in summary["results"] if r["status"] == "error"}
    assert sorted(errors) == [2, 4, 5, 6]
    assert "invalid id '../../x'" in errors[2]
    assert "blank" in errors[4] and "unknown option 'colour'" in errors[5] and "invalid JSON" in errors[6]
    assert summary["ok"] == 3 and summary["failed"] == 4
    # Nothing escaped the output folder.
    assert not (workdir.parent / "x").exists() and not (reference.parent / "x").exists()
    manifest = json.loads((reference / "manifest.json").read_text())
    for key in ("version", "seed", "packages", "pipelines", "started", "finished"):
        assert key in manifest
    described = next(iter(manifest["pipelines"].values()))
    assert len(described["model"]["sha256"]) == 64
    assert described["threads"] == 2


def test_same_batch_twice_is_byte_identical(reference: Path, workdir: Path, mixed_jobs: Path) -> None:
    again = workdir / "again"
    proc = localbt("run", str(mixed_jobs), "--out", str(again), cwd=workdir)
    assert proc.returncode == 1, proc.stderr
    assert tree_bytes(again) == tree_bytes(reference)


def test_non_empty_out_dir_is_refused(reference: Path, workdir: Path, mixed_jobs: Path) -> None:
    proc = localbt("run", str(mixed_jobs), "--out", str(reference), cwd=workdir)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"localbt: error: output folder {reference} is not empty: pass --resume to continue it or --force to overwrite"
    ]


def test_sigkill_then_resume_matches_uninterrupted_run(reference: Path, workdir: Path, mixed_jobs: Path) -> None:
    out = workdir / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "localbt", "run", str(mixed_jobs), "--out", str(out)],
        cwd=workdir,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and not (out / "desk" / "tree.json").exists():
            assert proc.poll() is None, "batch ended before it could be killed"
            time.sleep(0.05)
        assert (out / "desk" / "tree.json").exists(), "first job never finished"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    # Killed mid-batch: every job folder present is complete, nothing else is named like one.
    for d in out.iterdir():
        if d.is_dir() and not d.name.startswith("."):
            assert all((d / name).is_file() for name in TREE_FILES)
    resumed = localbt("run", str(mixed_jobs), "--out", str(out), "--resume", cwd=workdir)
    assert resumed.returncode == 1, resumed.stderr
    assert tree_bytes(out) == tree_bytes(reference)
    own = {outdir.LOCK_FILE, outdir.MARKER_FILE}  # the lock and the job markers are meant to stay
    leftovers = [p.name for p in out.rglob("*") if p.name.startswith(".") and p.name not in own]
    assert leftovers == []
    summary = json.loads((out / "summary.json").read_text())
    assert [r["status"] for r in summary["results"] if r["id"] == "desk"] == ["skipped"]


def test_generation_under_unshare_n(workdir: Path) -> None:
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("unshare is not installed: cannot cut the network for this test")
    probe = subprocess.run([unshare, "-n", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"unshare -n is not permitted here ({probe.stderr.strip()}): needs root or user namespaces")
    out = workdir / "offline"
    jobs = workdir / "offline.txt"
    jobs.write_text("Chair assembly in 2 phases\n", encoding="utf-8")
    proc = subprocess.run(
        [unshare, "-n", sys.executable, "-m", "localbt", "run", str(jobs), "--out", str(out), "--expand", "none"],
        cwd=workdir,
        capture_output=True,
        text=True,
        timeout=600,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stderr
    tree = json.loads((out / "001-chair-assembly-in-2-phases" / "tree.json").read_text())
    assert tree["format"] in ("localbt.tree/1", "localbt.tree/2") and len(tree["root"]["children"]) == 2
