"""The batch runner in-process, with a scripted generator: layout, errors, resume, refusals."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from localbt.batch import runner as batch
from localbt.batch.jobs import Job, read_jobs
from localbt.errors import DecodeError, UsageError
from localbt.llm.base import CallRecord
from localbt.tree import SourceRef, TaskTree, three_layer


@dataclass
class Result:
    tree: TaskTree
    calls: list[CallRecord] = field(default_factory=list)


class ScriptedGenerator:
    """Makes a 2-phase tree from the task words; fails on tasks containing 'FAIL'."""

    def __init__(self) -> None:
        self.seen: list[tuple[str, dict[str, Any]]] = []

    def describe(self) -> dict[str, Any]:
        return {"model": {"id": "scripted"}}

    def generate(self, task: str, **options: Any) -> Result:
        self.seen.append((task, options))
        if "FAIL" in task:
            raise DecodeError(f"model gave nothing for {task!r}")
        words = task.split()
        root = three_layer(task, [[f"Pick the {w}" for w in words[:2]], [f"Place the {w}" for w in words[:2]]])
        call = CallRecord("phase-step", f"Target Task: {task}", "Phase 1.", 10, 5, 0.1, None, "fake")
        return Result(TaskTree(task, root, SourceRef("wheel-assembly", "Wheel assembly", 0.5)), [call])


def run(jobs: list[Job], out: Path, gen: ScriptedGenerator, **kw: Any) -> batch.BatchReport:
    return batch.run_batch(jobs, out, lambda model: gen, progress=batch.Progress(len(jobs), _Sink()), **kw)


class _Sink:
    def __init__(self) -> None:
        self.text = ""

    def write(self, s: str) -> None:
        self.text += s

    def flush(self) -> None:
        pass


def test_layout_and_summary(tmp_path: Path) -> None:
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Desktop assembly\nFAIL this one\nMake tea\n", encoding="utf-8")
    gen = ScriptedGenerator()
    out = tmp_path / "out"
    report = run(read_jobs(jobs_file), out, gen, options={"expand": "none"})
    assert [o.status for o in report.outcomes] == ["ok", "error", "ok"]
    assert report.outcomes[1].error.startswith("line 2: model gave nothing")
    job_dir = out / "001-desktop-assembly"
    for name in batch.TREE_FILES:
        assert (job_dir / name).is_file()
    assert json.loads((job_dir / "tree.json").read_text())["source"]["id"] == "wheel-assembly"
    assert (job_dir / "tree.txt").read_text().startswith("Phase 1.\nStep 1. Pick the Desktop;")
    assert json.loads((job_dir / "calls.jsonl").read_text().splitlines()[0])["prompt_tokens"] == 10
    assert not (out / "002-fail-this-one").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["ok"], summary["failed"], summary["jobs"]) == (2, 1, 3)
    assert gen.seen[0] == ("Desktop assembly", {"expand": "none"})
    table = batch.summary_table(report)
    assert table.splitlines()[-1] == "2 ok, 1 failed, 3 jobs"


def test_per_job_options_override_batch_options(tmp_path: Path) -> None:
    gen = ScriptedGenerator()
    jobs = [Job("a", "Pack boxes", 1, {"phases": 4}), Job("b", "Pack boxes", 2)]
    run(jobs, tmp_path / "out", gen, options={"phases": 2, "source": "wheel-assembly"})
    assert gen.seen == [
        ("Pack boxes", {"phases": 4, "source": "wheel-assembly"}),
        ("Pack boxes", {"phases": 2, "source": "wheel-assembly"}),
    ]


def test_non_empty_dir_refused_and_flags_exclusive(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "something").write_text("x")
    with pytest.raises(UsageError, match="not empty: pass --resume"):
        run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator())
    with pytest.raises(UsageError, match="contradict"):
        run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator(), resume=True, force=True)


def test_resume_skips_complete_jobs_and_clears_partials(tmp_path: Path) -> None:
    out = tmp_path / "out"
    jobs = [Job("a", "Pack boxes", 1), Job("b", "Make tea", 2)]
    run(jobs[:1], out, ScriptedGenerator())
    first = (out / "a" / "tree.json").read_bytes()
    # What a SIGKILL mid-job leaves: a partial folder and a temporary file.
    (out / ".partial-b").mkdir()
    (out / ".partial-b" / "tree.json").write_text("{half")
    (out / ".summary.json.123.tmp").write_text("half")
    gen = ScriptedGenerator()
    report = run(jobs, out, gen, resume=True)
    assert [o.status for o in report.outcomes] == ["skipped", "ok"]
    assert [t for t, _ in gen.seen] == ["Make tea"]
    assert (out / "a" / "tree.json").read_bytes() == first
    assert sorted(p.name for p in out.iterdir()) == [".localbt.lock", "a", "b", "manifest.json", "summary.json"]


def test_force_replaces_job_folders(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator())
    (out / "a" / "stale.txt").write_text("old")
    run([Job("a", "Make tea", 1)], out, ScriptedGenerator(), force=True)
    assert not (out / "a" / "stale.txt").exists()
    assert json.loads((out / "a" / "tree.json").read_text())["task"] == "Make tea"


def test_invalid_batch_option_is_refused_up_front(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="batch option: expand must be one of"):
        run([Job("a", "Pack boxes", 1)], tmp_path / "out", ScriptedGenerator(), options={"expand": "up"})


def test_cli_exit_code_is_one_when_a_job_failed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from localbt.cli import main

    gen = ScriptedGenerator()
    monkeypatch.setattr("localbt.pipeline.Pipeline", lambda **kw: gen)
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Desktop assembly\nFAIL here\n", encoding="utf-8")
    assert main(["run", str(jobs_file), "--out", str(tmp_path / "out")]) == 1
    jobs_file.write_text("Desktop assembly\n", encoding="utf-8")
    assert main(["run", str(jobs_file), "--out", str(tmp_path / "out2")]) == 0


def test_cli_options_reach_every_job_and_a_job_overrides_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from localbt.cli import main
    from localbt.generation.grammar import MAX_PHASES

    gen = ScriptedGenerator()
    models: list[str | None] = []
    monkeypatch.setattr("localbt.pipeline.Pipeline", lambda **kw: models.append(kw["model"]) or gen)
    jobs_file = tmp_path / "jobs.jsonl"
    jobs_file.write_text('{"task": "Desktop assembly"}\n'
                         '{"task": "Make tea", "phases": 2, "model": "other"}\n', encoding="utf-8")
    args = ["run", str(jobs_file), "--out", str(tmp_path / "out"), "--source", "wheel-assembly",
            "--phases", str(MAX_PHASES), "--expand", "none", "--model", "mine"]
    assert main(args) == 0
    batch_wide = {"source": "wheel-assembly", "phases": MAX_PHASES, "expand": "none"}
    assert gen.seen == [("Desktop assembly", batch_wide), ("Make tea", {**batch_wide, "phases": 2})]
    assert models == ["mine", "other"]


def test_cli_json_summary_and_quiet(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from localbt.cli import main

    monkeypatch.setattr("localbt.pipeline.Pipeline", lambda **kw: ScriptedGenerator())
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Desktop assembly\nMake tea\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", str(jobs_file), "--out", str(out), "--format", "json", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert captured.out == (out / "summary.json").read_text(encoding="utf-8")
    assert json.loads(captured.out)["ok"] == 2
    assert main(["run", str(jobs_file), "--out", str(tmp_path / "again")]) == 0
    captured = capsys.readouterr()
    assert "[2/2]" in captured.err and captured.out.startswith("id ")


class ForgetfulGenerator(ScriptedGenerator):
    """Keeps a record of its calls, as the pipeline's decoder does, and can drop it."""

    def __init__(self) -> None:
        super().__init__()
        self.record: list[CallRecord] = []
        self.forgotten = 0

    def generate(self, task: str, **options: Any) -> Result:
        self.record.append(CallRecord("phase-step", task, "", 1, 1, 0.1, None, "fake"))
        return super().generate(task, **options)

    def forget_calls(self) -> None:
        self.forgotten += 1
        self.record.clear()


def test_a_long_batch_does_not_keep_every_jobs_calls(tmp_path: Path) -> None:
    gen = ForgetfulGenerator()
    jobs = [Job(f"{i:03d}", "FAIL now" if i == 2 else f"Task {i}", i) for i in range(1, 6)]
    report = run(jobs, tmp_path / "out", gen)
    assert [o.status for o in report.outcomes] == ["ok", "error", "ok", "ok", "ok"]
    # After every job, failed ones too; each job's calls are in its own calls.jsonl.
    assert gen.forgotten == 5 and gen.record == []
    assert (tmp_path / "out" / "005" / "calls.jsonl").read_text().count("\n") == 1


def test_pipeline_forget_calls_empties_the_decoders_record() -> None:
    from localbt.llm.fake import FakeDecoder
    from localbt.pipeline import Pipeline

    dec = FakeDecoder()
    dec.calls.append(CallRecord("phase-step", "p", "", 1, 1, 0.1, None, "fake"))
    pipe = Pipeline(decoder=dec)
    pipe.forget_calls()
    assert dec.calls == []
