"""One task, however it is phrased: the key that reuse of a KB entry and ``--holdout`` compare."""

from __future__ import annotations

import pytest

from localbt.taskspec import same_task
from localbt.text import task_key, verb_of_noun


@pytest.mark.parametrize(
    ("a", "b"),
    [
        ("Desktop assembly", "Assemble a desktop"),
        ("Nightstand assembly", "assemble the nightstand"),
        ("Plant watering", "Water the plants"),
        ("Light bulb replacement", "Replace a light bulb"),
        ("Dish washing", "Wash the dishes"),
        ("Box packing", "Pack the boxes"),
        ("Conveyor lubrication", "Lubricate the conveyor"),
        ("Tent setup", "Set up a tent"),
        ("Trash removal", "Remove the trash"),
        ("Tire change", "Change the tires"),
        ("Prepare a bottle of baby formula", "Prepare a baby formula bottle"),
    ],
)
def test_the_same_task_phrased_two_ways(a: str, b: str) -> None:
    assert task_key(a) == task_key(b)
    assert same_task(a, b)
    assert same_task(a, f"{b} in 2 phases")


@pytest.mark.parametrize(
    ("a", "b"),
    [
        ("Desk lamp assembly", "Desk assembly"),
        ("Fold the laundry", "Do the laundry"),
        ("Clean the building", "Build the clean room"),
        ("Make a cup of tea", "Make iced tea"),
        ("Wash the car", "Car wax"),
    ],
)
def test_different_tasks_stay_apart(a: str, b: str) -> None:
    assert not same_task(a, b)


def test_nouns_of_work_name_their_verb() -> None:
    assert [
        verb_of_noun(w)
        for w in (
            "installation",
            "replacement",
            "cleaning",
            "cutting",
            "preparation",
            "calibration",
            "repair",
            "assembly",
            "table",
        )
    ] == ["install", "replace", "clean", "cut", "prepare", "calibrate", "repair", "assemble", None]


def test_the_spec_carries_its_key_and_the_kb_answers_by_look_up() -> None:
    from localbt.kb.store import kb_from_entries
    from localbt.taskspec import parse_task, task_key_of
    from localbt.tree import TaskTree, three_layer

    spec = parse_task("Assemble a desktop in 3 phases")
    assert spec.key == task_key("Desktop assembly") == task_key_of("Desktop assembly")
    assert task_key_of("") is None  # no task line: no key, never "the same task"

    def entry(entry_id: str, task: str) -> TaskTree:
        return TaskTree(task, three_layer(task, [["Pick it"]]), id=entry_id, domain="assembly")

    kb = kb_from_entries(
        [
            entry("b", "Desktop assembly"),
            entry("a", "Assemble the desktop"),
            entry("c", "Wheel assembly"),
        ]
    )
    assert kb.entries_of(spec) == ("a", "b")
    assert kb.entries_of(parse_task("Chair assembly")) == ()
    assert kb.task_keys["c"] == task_key("Wheel assembly")


def test_generate_parses_the_task_once_and_never_when_handed_the_spec(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Every parse of a task text goes through ``taskspec.clean``: counting its calls with the
    task counts the parses, whichever module asked."""
    from localbt import taskspec
    from localbt.llm import FakeDecoder
    from localbt.pipeline import Pipeline

    answer = "Phase 1.\nStep 1. Pick the desktop case;\nStep 2. Place the desktop case.\n"
    pipeline = Pipeline(decoder=FakeDecoder(lambda prompt: answer), expand="none")
    assert pipeline._kb().task_keys  # the KB's own keys: computed once, not per task
    task = "Desktop assembly in 1 phase"
    seen: list[str] = []
    real_clean = taskspec.clean
    monkeypatch.setattr(taskspec, "clean", lambda text: seen.append(text) or real_clean(text))
    pipeline.generate(task, source="wheel-assembly")
    assert seen.count(task) == 1
    seen.clear()
    spec = taskspec.parse_task(task)
    seen.clear()
    pipeline.generate(spec, source="wheel-assembly")
    pipeline.fragment(spec, source="wheel-assembly")
    assert [t for t in seen if "Desktop" in t] == []
