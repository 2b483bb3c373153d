"""py_trees: the build (types, explicit memory), ticking with stubs, and agreement with BT.CPP."""

from __future__ import annotations

from typing import Any

import py_trees
import pytest
from hypothesis import given, settings
from tree_strategies import task_trees

from localbt.formats import TickResult, ticking
from localbt.formats.pytrees import ascii, to_pytrees
from localbt.tree import Node, TaskTree, action, condition, fallback, sequence

DESK = TaskTree("Desk", sequence("Desk", [
    sequence("Phase 1", [action("Place the desktop"),
                         fallback("Reach", [condition("if reached"), action("Move the arm")])]),
    sequence("Phase 2", [action("Pick the screw")]),
]))


def tick(tree: TaskTree, **options: Any) -> TickResult:
    """A stub run in py_trees, the engine these tests are about."""
    return ticking.tick(tree, engine="pytrees", **options)


def test_build_maps_types_and_sets_memory_explicitly() -> None:
    root = to_pytrees(TaskTree("T", sequence("T", [
        fallback("F", [condition("c"), action("a")]),
        Node("ReactiveSequence", "R", (action("b"),)),
        Node("ReactiveFallback", "RF", (action("b"),)),
        Node("Inverter", "inv", (action("x"),)),
        Node("PipelineSequence", "P", (action("y"), action("z"))),
        Node("RecoveryNode", "Rec", (action("y"), action("z"))),
    ])))
    assert isinstance(root, py_trees.composites.Sequence) and root.memory is True
    f, r, rf, inv, pipe, rec = root.children
    assert isinstance(f, py_trees.composites.Selector) and f.memory is True
    assert isinstance(r, py_trees.composites.Sequence) and r.memory is False
    assert isinstance(rf, py_trees.composites.Selector) and rf.memory is False
    assert isinstance(inv, py_trees.decorators.Inverter)
    assert isinstance(pipe, py_trees.composites.Sequence)
    assert isinstance(rec, py_trees.composites.Selector)
    assert [c.name for c in f.children] == ["c", "a"]


def test_tick_trace_and_status() -> None:
    result = tick(DESK)
    assert result.engine == "pytrees" and result.status == "SUCCESS" and result.complete
    assert result.trace == [("Place the desktop", "SUCCESS"), ("if reached", "FAILURE"),
                            ("Move the arm", "SUCCESS"), ("Pick the screw", "SUCCESS")]
    skipped = tick(DESK, condition_status="SUCCESS")
    assert ("Move the arm", "SUCCESS") not in skipped.trace


def test_failing_sequence_and_decorators() -> None:
    tree = TaskTree("T", sequence("T", [
        Node("ForceSuccess", "fs", (condition("is wet"),)),
        Node("Inverter", "inv", (condition("is blocked"),)),
        condition("is done"),
        action("never"),
    ]))
    result = tick(tree)
    assert result.status == "FAILURE"
    assert [name for name, _ in result.trace] == ["is wet", "is blocked", "is done"]


def test_running_trees_stop_at_the_budget() -> None:
    tree = TaskTree("T", Node("KeepRunningUntilFailure", "k", (action("patrol"),)))
    result = tick(tree, max_ticks=5)
    assert result.status == "RUNNING" and not result.complete and result.ticks == 5


@settings(max_examples=40, deadline=None)
@given(task_trees(imported=False))
def test_same_trace_as_behaviortree_cpp_on_generated_trees(tree: TaskTree) -> None:
    for status in ("SUCCESS", "FAILURE"):
        ours = tick(tree, condition_status=status)
        real = ticking.tick(tree, engine="btcpp", condition_status=status)
        assert (ours.status, ours.trace) == (real.status, real.trace)


@pytest.mark.parametrize("unicode", [False, True])
def test_ascii_drawing(unicode: bool) -> None:
    text = ascii(DESK, unicode=unicode)
    assert text == ascii(DESK, unicode=unicode)
    for name in ("Desk", "Phase 1", "Reach", "if reached", "Pick the screw"):
        assert name in text
    if not unicode:
        assert text.isascii()
    # unicode=True draws box characters where py_trees finds a unicode console, else ASCII.
