"""Bad inputs and faults: one bad job never ends a batch, resume trusts only what it checked,
an output folder is locked, ``--force`` removes only what localbt made."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from test_batch import ScriptedGenerator, run

from localbt.batch import outdir
from localbt.batch.jobs import Job, check_job_id, read_jobs
from localbt.cli import main
from localbt.errors import shown


def summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))


def test_bad_jsonl_lines_are_job_errors_and_the_batch_finishes(tmp_path: Path) -> None:
    jobs_file = tmp_path / "jobs.jsonl"
    lines = [
        '{"id": "first", "task": "Pack boxes"}',
        "[" * 100_000 + "]" * 100_000,
        '{"id": "big", "task": "Pack boxes", "phases": ' + "9" * 5000 + "}",
        '{"id": "sur", "task": "Pack \\ud800 boxes"}',
        '{"id": "last", "task": "Make tea"}',
    ]
    jobs_file.write_text("\n".join(lines) + "\n", encoding="utf-8")
    jobs = read_jobs(jobs_file)
    out = tmp_path / "out"
    report = run(jobs, out, ScriptedGenerator())
    assert [o.status for o in report.outcomes] == ["ok", "error", "error", "error", "ok"]
    errors = [o.error for o in report.outcomes[1:4]]
    assert "nested too deep" in errors[0]
    assert "jobs.jsonl:3" in errors[1] and len(errors[1]) < 300
    assert "lone surrogate" in errors[2]
    s = summary(out)
    assert (s["ok"], s["failed"], s["done"]) == (2, 3, 5)
    assert (out / "manifest.json").is_file() and (out / "last" / "tree.json").is_file()


class Crashing(ScriptedGenerator):
    """A generator with a bug on one task: anything but a LocalBTError."""

    def generate(self, task: str, **options: Any) -> Any:
        if "CRASH" in task:
            raise UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")
        return super().generate(task, **options)


def test_an_unexpected_exception_in_one_job_is_recorded(tmp_path: Path) -> None:
    jobs = [Job("a", "CRASH here", 1), Job("b", "Make tea", 2)]
    report = run(jobs, tmp_path / "out", Crashing())
    assert report.outcomes[0].error.startswith("line 1: internal error: UnicodeDecodeError")
    assert report.outcomes[1].status == "ok"
    assert summary(tmp_path / "out")["done"] == 2


def test_a_non_utf8_profile_is_a_one_line_job_error(tmp_path: Path) -> None:
    from localbt.construction.capabilities import load_profile
    from localbt.errors import FormatError, UsageError

    profile = tmp_path / "robot.yaml"
    profile.write_bytes(b"name: r\nverbs: [pick\xff]\n")
    with pytest.raises((UsageError, FormatError), match=r"robot profile .*robot.yaml:2: not UTF-8"):
        load_profile(profile)


def test_yaml_alias_bomb_gives_a_short_error(tmp_path: Path) -> None:
    bomb = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for i in range(1, 9):
        bomb.append(
            f"{chr(97 + i)}: &{chr(97 + i)} [*{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, "
            f"*{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}, *{chr(96 + i)}]"
        )
    text = (
        "jobs:\n  - task: Pack boxes\n    id: bomb\n    "
        + "\n    ".join(bomb)
        + "\n    verbs: *i\n"
    )
    text += "  - task: Pack boxes\n    id: bomb2\n    phases: *i\n"
    jobs_file = tmp_path / "jobs.yaml"
    jobs_file.write_text(text, encoding="utf-8")
    began = time.monotonic()
    jobs = read_jobs(jobs_file)
    assert all(j.error is not None and len(j.error) < 400 for j in jobs)
    run(jobs, tmp_path / "out", ScriptedGenerator())
    assert (tmp_path / "out" / "summary.json").stat().st_size < 10_000
    assert time.monotonic() - began < 10


def test_shown_is_bounded() -> None:
    nested: list[Any] = ["x"]
    for _ in range(30):
        nested = [nested] * 10
    assert len(shown(nested)) <= 80
    assert len(shown("y" * 10**6)) <= 80
    assert shown("\ud800") == "'\\ud800'"
    big = 10**4000 * 10**1000
    assert len(shown(big)) <= 80


def test_job_id_with_a_final_newline_is_refused() -> None:
    with pytest.raises(ValueError, match="invalid id"):
        check_job_id("abc\n")


# --- resume -----------------------------------------------------------------------------------


def test_resume_redoes_a_job_whose_task_or_options_changed(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run([Job("a", "Pack boxes", 1), Job("b", "Make tea", 2)], out, ScriptedGenerator())
    gen = ScriptedGenerator()
    report = run(
        [Job("a", "Pack shoes", 1), Job("b", "Make tea", 2, {"phases": 2})], out, gen, resume=True
    )
    assert [o.status for o in report.outcomes] == ["ok", "ok"]
    assert json.loads((out / "a" / "tree.json").read_text())["task"] == "Pack shoes"
    gen = ScriptedGenerator()
    report = run([Job("a", "Pack shoes", 1)], out, gen, resume=True)
    assert [o.status for o in report.outcomes] == ["skipped"] and gen.seen == []


def test_resume_redoes_a_job_whose_model_changed(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator(), model_identity=lambda m: "sha-1")
    gen = ScriptedGenerator()
    run([Job("a", "Pack boxes", 1)], out, gen, resume=True, model_identity=lambda m: "sha-2")
    assert len(gen.seen) == 1


@pytest.mark.parametrize(
    "damage",
    [
        lambda d: (d / "tree.xml").write_text("<root><garbage"),
        lambda d: (d / "tree.txt").write_text(""),
        lambda d: (d / "tree.json").write_text("{half"),
        lambda d: (d / "calls.jsonl").unlink(),
        lambda d: (d / outdir.MARKER_FILE).unlink(),
    ],
    ids=["bad-xml", "empty-txt", "bad-json", "missing-calls", "no-fingerprint"],
)
def test_resume_redoes_a_damaged_job_folder(tmp_path: Path, damage: Any) -> None:
    out = tmp_path / "out"
    run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator())
    good = (out / "a" / "tree.xml").read_bytes()
    damage(out / "a")
    gen = ScriptedGenerator()
    report = run([Job("a", "Pack boxes", 1)], out, gen, resume=True)
    assert report.outcomes[0].status == "ok" and len(gen.seen) == 1
    assert (out / "a" / "tree.xml").read_bytes() == good


# --- --force and foreign folders ------------------------------------------------------------


def test_force_leaves_what_localbt_did_not_make(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    mine = out / "a"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    (out / ".old-b").mkdir()
    (out / ".old-b" / "keep.txt").write_text("precious")
    (out / ".mine.tmp").write_text("precious")
    report = run(
        [Job("a", "Pack boxes", 1), Job("b", "Make tea", 2)], out, ScriptedGenerator(), force=True
    )
    assert report.outcomes[0].status == "error"
    assert "was not made by localbt" in report.outcomes[0].error
    assert (mine / "notes.txt").read_text() == "precious"
    assert (out / ".old-b" / "keep.txt").is_file() and (out / ".mine.tmp").is_file()
    assert report.outcomes[1].status == "ok"


def test_a_job_folder_that_is_a_symlink_or_a_file_is_a_one_line_error(tmp_path: Path) -> None:
    out = tmp_path / "out"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("precious")
    out.mkdir()
    (out / "a").symlink_to(elsewhere)
    (out / "b").write_text("a file")
    report = run(
        [Job("a", "Pack boxes", 1), Job("b", "Make tea", 2), Job("c", "Make tea", 3)],
        out,
        ScriptedGenerator(),
        force=True,
    )
    assert [o.status for o in report.outcomes] == ["error", "error", "ok"]
    assert "is a symlink" in report.outcomes[0].error and "is a file" in report.outcomes[1].error
    assert (elsewhere / "keep.txt").is_file() and (out / "b").read_text() == "a file"


def test_force_replaces_a_folder_localbt_made(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator())
    assert (out / "a" / outdir.MARKER_FILE).is_file()
    report = run([Job("a", "Make tea", 1)], out, ScriptedGenerator(), force=True)
    assert report.outcomes[0].status == "ok"
    assert json.loads((out / "a" / "tree.json").read_text())["task"] == "Make tea"


# --- locking --------------------------------------------------------------------------------

HOLDER = """
import fcntl, sys, time
fh = open(sys.argv[1], "a+b")
fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
print("locked", flush=True)
sys.stdin.read()
"""


def test_a_second_run_into_a_locked_folder_is_refused(tmp_path: Path) -> None:
    """Two real processes: one holds the folder's lock, `localbt run` into it says so and exits 1."""
    out = tmp_path / "out"
    out.mkdir()
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Pack boxes\n", encoding="utf-8")
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out / outdir.LOCK_FILE)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "localbt",
                "run",
                str(jobs_file),
                "--out",
                str(out),
                "--resume",
                "--model",
                str(tmp_path / "no-such-model.gguf"),
            ],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
            stdin=subprocess.DEVNULL,
        )
    finally:
        holder.communicate("", timeout=30)
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.strip() == f"localbt: error: {out} is in use by another localbt run"
    assert sorted(p.name for p in out.iterdir()) == [outdir.LOCK_FILE]


def test_the_lock_is_released_when_a_batch_ends(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator())
    with outdir.locked(out):
        with pytest.raises(outdir.OutputInUse, match="is in use by another localbt run"):
            with outdir.locked(out):
                pass
    report = run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator(), resume=True)
    assert report.outcomes[0].status == "skipped"


def test_only_a_lock_file_does_not_make_a_folder_non_empty(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / outdir.LOCK_FILE).write_text("")
    report = run([Job("a", "Pack boxes", 1)], out, ScriptedGenerator())
    assert report.outcomes[0].status == "ok"


# --- summary cost -----------------------------------------------------------------------------


def test_many_instant_jobs_cost_linear_time(tmp_path: Path) -> None:
    jobs_file = tmp_path / "jobs.jsonl"
    jobs_file.write_text("{bad\n" * 5000, encoding="utf-8")
    began = time.monotonic()
    report = run(read_jobs(jobs_file), tmp_path / "out", ScriptedGenerator())
    assert len(report.failed) == 5000 and summary(tmp_path / "out")["done"] == 5000
    assert time.monotonic() - began < 20


def test_cli_run_reports_an_unwritable_out_folder_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    jobs_file = tmp_path / "jobs.txt"
    jobs_file.write_text("Pack boxes\n", encoding="utf-8")
    code = main(["run", str(jobs_file), "--out", str(blocker / "out")])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and str(blocker) in err and "Traceback" not in err


# --- tree readers and tick ------------------------------------------------------------------


def _chain_json(levels: int) -> dict[str, Any]:
    node: dict[str, Any] = {"type": "Action", "name": "Pick the cup"}
    for i in range(levels - 1):
        node = {"type": "Sequence", "name": f"s{i}", "children": [node]}
    return {"format": "localbt.tree/1", "task": "Deep", "root": node}


def _subtree_chain(levels: int) -> str:
    parts = ['<root BTCPP_format="4" main_tree_to_execute="T0">']
    for i in range(levels):
        parts.append(
            f'<BehaviorTree ID="T{i}"><Sequence name="s{i}"><SubTree ID="T{i + 1}"/></Sequence></BehaviorTree>'
        )
    parts.append(
        f'<BehaviorTree ID="T{levels}"><Action ID="Pick" name="Pick the cup"/></BehaviorTree></root>'
    )
    return "".join(parts)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '{"format": "localbt.tree/1", "task": "t", "root": {"type": "Action", "name": "x", "w": NaN}}',
            "NaN is not a JSON number",
        ),
        (
            '{"format": "localbt.tree/1", "task": "t", "root": {"type": "Action", "name": "x", "w": -Infinity}}',
            "-Infinity is not a JSON number",
        ),
        (
            '{"format": "localbt.tree/1", "task": "t\\ud800", "root": {"type": "Action", "name": "x"}}',
            "lone surrogate",
        ),
        (json.dumps(_chain_json(300)), "nested deeper than 256 levels"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ],
    ids=["nan", "infinity", "surrogate", "depth-cap", "json-depth"],
)
def test_validate_refuses_what_the_other_commands_refuse(
    tmp_path: Path, text: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "tree.json"
    path.write_text(text, encoding="utf-8")
    for command in (["validate", str(path)], ["export", str(path), "--to", "xml"]):
        assert main(command) == 1
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1 and str(path) in err


def test_the_json_reader_caps_nodes_like_the_xml_reader(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from localbt.errors import FormatError
    from localbt.formats import treejson

    monkeypatch.setattr(treejson, "MAX_NODES", 50)
    kids = [{"type": "Action", "name": f"Pick the cup {i}"} for i in range(60)]
    doc = {
        "format": "localbt.tree/1",
        "task": "t",
        "root": {"type": "Sequence", "name": "s", "children": kids},
    }
    with pytest.raises(FormatError, match="more than 50 nodes"):
        treejson.loads(json.dumps(doc))


def test_a_tree_at_the_depth_cap_validates_exports_and_ticks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "deep.json"
    path.write_text(json.dumps(_chain_json(256)), encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    assert main(["export", str(path), "--to", "xml", "-o", str(tmp_path / "deep.xml")]) == 0
    assert main(["validate", str(tmp_path / "deep.xml")]) == 0
    assert main(["tick", str(path), "--engine", "btcpp"]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_a_subtree_chain_of_200_levels_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "chain.xml"
    path.write_text(_subtree_chain(200), encoding="utf-8")
    for command in (["validate", str(path)], ["export", str(path), "--to", "json"]):
        assert main(command) == 1
        err = capsys.readouterr().err
        assert (
            "nested deeper than 256 levels after inlining subtrees" in err and err.count("\n") == 1
        )
    small = tmp_path / "small.xml"
    small.write_text(_subtree_chain(60), encoding="utf-8")
    assert main(["validate", str(small)]) == 0


def _nested_repeats(levels: int) -> str:
    inner = '<Action ID="Pick" name="Pick the cup"/>'
    for _ in range(levels):
        inner = f'<Repeat num_cycles="10">{inner}</Repeat>'
    return f'<root BTCPP_format="4" main_tree_to_execute="M"><BehaviorTree ID="M">{inner}</BehaviorTree></root>'


@pytest.mark.parametrize("engine", ["btcpp", "pytrees"])
def test_one_tick_is_bounded_in_node_visits(
    tmp_path: Path, engine: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "loops.xml"
    path.write_text(_nested_repeats(16), encoding="utf-8")
    began = time.monotonic()
    assert main(["tick", str(path), "--engine", engine]) == 1
    assert time.monotonic() - began < 20
    err = capsys.readouterr().err
    assert "one tick could visit more than 1000000 nodes" in err and err.count("\n") == 1


@pytest.mark.parametrize("engine", ["btcpp", "pytrees"])
def test_the_trace_cap_holds_inside_one_tick(engine: str) -> None:
    from localbt.formats.ticking import tick
    from localbt.tree import Node, TaskTree

    root = Node("Sequence", "s", tuple(Node("Action", f"Pick the cup {i}") for i in range(300)))
    result = tick(TaskTree("Flat", root), engine=engine, max_trace=50)
    assert len(result.trace) == 50 and result.status == "SUCCESS"


def test_export_to_an_unwritable_place_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "deep.json"
    path.write_text(json.dumps(_chain_json(3)), encoding="utf-8")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["export", str(path), "--to", "xml", "-o", str(blocker / "t.xml")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("localbt: error: ") and str(blocker) in err and err.count("\n") == 1


# --- knowledge base and caches --------------------------------------------------------------

KB_SOURCE = Path(__file__).resolve().parents[1] / "kb"


def test_kb_add_refuses_an_id_another_file_holds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    kb = tmp_path / "kb"
    kb.mkdir()
    doc = json.loads((KB_SOURCE / "tea-making.json").read_text(encoding="utf-8"))
    (kb / "renamed.json").write_text(json.dumps(doc), encoding="utf-8")
    new = tmp_path / "new.json"
    new.write_text(json.dumps(doc), encoding="utf-8")
    for extra in ([], ["--force"]):
        assert main(["kb", "add", str(new), "--kb", str(kb), "--id", doc["id"], *extra]) == 1
        err = capsys.readouterr().err
        assert f"{kb / 'renamed.json'}: already holds entry id" in err and err.count("\n") == 1
    assert sorted(p.name for p in kb.iterdir()) == ["renamed.json"]
    assert main(["kb", "list", "--kb", str(kb)]) == 0


def test_kb_search_queries_file_not_utf8_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    queries = tmp_path / "q.txt"
    queries.write_bytes(b"make tea\nbad \xff line\n")
    assert main(["kb", "search", "--queries", str(queries)]) == 1
    err = capsys.readouterr().err
    assert f"queries file {queries}:2: not UTF-8 (byte 0xff)" in err and err.count("\n") == 1


@pytest.mark.parametrize("content", ["[1]", '{"x": 1}', "7", "{"])
def test_a_cache_file_that_is_not_an_object_is_no_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, content: str
) -> None:
    from localbt.kb import index as kbindex
    from localbt.llm import presets

    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    stamps = tmp_path / "cache" / "models" / "verified.json"
    stamps.parent.mkdir(parents=True)
    stamps.write_text(content, encoding="utf-8")
    model = tmp_path / "m.gguf"
    model.write_bytes(b"GGUF" + b"\0" * 100)
    assert presets.file_sha256(model) == presets.sha256_file(model)
    (tmp_path / kbindex.MANIFEST).write_text(content, encoding="utf-8")
    assert not kbindex.is_fresh(
        kbindex.read_manifest(tmp_path), {"format": kbindex.MANIFEST_FORMAT}
    )
    assert kbindex.load(tmp_path, {"format": kbindex.MANIFEST_FORMAT}) is None


def test_identifier_splitting_is_linear() -> None:
    from localbt.kb.embedding import humanize, split_identifier, xml_comments

    assert split_identifier("HTTPServerIsUp2Go") == ["HTTP", "Server", "Is", "Up2", "Go"]
    began = time.monotonic()
    humanize("A" * 200_000)
    xml_comments("<!--" * 200_000)
    assert time.monotonic() - began < 5
