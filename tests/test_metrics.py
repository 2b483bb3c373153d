"""The evaluation measures on hand-built trees whose values are known by counting."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from localbt.evaluation import checks
from localbt.evaluation import measures as metrics
from localbt.tree import (
    TaskTree,
    action,
    condition,
    fallback,
    phase_compliance,
    sequence,
    three_layer,
)

REPO = Path(__file__).resolve().parents[1]


def _kb(entry: str) -> TaskTree:
    data = json.loads((REPO / "kb" / f"{entry}.json").read_text(encoding="utf-8"))

    def node(obj):  # type: ignore[no-untyped-def]
        kids = tuple(node(c) for c in obj.get("children", ()))
        return sequence(obj["name"], kids) if kids else action(obj["name"])

    return TaskTree(task=data["task"], root=node(data["root"]), id=data["id"])


WHEEL = _kb("wheel-assembly")
DESKTOP = _kb("desktop-assembly")


def test_paper_sources_have_r_two_thirds_and_eight_steps() -> None:
    for src in (WHEEL, DESKTOP):
        assert metrics.structure_ratio(src.root) == pytest.approx(2 / 3)
        assert metrics.n_total(src) == 8
    assert metrics.n_mate(WHEEL) == 1
    assert metrics.n_mate(DESKTOP) == 5


def test_two_layer_tree_has_r_zero() -> None:
    flat = sequence("Desk assembly", [action("Pick the leg"), action("Attach the leg")])
    assert metrics.phase_action_counts(flat) == [0, 0]
    assert metrics.structure_ratio(flat) == 0.0
    assert metrics.n_total(flat) == 2


def test_mixed_second_layer_has_n_min_zero() -> None:
    mixed = sequence("t", [sequence("Phase 1", [action("a"), action("b")]), action("c")])
    assert metrics.structure_ratio(mixed) == 0.0


def test_conditions_omitted_and_fallback_action_counts() -> None:
    root = sequence(
        "t",
        [
            sequence(
                "Phase 1",
                [
                    action("Pick the arm"),
                    fallback("Move arm", [condition("if reaches location"), action("Move arm")]),
                    condition("if ready"),
                ],
            ),
            sequence("Phase 2", [action("x"), action("y"), action("z"), action("w")]),
        ],
    )
    assert metrics.phase_action_counts(root) == [2, 4]
    assert metrics.structure_ratio(root) == 0.5
    assert metrics.n_total(root) == 6


def test_expanded_step_counts_once_in_its_phase() -> None:
    expanded = sequence("Install CPU", [action("Pick the CPU"), action("Place the CPU")])
    root = sequence("t", [sequence("Phase 1", [expanded, action("b")]),
                          sequence("Phase 2", [action("c"), action("d")])])
    assert metrics.structure_ratio(root) == 1.0
    assert metrics.n_total(root) == 5  # N_total counts every Action of the whole tree


def test_equal_phases_give_r_one_and_empty_tree_zero() -> None:
    assert metrics.structure_ratio(three_layer("t", [["a", "b"], ["c", "d"]])) == 1.0
    assert metrics.structure_ratio(action("lonely")) == 0.0


def test_similarity_normalization() -> None:
    assert metrics.step_similarity("Insert screws", "insert the screw.") == 1.0
    assert metrics.step_similarity(
        "Connect the RAM to the motherboard", "Connect the fan to the motherboard"
    ) == pytest.approx(0.75)
    assert metrics.step_similarity("Pick the wheel", "Wash the dishes") == 0.0


def test_duplicate_step_rate() -> None:
    root = three_layer("t", [["Pick the cup", "Pick the cup", "Place the cup"],
                             ["Pick the cups", "Wash the plate"]])
    assert metrics.duplicate_step_rate(root) == pytest.approx(2 / 5)
    assert metrics.duplicate_step_rate(three_layer("t", [["a b", "c d"]])) == 0.0


def test_source_copy_rate() -> None:
    target = three_layer("Desk assembly", [["Put car at a conveyor", "Lift the desk"],
                                           ["Insert the screws", "Attach legs to the top"]])
    # "Insert the screws" equals "Insert screws" once normalized; "Lift the desk" shares only
    # "lift" with "Lift the car" (similarity 0.5).
    assert metrics.source_copy_rate(target, WHEEL) == pytest.approx(2 / 4)
    assert metrics.source_copy_rate(WHEEL, WHEEL) == 1.0
    assert metrics.source_copy_rate(target, None) == 0.0


def test_phase_compliance() -> None:
    root = three_layer("t", [["a"], ["b"], ["c"]])
    assert phase_compliance(root, 3) is True
    assert phase_compliance(root, 5) is False
    assert phase_compliance(root, None) is None


def test_primitive_rate_with_a_judge() -> None:
    root = three_layer("t", [["Pick the cup", "Install the CPU"], ["Move the arm", "Weld"]])
    judge = lambda s: s.split()[0].lower() in {"pick", "move"}  # noqa: E731
    assert checks.primitive_rate(root, judge=judge) == 0.5


def test_mean_skips_none() -> None:
    assert metrics.mean([1, None, 0]) == 0.5
    assert metrics.mean([None]) is None


@pytest.mark.encoder
def test_target_affinity_with_the_real_encoder(encoder) -> None:  # type: ignore[no-untyped-def]
    on_target = three_layer("Make coffee", [["Grind the coffee beans", "Fill the water tank"],
                                            ["Brew the coffee", "Pour coffee into the cup"]])
    assert metrics.target_affinity(on_target, "Make coffee", "Wheel assembly", encoder) == 1.0
    # The wheel source's own steps are closer to "Wheel assembly" than to coffee making.
    assert metrics.target_affinity(WHEEL, "Make coffee", "Wheel assembly", encoder) <= 0.25
    assert metrics.target_affinity(WHEEL, "Wheel assembly", "Wheel assembly", encoder) is None
    assert metrics.target_affinity(WHEEL, "Make coffee", None, encoder) is None


def test_btcpp_tick_ok_on_a_constructed_tree() -> None:
    tree = TaskTree(
        task="t",
        root=sequence("t", [sequence("Phase 1", [
            fallback("Move arm", [condition("if reaches location"), action("Move arm")]),
            action("Pick the cup")])]),
    )
    assert checks.btcpp_tick_ok(tree) is True


def test_measures_import_neither_construction_nor_formats() -> None:
    """The best-of-k selector imports the measures: they must stay free of the heavier parts."""
    import subprocess
    import sys

    code = ("import sys, localbt.evaluation.measures; "
            "print(sorted(m for m in sys.modules if m.startswith(('localbt.construction', "
            "'localbt.formats'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
