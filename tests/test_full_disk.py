"""A batch on a full filesystem loses nothing and resumes; a user GGUF is fingerprinted by content.

Two ways to fill the disk: a real 256 KiB tmpfs where this machine lets the tests mount one
(root, no container restriction; skipped with the reason otherwise), and everywhere an ENOSPC
raised at the k-th atomic write, for every k of a batch (``os.fdopen`` of ``localbt.files``).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from test_batch import ScriptedGenerator, run

from localbt.batch import outdir
from localbt.batch.jobs import Job
from localbt.llm import presets

JOBS = [Job(f"job-{i}", f"Pack box number {i}", i) for i in range(1, 5)]


def job_files(out: Path) -> dict[str, bytes]:
    """The files of every finished job folder (what a batch must never lose or leave broken)."""
    files = {}
    for folder in sorted(out.iterdir()):
        if folder.is_dir() and not folder.name.startswith("."):
            for f in sorted(folder.iterdir()):
                files[f"{folder.name}/{f.name}"] = f.read_bytes()
    return files


def assert_consistent(out: Path, reference: dict[str, bytes]) -> None:
    """After a failed batch: every job folder is complete and equal to the reference run's, and
    the summary (when there is one) is whole JSON; no temporary file or partial folder is left."""
    for folder in out.iterdir():
        if folder.is_dir() and not folder.name.startswith("."):
            marker = json.loads((folder / outdir.MARKER_FILE).read_text(encoding="utf-8"))
            assert outdir.is_complete(folder, marker["fingerprint"]), folder
            for f in folder.iterdir():
                assert f.read_bytes() == reference[f"{folder.name}/{f.name}"], f
    if (out / "summary.json").exists():
        json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]
    assert not [p.name for p in out.iterdir() if p.name.startswith((".partial-", ".old-"))]


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    out = tmp_path_factory.mktemp("reference") / "out"
    run(JOBS, out, ScriptedGenerator())
    return job_files(out)


class _Full:
    """``os.fdopen`` whose files refuse the write after ``allowed`` successful writes."""

    def __init__(self, allowed: int) -> None:
        self.allowed = allowed
        self.real = os.fdopen

    def __call__(self, fd: int, *args: Any, **kwargs: Any) -> Any:
        fh = self.real(fd, *args, **kwargs)
        if self.allowed > 0:
            self.allowed -= 1
            return fh
        real_write = fh.write

        def write(data: bytes) -> int:
            real_write(data[: len(data) // 2])  # a partial write, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        fh.write = write
        return fh


def _writes_of_a_batch(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> int:
    counter = _Full(10**9)
    monkeypatch.setattr(os, "fdopen", counter)
    run(JOBS, tmp_path / "count", ScriptedGenerator())
    monkeypatch.undo()
    return 10**9 - counter.allowed


def test_enospc_at_every_write_loses_nothing_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, reference: dict[str, bytes]
) -> None:
    writes = _writes_of_a_batch(tmp_path, monkeypatch)
    assert writes >= 4 * len(JOBS)
    for k in range(writes):
        out = tmp_path / f"out-{k}"
        with monkeypatch.context() as m:
            m.setattr(os, "fdopen", _Full(k))
            try:
                report = run(JOBS, out, ScriptedGenerator())
            except OSError as exc:  # the summary or the manifest could not be written
                assert exc.errno == errno.ENOSPC
            else:
                assert any(o.error and "No space left" in o.error for o in report.outcomes)
        assert_consistent(out, reference)
        report = run(JOBS, out, ScriptedGenerator(), resume=True)
        assert all(o.status in ("ok", "skipped") for o in report.outcomes), (k, report)
        assert job_files(out) == reference, k
        assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [outdir.LOCK_FILE]


@pytest.fixture()
def small_fs(tmp_path: Path) -> Iterator[Path]:
    """A real 256 KiB tmpfs, or a skip that says why there is none."""
    mount = tmp_path / "small"
    mount.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root and mount(8)")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], check=False)


def test_a_real_full_filesystem_loses_nothing_and_resumes(
    small_fs: Path, reference: dict[str, bytes]
) -> None:
    out = small_fs / "out"
    filler = small_fs / "filler"
    with filler.open("wb") as fh:  # leave room for about one job
        try:
            fh.write(b"x" * (256 * 1024 - 24 * 1024))
        except OSError:
            pass
    try:
        report = run(JOBS, out, ScriptedGenerator())
        failed = [o for o in report.outcomes if o.status == "error"]
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
        failed = ["summary"]
    assert failed, "the filesystem was not full"
    assert_consistent(out, reference)
    filler.unlink()
    report = run(JOBS, out, ScriptedGenerator(), resume=True)
    assert all(o.status in ("ok", "skipped") for o in report.outcomes)
    assert job_files(out) == reference


# --- the model in the resume fingerprint ------------------------------------------------------


@pytest.fixture()
def gguf(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(presets, "_DIGESTS", {})
    path = tmp_path / "my-model.gguf"
    path.write_bytes(b"GGUF" + b"\1" * 4096)
    return path


def test_a_user_gguf_is_fingerprinted_by_content_not_mtime(
    gguf: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    first = presets.identity(str(gguf))
    assert first == {"name": "my-model", "sha256": presets.sha256_file(gguf)}
    os.utime(gguf, ns=(1, 1))  # touched (copied, restored from a backup): the same weights
    assert presets.identity(str(gguf)) == first
    gguf.write_bytes(b"GGUF" + b"\2" * 4096)  # other weights, the same size
    assert presets.identity(str(gguf))["sha256"] != first["sha256"]


def test_resume_keeps_a_touched_gguf_and_redoes_a_changed_one(gguf: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    jobs = [Job("a", "Pack boxes", 1, {"model": str(gguf)})]
    run(jobs, out, ScriptedGenerator(), model_identity=presets.identity)
    os.utime(gguf, ns=(10**18, 10**18))
    gen = ScriptedGenerator()
    report = run(jobs, out, gen, resume=True, model_identity=presets.identity)
    assert report.outcomes[0].status == "skipped" and gen.seen == []
    gguf.write_bytes(b"GGUF" + b"\3" * 4096)
    gen = ScriptedGenerator()
    report = run(jobs, out, gen, resume=True, model_identity=presets.identity)
    assert report.outcomes[0].status == "ok" and len(gen.seen) == 1


def test_a_gguf_is_hashed_once_per_batch_even_with_a_read_only_cache(
    gguf: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("LOCALBT_CACHE", str(blocker / "cache"))  # unwritable, even for root
    hashed: list[Path] = []
    real = presets.sha256_file

    def counting(path: Path) -> str:
        hashed.append(path)
        return real(path)

    monkeypatch.setattr(presets, "sha256_file", counting)
    jobs = [Job(f"j{i}", f"Pack box {i}", i, {"model": str(gguf)}) for i in range(5)]
    run(jobs, tmp_path / "out", ScriptedGenerator(), model_identity=presets.identity)
    assert len(hashed) == 1


def test_an_unknown_model_is_its_name_in_the_fingerprint(gguf: Path, tmp_path: Path) -> None:
    assert presets.identity(str(tmp_path / "missing.gguf")) == {
        "name": str(tmp_path / "missing.gguf")
    }
