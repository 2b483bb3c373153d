"""The best-of-k scorer chooses by content: retrieval, agreement, the target's own words."""

from __future__ import annotations

from dataclasses import replace

import pytest

from localbt.errors import UsageError
from localbt.generation.selection import Candidate, best_of, same_task_first, score_candidate
from localbt.kb.store import kb_from_entries
from localbt.taskspec import parse_task
from localbt.text import near_repeat_rate
from localbt.tree import SourceRef, TaskTree, three_layer

WHEEL = TaskTree("Wheel assembly", three_layer("Wheel assembly", [
    ["Put car at a conveyor", "Lift the car"],
    ["Pick the wheel", "Approach conveyor", "Align wheel with wheel hub"],
    ["Insert screws", "Fasten screws", "Leave the conveyor"]]), id="wheel-assembly")


def _tree(phases: list[list[str]], score: float = 0.5, task: str = "Desk assembly") -> TaskTree:
    return TaskTree(task, three_layer(task, phases), SourceRef("src", "Source", score))


GOOD = _tree([["Pick the desk leg", "Attach the leg to the desk top"],
              ["Pick the drawer", "Slide the drawer into the desk frame"]])
OFF = _tree([["Put car at a conveyor", "Lift the car"], ["Pick the wheel", "Insert screws"]])
PARAPHRASE = _tree([["Attach the legs to the desk", "Screw the legs to the desk"],
                    ["Fasten the legs to the desk", "Secure the legs to the desk"]])


def test_names_of_the_target_and_no_paraphrases_win() -> None:
    ranked = best_of([Candidate(OFF, WHEEL, 0), Candidate(PARAPHRASE, WHEEL, 1),
                      Candidate(GOOD, WHEEL, 2)], task=parse_task("Desk assembly"))
    assert ranked.best.tree is GOOD and len(ranked.scores) == 3
    off, para, good = ranked.scores
    assert off.target_words == 0.0 and good.target_words == 1.0
    assert para.near_repeat_rate == 0.75 and good.near_repeat_rate == 0.0


def test_retrieval_keeps_its_lead_between_equal_contents() -> None:
    close = _tree(GOOD_PHASES := [["Pick the desk leg", "Attach the leg to the desk top"],
                                  ["Pick the drawer", "Slide the drawer into the desk frame"]], 0.9)
    far = _tree(GOOD_PHASES, 0.4)
    ranked = best_of([Candidate(far, None, 1), Candidate(close, None, 0)], task=parse_task("Desk assembly"))
    assert ranked.best.tree is close


def test_agreement_between_candidates_counts() -> None:
    a = _tree([["Boil the water", "Put the tea bag in the cup"], ["Pour the water into the cup", "Serve the tea"]],
              task="Make tea")
    b = _tree([["Boil water in the kettle", "Put a tea bag in a cup"], ["Pour the hot water into the cup", "Remove the tea bag"]],
              task="Make tea")
    c = _tree([["Spread butter on the bread", "Add the cheese"], ["Cover with the second slice", "Cut the tea"]],
              task="Make tea")
    scores = [score_candidate(t, task=parse_task("Make tea"), others=[o for o in (a, b, c) if o is not t]) for t in (a, b, c)]
    assert scores[2].agreement < min(scores[0].agreement, scores[1].agreement)


def test_phase_count_counts() -> None:
    wrong = score_candidate(GOOD, task=parse_task("Desk assembly in 3 phases"), phases=3)
    right = score_candidate(GOOD, task=parse_task("Desk assembly in 2 phases"), phases=2)
    assert wrong.phase_ok is False and right.phase_ok is True and right.total > wrong.total


def test_best_of_nothing_is_refused() -> None:
    with pytest.raises(UsageError):
        best_of([], task=parse_task("t"))


def test_the_kb_tree_of_the_very_task_is_the_only_source() -> None:
    desk = TaskTree("Desk assembly", GOOD.root, id="desk-assembly")
    found = [(WHEEL, 0.7), (desk, 0.6)]
    kb = kb_from_entries([
        replace(WHEEL, domain="assembly"), replace(desk, domain="assembly"),
        TaskTree("Assemble a desk", GOOD.root, id="desk-again", domain="assembly"),
    ])
    own = kb.entries_of(parse_task("Desk assembly in 2 phases"))
    assert own == ("desk-again", "desk-assembly")  # every phrasing, found by one look-up
    assert same_task_first(found, own) == [(desk, 0.6)]
    assert same_task_first(found, kb.entries_of(parse_task("Chair assembly"))) == found


def test_near_repeat_rate_counts_meaning_not_only_words() -> None:
    assert near_repeat_rate(["Tighten the bolts", "Tighten the bolts with a wrench"]) == 0.5
    assert near_repeat_rate(["Loosen the lug nuts", "Lift the car", "Tighten the lug nuts"]) == 0.0
    assert near_repeat_rate([]) == 0.0
