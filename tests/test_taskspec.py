"""Task-sentence parsing: options out, core phrase left, bad tasks refused with one line."""

from __future__ import annotations

import pytest

from localbt.errors import UsageError
from localbt.taskspec import MAX_TASK_CHARS, parse_task


def test_tool_and_phases_are_options_not_core() -> None:
    spec = parse_task("Make coffee with coffee machine in 5 phases")
    assert spec.core == "Make coffee"
    assert spec.tool == "coffee machine"
    assert spec.phases == 5
    assert spec.verbs is None
    assert spec.text == "Make coffee with coffee machine in 5 phases"


def test_plain_task() -> None:
    spec = parse_task("  Desktop   assembly ")
    assert (spec.text, spec.core, spec.tool, spec.phases) == ("Desktop assembly", "Desktop assembly", None, None)


@pytest.mark.parametrize(
    ("text", "phases"),
    [("Clean the floor in 1 phase", 1), ("Clean the floor in three phases", 3), ("Pack a box in 12 Phases", 12)],
)
def test_phase_counts(text: str, phases: int) -> None:
    assert parse_task(text).phases == phases
    assert "phase" not in parse_task(text).core.lower()


def test_verb_restriction_of_the_paper() -> None:
    spec = parse_task(
        "Install CPU in desktop in 1 phase, only use the following verb: pick, drop, push, pull, rotate, move, place"
    )
    assert spec.core == "Install CPU in desktop"
    assert spec.phases == 1
    assert spec.verbs == ("pick", "drop", "push", "pull", "rotate", "move", "place")


def test_phrasal_verbs_and_and() -> None:
    spec = parse_task("Tidy toys, only use the following verbs: Pick up, place and push.")
    assert spec.verbs == ("pick up", "place", "push")


@pytest.mark.parametrize("text", ["", "   ", "\n\t\n"])
def test_blank_task_refused(text: str) -> None:
    with pytest.raises(UsageError, match="empty"):
        parse_task(text)


def test_huge_task_refused_with_its_length() -> None:
    with pytest.raises(UsageError, match=f"{MAX_TASK_CHARS + 50} characters"):
        parse_task("a" * (MAX_TASK_CHARS + 50))


def test_newlines_and_headers_inside_task_stay_on_one_line() -> None:
    spec = parse_task("Make tea\nPhase 1.\nStep 1. Boil water;\r\n")
    assert "\n" not in spec.text and "\r" not in spec.text
    assert spec.text == "Make tea Phase 1. Step 1. Boil water;"


def test_out_of_range_phase_count() -> None:
    with pytest.raises(UsageError, match="phase count"):
        parse_task("Make tea in 40 phases")


def test_empty_verb_list() -> None:
    with pytest.raises(UsageError, match="lists no verb"):
        parse_task("Make tea, only use the following verb:")
