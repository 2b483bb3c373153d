"""Fallback + Condition insertion for steps with extra specification."""

from __future__ import annotations

from pathlib import Path

import pytest

from localbt.construction.conditions import (
    add_conditions,
    condition_text,
    guard,
    is_guarded,
    participle,
    third_person,
)
from localbt.tree import CONDITION, FALLBACK, action, three_layer, validate, walk

DATA = Path(__file__).parent / "data" / "conditions.tsv"


def _rows() -> list[tuple[str, str | None]]:
    rows: list[tuple[str, str | None]] = []
    for line in DATA.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") or line.startswith("step\t") or not line.strip():
            continue
        step, cond = line.split("\t")
        rows.append((step, None if cond == "-" else cond))
    return rows


def test_example_set_is_big_enough() -> None:
    rows = _rows()
    assert sum(c is not None for _, c in rows) >= 30
    assert sum(c is None for _, c in rows) >= 5


@pytest.mark.parametrize(("step", "expected"), _rows())
def test_condition_phrasing(step: str, expected: str | None) -> None:
    assert condition_text(step) == expected


def test_paper_examples() -> None:
    assert condition_text("Move robot arm to desired location") == "if reaches desired location"
    assert condition_text("Tighten clamps for stability") == "if stable"


def test_word_forms() -> None:
    assert [participle(v) for v in ("secure", "tighten", "hold", "carry")] == [
        "secured",
        "tightened",
        "held",
        "carried",
    ]
    assert [third_person(v) for v in ("match", "reach", "fit", "carry")] == [
        "matches",
        "reaches",
        "fits",
        "carries",
    ]


def test_guard_puts_the_condition_left_of_the_action() -> None:
    node = guard(action("Tighten clamps for stability"), "if stable")
    assert node.type == FALLBACK and is_guarded(node)
    assert [c.type for c in node.children] == [CONDITION, "Action"]
    assert node.children[0].name == "if stable"
    validate(node)


def test_add_conditions_guards_only_steps_with_extra_and_is_idempotent() -> None:
    root = three_layer(
        "Task",
        [["Pick the wheel", "Move robot arm to desired location"], ["Tighten clamps for stability"]],
    )
    once = add_conditions(root)
    validate(once)
    guarded = [n.name for _, n in walk(once) if is_guarded(n)]
    assert guarded == ["Move robot arm to desired location", "Tighten clamps for stability"]
    assert once.children[0].children[0] == action("Pick the wheel")
    assert add_conditions(once) == once
