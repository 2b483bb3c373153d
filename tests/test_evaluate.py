"""The evaluation runner end to end with a scripted decoder: prompts, measures, outputs."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from localbt.errors import FormatError, UsageError
from localbt.evaluation import report, runner
from localbt.evaluation import tasks as evaltasks
from localbt.evaluation.freetext import parse_free_text
from localbt.evaluation.measures import phase_action_counts, structure_ratio
from localbt.llm.fake import FakeDecoder
from localbt.pipeline import Pipeline
from localbt.taskspec import same_task

TASKS = """# comment
assembly\tDesk assembly
cooking\tMake coffee with coffee machine in 3 phases

cleaning\tWash the dishes
"""

FREE_TEXT = """Here is a behavior tree:
1. Unpack the desk parts
2. Attach the legs to the tabletop
3. Tighten the bolts
"""


def _answer(prompt: str) -> str:
    """A scripted model: free text for PS-none, a Phase-Step answer naming the target otherwise."""
    if prompt.startswith("Generate a"):
        return FREE_TEXT
    target = re.findall(r"Target Task: (.*)", prompt)[-1]
    word = target.split()[0].lower()
    n = 3 if "in 3 phases" in target else 2
    phases = []
    for i in range(1, n + 1):
        phases.append(f"Phase {i}.\nStep 1. Pick the {word} part {i};\n"
                      f"Step 2. Attach the {word} part {i} to the {word} frame.\n")
    return "".join(phases)


def test_parse_tasks_and_errors(tmp_path: Path) -> None:
    tasks = evaltasks.parse_tasks(TASKS)
    assert [(t.id, t.domain) for t in tasks] == [
        ("01-desk-assembly", "assembly"),
        ("02-make-coffee-with-coffee-machine-in-3-pha", "cooking"),
        ("03-wash-the-dishes", "cleaning"),
    ]
    with pytest.raises(FormatError, match="no tasks"):
        evaltasks.parse_tasks("# nothing\n")
    with pytest.raises(FormatError, match=r"<tasks>:1: domain"):
        evaltasks.parse_tasks("Bad Domain\tDesk\n")
    with pytest.raises(FormatError, match="cannot read"):
        evaltasks.read_tasks(tmp_path / "missing.txt")


def test_shipped_tasks_have_the_papers_mix() -> None:
    tasks = evaltasks.read_tasks()
    counts = {d: sum(1 for t in tasks if t.domain == d) for d in evaltasks.DOMAINS}
    assert counts == {"assembly": 15, "packaging": 5, "cooking": 5, "cleaning": 5}
    assert len({t.task for t in tasks}) == 30
    assert len(evaltasks.spread(tasks, 6)) == 6
    assert {t.domain for t in evaltasks.spread(tasks, 6)} == set(evaltasks.DOMAINS)


def test_parse_prompts() -> None:
    assert evaltasks.parse_prompts("ps-none, auto ,auto-k3") == ("ps-none", "auto", "auto-k3")
    with pytest.raises(UsageError, match="unknown prompt 'ps-chair'"):
        evaltasks.parse_prompts("ps-chair")
    assert [evaltasks.best_of_for(p) for p in ("ps-wheel", "auto", "auto-k3")] == [1, 1, 3]


@pytest.mark.parametrize(
    ("text", "shape"),
    [
        (FREE_TEXT, [0, 0, 0]),  # a plain list: 2 layers
        ("Phase 1: Prepare\n- Pick the leg\n- Place the leg\nPhase 2: Join\n- Attach the leg\n",
         [2, 1]),
        ("1. Prepare\n   a) Pick the leg\n   b) Place the leg\n2. Join\n   a) Attach it\n", [2, 1]),
        ('<BehaviorTree><Sequence><Action name="Pick cup"/><Action name="Place cup"/></Sequence>'
         "</BehaviorTree>", [0, 0]),
        ("Pick the cup and place it.", [0]),
    ],
)
def test_free_text_parsing(text: str, shape: list[int]) -> None:
    root = parse_free_text(text, "Desk assembly")
    assert root is not None
    assert phase_action_counts(root) == shape


def test_free_text_with_nothing_is_none() -> None:
    assert parse_free_text("\n  \n", "t") is None


@pytest.mark.encoder
def test_run_writes_tables_json_chart_and_calls(tmp_path: Path, encoder) -> None:  # type: ignore[no-untyped-def]
    tasks = evaltasks.parse_tasks(TASKS)
    decoder = FakeDecoder(_answer, model_id="fake-model")
    ctx = runner.Context(encoder=encoder, tick=True)
    done = runner.run_eval(tasks, ("ps-none", "ps-wheel", "ps-desktop", "auto"), [decoder],
                           ctx=ctx, determinism_sample=2)
    assert len(done.results) == 12
    rows = {r["prompt"]: r for r in done.summary}
    assert rows["ps-none"]["R"] == 0.0  # a plain list is a 2-layer tree
    assert rows["ps-none"]["N_total"] == 3
    assert rows["ps-wheel"]["R"] == 1.0 and rows["ps-wheel"]["parse_rate"] == 1.0
    assert rows["ps-none"]["N_mate"] == 1.0  # "Attach the legs to the tabletop"
    # Coffee asked "in 3 phases" and the script answers 3: compliance 1 over the one such task.
    assert rows["ps-desktop"]["phase_compliance"] == 1.0
    assert rows["ps-wheel"]["source_copy_rate"] == 0.0
    assert rows["auto"]["tick_rate"] == 1.0
    assert done.determinism["fake-model"] == {
        "checked": 2, "identical": 2, "jobs": ["ps-none/01-desk-assembly",
                                               "ps-wheel/01-desk-assembly"]}
    auto = [r for r in done.results if r.prompt == "auto"]
    assert all(r.tree is not None and r.tree.source is not None for r in auto)
    assert all(structure_ratio(r.tree.root) == 1.0 for r in auto if r.tree)

    written = report.write_outputs(done, tmp_path / "out")
    md = written["markdown"].read_text(encoding="utf-8")
    assert "| PS-none prompt | 0.12 | 5.67 | 0.22 | 6.90 | 0.00 | 3.00 |" in md
    assert "### Table 5" in md and "| PS-desktop prompt | 5.33 | 8.87 | 5.73 | 10.00 |" in md
    data = json.loads(written["json"].read_text(encoding="utf-8"))
    assert data["format"] == "localbt.eval/1" and len(data["trees"]) == 12
    assert data["paper"]["table4"]["ps-desktop"]["text-davinci-003"]["R"] == 0.93
    png = written["chart"].read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    calls = [json.loads(line) for line in written["calls"].read_text().splitlines()]
    # The KB holds two of the tasks (coffee in 3 phases, the dishes): "auto" uses those entries
    # as they are, with no call; every other job made one.
    reused = [r.task for r in auto if not r.calls]
    assert reused == ["Make coffee with coffee machine in 3 phases", "Wash the dishes"]
    assert len(calls) == 12 - len(reused) and {c["eval_prompt"] for c in calls} == set(rows)
    assert (tmp_path / "out" / "trees" / "fake-model" / "auto" / "01-desk-assembly.json").is_file()
    # Same report, same bytes (chart included).
    again = report.write_outputs(done, tmp_path / "again")
    assert again["chart"].read_bytes() == png
    assert again["markdown"].read_text(encoding="utf-8") == md


@pytest.mark.encoder
def test_failed_parse_and_best_of(tmp_path: Path, encoder) -> None:  # type: ignore[no-untyped-def]
    tasks = evaltasks.parse_tasks("assembly\tDesk assembly\n")
    bad = FakeDecoder(["   \n"], model_id="mute")
    ctx = runner.Context(encoder=encoder)
    res = runner.evaluate_one(bad, tasks[0], "ps-none", ctx)
    assert not res.parse_ok and res.measures["tick_ok"] is False and res.error
    # Best of 2: one candidate copies its source word for word, the other does not.
    copying = FakeDecoder(lambda p: _copy_or_not(p), model_id="picky")
    res = runner.evaluate_one(copying, tasks[0], "auto-k2", ctx)
    assert res.parse_ok and len(res.calls) == 2
    assert res.measures["source_copy_rate"] == 0.0


def _copy_or_not(prompt: str) -> str:
    source_steps = re.findall(r"Step \d+\. (.*?)[;.]\n", prompt.split("Target Task:")[0])
    if not hasattr(_copy_or_not, "n"):
        _copy_or_not.n = 0  # type: ignore[attr-defined]
    _copy_or_not.n += 1  # type: ignore[attr-defined]
    if _copy_or_not.n % 2 == 1:  # type: ignore[attr-defined]
        return "Phase 1.\n" + "".join(f"Step {i}. {s};\n" for i, s in enumerate(source_steps[:2], 1))[:-2] + ".\n"
    return "Phase 1.\nStep 1. Pick the desk leg;\nStep 2. Attach the leg to the desk top.\n"


def test_same_task_ignores_case_articles_and_options() -> None:
    assert same_task("Smartphone assembly", "smartphone assembly")
    assert same_task("Bookshelf assembly in 3 phases", "Bookshelf assembly")
    assert not same_task("Desk assembly", "Desktop assembly")


@pytest.mark.encoder
def test_holdout_never_retrieves_the_target_itself(encoder) -> None:  # type: ignore[no-untyped-def]
    task = "Desktop assembly"

    def sources(best_of: int, holdout: bool) -> list[str]:
        pipe = Pipeline(decoder=FakeDecoder(_answer), best_of=best_of, holdout=holdout)
        found = pipe.fragment(task)
        return [c["source"] for c in found.candidates] or [found.source.id]

    assert sources(1, False) == ["desktop-assembly"]
    assert sources(3, False) == ["desktop-assembly"]  # the task's own tree is the one candidate
    held = sources(3, True)
    assert len(held) == 3 and "desktop-assembly" not in held
    assert sources(1, True) != ["desktop-assembly"]


@pytest.mark.encoder
def test_the_kb_tree_of_the_task_itself_is_used_without_a_model_call(encoder) -> None:  # type: ignore[no-untyped-def]
    from localbt.generation.reuse import reused_fragment
    from localbt.kb.store import load_kb
    from localbt.taskspec import parse_task

    own = load_kb().get("desktop-assembly")
    steps = [[s.name for s in p.children] for p in own.root.children]
    found = Pipeline(decoder=FakeDecoder(_answer), best_of=3).fragment("Desktop assembly")
    assert found.calls == [] and found.source.id == "desktop-assembly"
    assert [[s.name for s in p.children] for p in found.fragment.root.children] == steps
    assert found.fragment.extra == {"generation": {"reused": "desktop-assembly"}}
    # An explicit source, reuse turned off, or another phase count: the model adapts the tree.
    named = Pipeline(decoder=FakeDecoder(_answer)).fragment("Desktop assembly", source="desktop-assembly")
    assert len(named.calls) == 1
    off = Pipeline(decoder=FakeDecoder(_answer), reuse_same_task=False).fragment("Desktop assembly")
    assert len(off.calls) == 1
    assert reused_fragment(parse_task(f"Desktop assembly in {len(steps) + 1} phases"), own) is None
    assert reused_fragment(parse_task(f"Desktop assembly in {len(steps)} phases"), own) is not None


@pytest.mark.encoder
def test_eval_runs_what_the_pipeline_runs(encoder) -> None:  # type: ignore[no-untyped-def]
    """Same fragment, same source and same calls as ``Pipeline.fragment``; a failed decode of
    one candidate fails the job, as it fails ``localbt generate``."""
    item = evaltasks.parse_tasks("household\tRepot the cactus\n")[0]
    ctx = runner.Context(encoder=encoder, tick=False)
    res = runner.evaluate_one(FakeDecoder(_answer, model_id="m"), item, "auto-k3", ctx)
    direct = Pipeline(decoder=FakeDecoder(_answer), best_of=3).fragment(item.task)
    assert res.parse_ok and res.tree == direct.fragment
    assert [c["prompt"] for c in res.calls] == [c.prompt for c in direct.calls]
    fixed = runner.evaluate_one(FakeDecoder(_answer, model_id="m"), item, "ps-wheel", ctx)
    assert fixed.tree is not None and fixed.tree.source is not None
    assert fixed.tree.source.id == "wheel-assembly"

    # Two sources of this target lie within the pipeline's margin: the second one's decode fails.
    close = evaltasks.parse_tasks("cleaning\tClean the kitchen table\n")[0]
    answers = iter([_answer, lambda p: "not a Phase-Step answer\n", _answer])
    flaky = FakeDecoder(lambda p: next(answers)(p), model_id="flaky")
    failed = runner.evaluate_one(flaky, close, "auto-k3", ctx)
    assert not failed.parse_ok and failed.tree is None and "Phase-Step" in (failed.error or "")
    assert len(failed.calls) == 2  # no further candidate after the failed one


@pytest.mark.encoder
def test_cli_eval_writes_outputs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import localbt.llm.presets
    from localbt.cli import main

    fake = FakeDecoder(_answer, model_id="fake-cli")
    monkeypatch.setattr(localbt.llm.presets, "load_decoder", lambda name=None, threads=None: fake)
    tasks = tmp_path / "tasks.txt"
    tasks.write_text(TASKS, encoding="utf-8")
    out = tmp_path / "out"
    code = main(["eval", "--tasks", str(tasks), "--prompts", "ps-none", "--out", str(out),
                 "--determinism", "1", "--quiet", "--set", "frequency_penalty=0.5"])
    assert code == 0
    data = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert data["meta"]["settings"]["frequency_penalty"] == 0.5
    assert len((out / "progress.jsonl").read_text().splitlines()) == 3
    assert main(["eval", "--prompts", "ps-chair", "--out", str(out)]) == 2
    assert main(["eval", "--set", "nonsense=1", "--tasks", str(tasks), "--out", str(out)]) == 2
