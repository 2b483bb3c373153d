"""``run --shard K/N`` then ``merge``: the same folder as one plain run, and one-line refusals."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from batch_fakes import FakePipeline, folder_bytes

from localbt.cli import main

JOBS = [
    {"id": "desk", "task": "Desk assembly in 2 phases"},
    {"id": "tea", "task": "Make tea with a kettle"},
    {"id": "fail", "task": "FAIL this one"},
    {"id": "boxes", "task": "Pack shoes into boxes", "phases": 2},
    {"id": "wheel", "task": "Wheel assembly"},
    {"id": "cups", "task": "Stack the cups"},
    {"id": "bad", "task": "   "},
    {"id": "plates", "task": "Sort the plates"},
]


@pytest.fixture(autouse=True)
def fake_pipeline(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("localbt.pipeline.Pipeline", FakePipeline)


@pytest.fixture
def jobs_file(tmp_path: Path) -> Path:
    p = tmp_path / "jobs.jsonl"
    p.write_text("".join(json.dumps(j) + "\n" for j in JOBS) + "{broken\n", encoding="utf-8")
    return p


def _run(jobs_file: Path, out: Path, *extra: str) -> int:
    return main(["run", str(jobs_file), "--out", str(out), "--quiet", *extra])


def _shards(jobs_file: Path, base: Path, count: int, *extra: str) -> list[Path]:
    dirs = []
    for k in range(1, count + 1):
        out = base / f"shard-{k}"
        assert _run(jobs_file, out, "--shard", f"{k}/{count}", *extra) in (0, 1)
        dirs.append(out)
    return dirs


@pytest.mark.parametrize("count", [1, 3, 7])
def test_merged_shards_equal_one_plain_run_byte_for_byte(
    jobs_file: Path, tmp_path: Path, count: int
) -> None:
    assert _run(jobs_file, tmp_path / "plain") == 1  # a failed job and two bad lines
    dirs = _shards(jobs_file, tmp_path, count)
    assert main(["merge", *map(str, dirs), "--out", str(tmp_path / "merged")]) == 0
    plain, merged = folder_bytes(tmp_path / "plain"), folder_bytes(tmp_path / "merged")
    assert sorted(plain) == sorted(merged)
    for name in plain:
        assert merged[name] == plain[name], name
    summary = json.loads((tmp_path / "merged" / "summary.json").read_text())
    assert [r["id"] for r in summary["results"]][:4] == ["desk", "tea", "fail", "boxes"]
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_shard_order_on_the_command_line_does_not_matter(jobs_file: Path, tmp_path: Path) -> None:
    dirs = _shards(jobs_file, tmp_path, 3)
    assert main(["merge", *map(str, dirs), "--out", str(tmp_path / "a")]) == 0
    assert main(["merge", *map(str, reversed(dirs)), "--out", str(tmp_path / "b")]) == 0
    assert folder_bytes(tmp_path / "a") == folder_bytes(tmp_path / "b")


def test_shard_manifest_records_the_part_and_the_model(jobs_file: Path, tmp_path: Path) -> None:
    (out,) = _shards(jobs_file, tmp_path, 1)
    shard = json.loads((out / "manifest.json").read_text())["shard"]
    assert (shard["index"], shard["count"], shard["batch_jobs"]) == (1, 1, len(JOBS) + 1)
    assert shard["positions"] == list(range(len(JOBS) + 1))
    assert "model" in shard


def _merge_error(dirs: list[Path], out: Path, capsys: pytest.CaptureFixture[str]) -> str:
    capsys.readouterr()
    assert main(["merge", *map(str, dirs), "--out", str(out)]) != 0
    err = capsys.readouterr().err
    assert err.startswith("localbt: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()
    return err


def test_missing_repeated_and_foreign_shards_are_refused(
    jobs_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dirs = _shards(jobs_file, tmp_path, 3)
    out = tmp_path / "merged"
    assert "shards missing: 2 of 3" in _merge_error([dirs[0], dirs[2]], out, capsys)
    assert "shard 1/3 given twice" in _merge_error(
        [dirs[0], dirs[0], dirs[1], dirs[2]], out, capsys
    )
    other = tmp_path / "other.jsonl"
    other.write_text(
        jobs_file.read_text().replace("Sort the plates", "Sort the bowls"), encoding="utf-8"
    )
    foreign = _shards(other, tmp_path / "other", 3)
    assert "different batches" in _merge_error([dirs[0], foreign[1], dirs[2]], out, capsys)
    four = _shards(jobs_file, tmp_path / "four", 4)
    assert "one of 4 shards" in _merge_error([dirs[0], four[1], dirs[2]], out, capsys)
    assert _run(jobs_file, tmp_path / "plain") == 1
    assert "not run with --shard" in _merge_error([tmp_path / "plain"], out, capsys)
    assert "not a folder" in _merge_error([tmp_path / "nowhere"], out, capsys)


def test_shards_with_other_settings_or_model_are_refused(
    jobs_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dirs = _shards(jobs_file, tmp_path, 2)
    out = tmp_path / "merged"
    assert _run(jobs_file, tmp_path / "expand", "--shard", "2/2", "--expand", "none") in (0, 1)
    assert "'options' (different batch options)" in _merge_error(
        [dirs[0], tmp_path / "expand"], out, capsys
    )
    assert _run(jobs_file, tmp_path / "model", "--shard", "2/2", "--model", "other") in (0, 1)
    assert "different models" in _merge_error([dirs[0], tmp_path / "model"], out, capsys)


def test_unfinished_or_damaged_shards_are_refused(
    jobs_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dirs = _shards(jobs_file, tmp_path, 2)
    out = tmp_path / "merged"
    broken = tmp_path / "broken"
    shutil.copytree(dirs[1], broken)
    summary = json.loads((broken / "summary.json").read_text())
    summary["results"] = summary["results"][:-1]
    summary["done"] -= 1
    (broken / "summary.json").write_text(json.dumps(summary))
    assert "is incomplete" in _merge_error([dirs[0], broken], out, capsys)
    (broken / "manifest.json").unlink()
    assert "no manifest.json: not a finished localbt run" in _merge_error(
        [dirs[0], broken], out, capsys
    )
    gone = tmp_path / "gone"
    shutil.copytree(dirs[1], gone)
    ok = next(
        r["id"]
        for r in json.loads((gone / "summary.json").read_text())["results"]
        if r["status"] == "ok"
    )
    shutil.rmtree(gone / ok)
    assert "missing or incomplete" in _merge_error([dirs[0], gone], out, capsys)


def test_merge_output_must_be_new_and_apart(
    jobs_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dirs = _shards(jobs_file, tmp_path, 2)
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("mine")
    capsys.readouterr()
    assert main(["merge", *map(str, dirs), "--out", str(busy)]) == 2
    assert "not an empty folder" in capsys.readouterr().err
    assert (busy / "keep.txt").read_text() == "mine"
    assert main(["merge", *map(str, dirs), "--out", str(dirs[0] / "inside")]) == 2
    assert "overlaps the shard folder" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["merge", *map(str, dirs), "--out", str(empty)]) == 0
    assert (empty / "summary.json").is_file()


def test_shards_decoded_with_other_threads_are_refused_by_name(
    jobs_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dirs = _shards(jobs_file, tmp_path, 2, "--threads", "1")
    assert _run(jobs_file, tmp_path / "t2", "--shard", "2/2", "--threads", "2") in (0, 1)
    err = _merge_error([dirs[0], tmp_path / "t2"], tmp_path / "merged", capsys)
    assert "differs between" in err and "in 'threads'" in err
