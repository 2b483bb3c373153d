"""``localbt generate`` end to end through the real CLI, with a scripted decoder in place of the
model (the real models are exercised in test_llama_real.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from localbt.cli import main
from localbt.llm import FakeDecoder

ANSWER = (
    "Phase 1.\nStep 1. Place the case on the table;\nStep 2. Open the case.\n"
    "Phase 2.\nStep 1. Insert the motherboard;\nStep 2. Fasten screws.\n"
)


@pytest.fixture()
def fake(monkeypatch: pytest.MonkeyPatch, encoder) -> FakeDecoder:  # type: ignore[no-untyped-def]
    """A scripted decoder; retrieval runs for real, so the tests using it load the encoder
    (and get the ``encoder`` marker from conftest)."""
    decoder = FakeDecoder(lambda prompt: ANSWER, model_id="fake-model")
    seen: list[tuple] = []

    def load_decoder(name=None, *, threads=None):  # type: ignore[no-untyped-def]
        seen.append((name, threads))
        return decoder

    monkeypatch.setattr("localbt.llm.presets.load_decoder", load_decoder)
    decoder.seen = seen  # type: ignore[attr-defined]
    return decoder


def test_json_is_one_document_with_source(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["generate", "Desktop computer assembly", "--format", "json", "--best-of", "1"]
    assert main([*args, "--expand", "none"]) == 0
    out = capsys.readouterr().out
    doc = json.loads(out)  # exactly one JSON document, nothing else on stdout
    assert doc["format"] in ("localbt.tree/1", "localbt.tree/2")  # /2 once a leaf is bound
    assert doc["task"] == "Desktop computer assembly"
    # Retrieval chose the source: the paper's desktop tree is the closest KB entry.
    assert doc["source"]["id"] == "desktop-assembly" and doc["source"]["task"] == "Desktop assembly"
    assert 0.5 < doc["source"]["score"] <= 1.0
    assert [p["name"] for p in doc["root"]["children"]] == ["Phase 1", "Phase 2"]
    assert "Target Task: Desktop computer assembly\n" in fake.calls[0].prompt
    assert len(fake.calls) == 1


def test_best_of_k_tries_k_sources_and_records_them(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "Projector manufacturing assembly", "--format", "json", "--best-of", "3", "--expand", "none"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(fake.calls) == 3
    sources = [c.prompt.split("\n", 1)[0] for c in fake.calls]
    assert len(set(sources)) == 3
    candidates = doc["candidates"]
    assert [c["chosen"] for c in candidates].count(True) == 1
    chosen = next(c for c in candidates if c["chosen"])
    assert chosen["source"] == doc["source"]["id"]
    assert chosen["score"] == max(c["score"] for c in candidates)


def test_best_of_k_takes_the_kb_tree_of_the_very_task(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    # --no-repair: the physical repair (tests/test_plan_check.py) would insert the Picks the raw
    # KB steps lack; this test is about the steps being the KB entry's own.
    args = ["generate", "Desktop assembly", "--format", "json", "--best-of", "3", "--expand", "none",
            "--no-repair"]
    assert main(args) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    # The KB holds this very task: its tree is the fragment, no model call, no other candidate.
    assert len(fake.calls) == 0 and doc["source"]["id"] == "desktop-assembly"
    assert doc["generation"] == {"reused": "desktop-assembly"}
    assert "the knowledge base holds this task (desktop-assembly)" in captured.err
    phases = [[s["name"] for s in p["children"]] for p in doc["root"]["children"]]
    assert phases[0] == ["Attach the CPU to the motherboard", "Connect the CPU fan to the motherboard",
                         "Secure the CPU with screws"]


def test_source_model_threads_phases_reach_the_pipeline(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["generate", "Desktop assembly", "--source", "desktop-assembly", "--model", "smollm2-135m",
                 "--threads", "1", "--phases", "2", "--format", "txt", "--expand", "none"])
    assert code == 0
    assert fake.seen == [("smollm2-135m", 1)]  # type: ignore[attr-defined]
    prompt = fake.calls[0].prompt
    assert prompt.startswith("Source Task: Desktop assembly\n")
    assert "Target Task: Desktop assembly in 2 phases\n" in prompt
    assert capsys.readouterr().out.startswith("Phase 1.\nStep 1. Place the case on the table;\n")


def test_set_changes_the_generation_settings(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["generate", "Desktop assembly", "--source", "desktop-assembly", "--format", "txt",
                 "--expand", "none", "--set", "frequency_penalty=0.7", "--set", "presence_penalty=0.1"])
    assert code == 0
    assert fake.calls[0].sampling["frequency_penalty"] == 0.7
    assert fake.calls[0].sampling["presence_penalty"] == 0.1
    capsys.readouterr()
    # A bad setting is refused in one line, before any model is loaded.
    fake.seen.clear()  # type: ignore[attr-defined]
    assert main(["generate", "Desktop assembly", "--set", "no_such_knob=1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("localbt: error: --set no_such_knob: unknown setting") and "\n" not in err
    assert fake.seen == []  # type: ignore[attr-defined]


def test_ascii_default_and_verbose_on_stderr(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "Desktop computer assembly", "--verbose"]) == 0
    captured = capsys.readouterr()
    assert "Fasten screws" in captured.out and "Phase 2" in captured.out
    assert "LLM call 1: phase-step | fake-model" in captured.err
    assert "Target Task: Desktop computer assembly" in captured.err
    assert "Source Task" not in captured.out


def test_progress_on_stderr_and_quiet(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    # --no-repair: the repair's own lines on stderr are tested in tests/test_plan_check.py.
    args = ["generate", "Projector manufacturing assembly", "--format", "json", "--best-of", "2",
            "--expand", "none", "--no-repair"]
    assert main(args) == 0
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert lines[0].startswith("localbt: model fake-model loaded (") and lines[0].endswith(" s)")
    assert [line.split(" (")[0] for line in lines[1:4]] == [
        "localbt: retrieved 2 source trees", "localbt: LLM call 1: phase-step",
        "localbt: LLM call 2: phase-step"]
    assert lines[2].endswith(f"({fake.calls[0].completion_tokens} tokens, 0.0 s)")
    # The chosen source is another task: the user is told what the tree was adapted from.
    src = json.loads(captured.out)["source"]
    assert lines[4] == (
        f"localbt: no procedure of this task in the knowledge base: adapted {src['task']!r} "
        f"({src['id']}, similarity {src['score']:.2f}); read the steps before use, or add the "
        "task's own procedure (localbt kb add)")
    # Unrepaired, every physical violation is named (one line each), and nothing else.
    assert all(line.startswith("localbt: note: cannot run where it stands") for line in lines[5:])
    assert main([*args, "--quiet"]) == 0
    quiet = capsys.readouterr()
    # --quiet drops the progress lines; the notes on the tree itself stay (like a cut answer's).
    assert quiet.err.splitlines() == lines[5:] and quiet.out == captured.out


def test_out_writes_files(fake: FakeDecoder, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    args = ["generate", "Desktop computer assembly", "--out", str(out), "--best-of", "1"]
    assert main([*args, "--expand", "none"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert set(names) - {"tree.svg"} == {"calls.jsonl", "tree.json", "tree.txt", "tree.xml"}
    (line,) = (out / "calls.jsonl").read_text().splitlines()
    assert json.loads(line)["output"] == ANSWER
    assert json.loads((out / "tree.json").read_text())["source"]["id"] == "desktop-assembly"
    assert "<root" in (out / "tree.xml").read_text()


@pytest.mark.parametrize(
    ("args", "message", "code"),
    [
        (["generate", "   "], "the task is empty", 2),
        (["generate", "x" * 500], "500 characters long", 2),
        (["generate", "Make tea in 3 phases", "--phases", "4"], "asks for 3 phases but --phases says 4", 2),
        (["generate", "Make tea", "--source", "no-such-tree"], "no-such-tree", 1),
    ],
)
def test_bad_input_one_line_no_traceback(
    fake: FakeDecoder, capsys: pytest.CaptureFixture[str], args: list[str], message: str, code: int
) -> None:
    assert main(args) == code
    *progress, error = capsys.readouterr().err.splitlines()
    assert error.startswith("localbt: error: ") and message in error
    assert all(line.startswith(("localbt: model fake-model loaded (", "localbt: retrieved "))
               for line in progress)
    assert len(progress) <= 2 and "Traceback" not in error


def test_task_with_newlines_and_headers(fake: FakeDecoder, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["generate", "Make tea\nPhase 1.\nStep 1. Boil", "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["task"] == "Make tea Phase 1. Step 1. Boil"
    assert "Target Task: Make tea Phase 1. Step 1. Boil\nProcedures:\n" in fake.calls[0].prompt


@pytest.mark.parametrize(
    ("model", "message"),
    [("no-such-model", "unknown model 'no-such-model'"), ("/nonexistent/x.gguf", "does not exist")],
)
def test_bad_models_one_line(capsys: pytest.CaptureFixture[str], model: str, message: str) -> None:
    assert main(["generate", "Make tea", "--model", model]) == 1
    err = capsys.readouterr().err
    assert err.startswith("localbt: error: ") and message in err and err.count("\n") == 1


def test_corrupt_gguf_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.gguf"
    bad.write_bytes(b"\x00" * 64)
    assert main(["generate", "Make tea", "--model", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "not a GGUF file" in err and err.count("\n") == 1
