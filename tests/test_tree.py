"""The tree IR: categories, walking, the Phase-Step shape, validation that names the node."""

from __future__ import annotations

import pytest

from localbt.errors import ValidationError
from localbt.tree import (
    Category,
    Node,
    action,
    actions,
    condition,
    depth,
    fallback,
    is_three_layer,
    leaves,
    phases_of,
    sequence,
    three_layer,
    validate,
    walk,
)

PHASES = [["Place the desktop", "Pick the screw", "Insert the screw"], ["Drop the tool"]]


def test_three_layer_shape_and_phases_round_trip() -> None:
    root = three_layer("Desktop assembly", PHASES)
    assert root.type == "Sequence" and root.name == "Desktop assembly"
    assert [p.name for p in root.children] == ["Phase 1", "Phase 2"]
    assert is_three_layer(root)
    assert depth(root) == 3
    assert phases_of(root) == PHASES
    assert [a.name for a in actions(root)] == [s for p in PHASES for s in p]


def test_walk_paths_name_phases_and_steps() -> None:
    root = three_layer("T", PHASES)
    paths = [p for p, _ in walk(root)]
    assert paths[:3] == ["root", "root/Phase 1", "root/Phase 1/Step 1"]
    assert "root/Phase 2/Step 1" in paths


def test_kind_of_builtin_custom_and_leaf_types() -> None:
    assert Node("Inverter", "n", (action("a"),)).kind is Category.DECORATOR
    assert Node("ReactiveSequence", "n", (action("a"),)).kind is Category.CONTROL
    assert action("a").kind is Category.ACTION and condition("c").is_leaf
    # Unknown types: the declared category wins, else the shape decides.
    assert Node("RateController", "r", (action("a"),)).kind is Category.DECORATOR
    assert Node("PipelineSequence", "p", (action("a"),), category=Category.CONTROL).kind is (
        Category.CONTROL
    )
    assert Node("RoundRobin", "r", (action("a"), action("b"))).kind is Category.CONTROL


@pytest.mark.parametrize(
    ("root", "path", "needle"),
    [
        (sequence("T", [sequence("Phase 1", [action("a")]), sequence("Phase 2", [])]),
         "root/Phase 2", "no children"),
        (sequence("T", [sequence("Phase 1", [action("a"), action("  ")])]),
         "root/Phase 1/Step 2", "empty name"),
        (sequence("T", [Node("Action", "a", (action("b"),))]), "root/Step 1", "is a leaf"),
        (sequence("T", [Node("Inverter", "inv", (action("a"), action("b")))]), "root/inv",
         "exactly 1 child"),
        (sequence("T", [fallback("F", [condition("if ok"), Node("", "x")])]), "root/F/x",
         "type is empty"),
    ],
)
def test_validation_names_the_node_by_path(root: Node, path: str, needle: str) -> None:
    with pytest.raises(ValidationError) as info:
        validate(root)
    assert info.value.path == path
    assert needle in str(info.value)
    assert str(info.value).startswith(path + ": ")


def test_phases_of_refuses_a_deeper_tree() -> None:
    root = sequence("T", [sequence("P", [fallback("F", [condition("c"), action("a")])])])
    assert not is_three_layer(root)
    with pytest.raises(ValidationError):
        phases_of(root)


def test_nodes_are_hashable_and_extra_takes_part_in_equality() -> None:
    a = Node("Action", "x", extra={"note": [1, 2]})
    b = Node("Action", "x", extra={"note": [1, 2]})
    assert a == b and hash(a) == hash(b)
    assert a != Node("Action", "x")
    assert {a, b} == {a}
    assert len(leaves(sequence("s", [a, condition("c")]))) == 2
