"""The best-of-k scorer prefers on-target, non-copying, non-repeating, balanced candidates."""

from __future__ import annotations

import pytest

from localbt.errors import UsageError
from localbt.generation.selection import (
    Candidate,
    Weights,
    best_of,
    same_task_first,
    score_candidate,
)
from localbt.tree import TaskTree, three_layer

WHEEL = TaskTree("Wheel assembly", three_layer("Wheel assembly", [
    ["Put car at a conveyor", "Lift the car"],
    ["Pick the wheel", "Approach conveyor", "Align wheel with wheel hub"],
    ["Insert screws", "Fasten screws", "Leave the conveyor"]]), id="wheel-assembly")


def _tree(phases: list[list[str]]) -> TaskTree:
    return TaskTree("Desk assembly", three_layer("Desk assembly", phases))


GOOD = _tree([["Pick the desk leg", "Attach the leg to the desk top"],
              ["Pick the drawer", "Slide the drawer into the desk frame"]])
COPY = _tree([["Put car at a conveyor", "Lift the car"], ["Pick the wheel", "Insert screws"]])
REPEAT = _tree([["Pick the desk leg", "Pick the desk leg"], ["Pick the desk leg", "Pick the desk leg"]])


@pytest.mark.encoder
def test_scores_order_good_over_copy_and_repeat(encoder) -> None:  # type: ignore[no-untyped-def]
    good = score_candidate(GOOD, WHEEL, task="Desk assembly", encoder=encoder)
    copy = score_candidate(COPY, WHEEL, task="Desk assembly", encoder=encoder)
    rep = score_candidate(REPEAT, WHEEL, task="Desk assembly", encoder=encoder)
    assert good.total > copy.total and good.total > rep.total
    assert copy.source_copy_rate == 1.0 and rep.duplicate_step_rate == 0.75
    assert good.structure_ratio == 1.0 and good.n_total == 4
    ranked = best_of([Candidate(COPY, WHEEL, 0), Candidate(REPEAT, WHEEL, 1),
                      Candidate(GOOD, WHEEL, 2)], task="Desk assembly", encoder=encoder)
    assert ranked.best.tree is GOOD and ranked.index == 2 and len(ranked.scores) == 3


@pytest.mark.encoder
def test_ties_go_to_the_better_retrieved_source(encoder) -> None:  # type: ignore[no-untyped-def]
    ranked = best_of([Candidate(GOOD, WHEEL, 1), Candidate(GOOD, WHEEL, 0)],
                     task="Desk assembly", encoder=encoder)
    assert ranked.index == 1


@pytest.mark.encoder
def test_phase_count_counts(encoder) -> None:  # type: ignore[no-untyped-def]
    w = Weights(phases=5.0)
    two = score_candidate(GOOD, WHEEL, task="Desk assembly in 3 phases", phases=3,
                          encoder=encoder, weights=w)
    assert two.phase_ok is False
    ok = score_candidate(GOOD, WHEEL, task="Desk assembly in 2 phases", phases=2,
                         encoder=encoder, weights=w)
    assert ok.phase_ok is True and ok.total > two.total


def test_best_of_nothing_is_refused() -> None:
    with pytest.raises(UsageError):
        best_of([], task="t")


def test_the_kb_tree_of_the_very_task_is_the_only_source() -> None:
    desk = TaskTree("Desk assembly", GOOD.root, id="desk-assembly")
    found = [(WHEEL, 0.7), (desk, 0.6)]
    assert same_task_first(found, "Desk assembly in 2 phases") == [(desk, 0.6)]
    assert same_task_first(found, "Chair assembly") == found


@pytest.mark.encoder
def test_copying_the_very_task_scores_as_on_target(encoder) -> None:  # type: ignore[no-untyped-def]
    desk = TaskTree("Desk assembly", GOOD.root, id="desk-assembly")
    own = score_candidate(GOOD, desk, task="Desk assembly", encoder=encoder)
    assert own.source_copy_rate == 0.0 and own.target_affinity is None
    other = score_candidate(GOOD, WHEEL, task="Desk assembly", encoder=encoder)
    assert own.total >= other.total
