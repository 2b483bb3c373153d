"""Which words of the source's subject the other retrieved procedures vouch for."""

from __future__ import annotations

from localbt.generation.neighbours import foreign_subject_words, vouched_words
from localbt.generation.request import step_guard
from localbt.generation.settings import GenerationSettings
from localbt.tree import TaskTree, three_layer


def _kb_tree(entry_id: str, task: str, phases: list[list[str]]) -> TaskTree:
    return TaskTree(task, three_layer(task, phases), id=entry_id)


TRASH_BAG = _kb_tree(
    "trash-bag",
    "Replace the trash bag in the kitchen bin",
    [
        ["Open the lid of the kitchen trash bin", "Tie the drawstring of the full bag"],
        ["Lift the full bag out of the bin", "Stretch a new bag over the bin rim"],
    ],
)
TRASH_CAN = _kb_tree(
    "trash-can",
    "Wash the trash can",
    [
        ["Empty the trash can into the outdoor bin"],
        ["Insert a new trash bag into the can"],
    ],
)
SHREDDER = _kb_tree(
    "shredder",
    "Empty the paper shredder bin",
    [
        ["Pull out the shredder bin", "Lift the full bag out of the bin"],
        ["Place a new bag in the shredder bin"],
    ],
)
BAG_CHECKOUT = _kb_tree(
    "bagging",
    "Bag groceries at checkout",
    [
        ["Open a paper bag", "Place the heavy items in the bag"],
    ],
)
DISHWASHER = _kb_tree(
    "dishwasher",
    "Unload the dishwasher",
    [
        ["Open the dishwasher door", "Pull out the bottom rack"],
    ],
)
LOAD_DISHWASHER = _kb_tree(
    "load-dishwasher",
    "Load the dishwasher",
    [
        ["Open the dishwasher door", "Add a detergent tablet"],
    ],
)
DISH_RACK = _kb_tree(
    "dish-rack",
    "Put away dishes from the drying rack",
    [
        ["Check that the dishes in the rack are dry", "Stack the plates in the cupboard"],
    ],
)


def test_a_word_two_other_procedures_use_is_the_targets() -> None:
    foreign = foreign_subject_words(
        TRASH_BAG, "Empty the trash bins", [TRASH_BAG, TRASH_CAN, SHREDDER]
    )
    assert "bag" not in foreign  # the trash can and the shredder procedures handle bags
    assert foreign == {"kitchen"}


def test_one_voice_is_not_enough_and_the_source_does_not_vote() -> None:
    assert vouched_words({"bag"}, TRASH_BAG, [TRASH_BAG, TRASH_CAN], votes=2) == frozenset()
    assert vouched_words({"bag"}, TRASH_BAG, [TRASH_BAG, TRASH_CAN], votes=1) == {"bag"}


def test_procedures_about_the_word_itself_do_not_vouch_for_it() -> None:
    # Washing the dishes from unloading the dishwasher: the procedures that use "dishwasher"
    # are about the dishwasher, so it stays the source's own subject.
    neighbours = [DISHWASHER, LOAD_DISHWASHER, DISH_RACK]
    assert foreign_subject_words(DISHWASHER, "Wash the dishes", neighbours) == {"dishwasher"}
    # ... and a word that is the subject of one voter counts only the others' voices.
    assert vouched_words({"bag"}, TRASH_BAG, [BAG_CHECKOUT, TRASH_CAN], votes=2) == frozenset()


def test_without_neighbours_or_votes_every_subject_word_is_foreign() -> None:
    assert foreign_subject_words(TRASH_BAG, "Empty the trash bins") == {"bag", "kitchen"}
    neighbours = [TRASH_CAN, SHREDDER]
    assert foreign_subject_words(TRASH_BAG, "Empty the trash bins", neighbours, votes=None) == {
        "bag",
        "kitchen",
    }


def test_the_guard_lets_vouched_words_through_when_asked_to() -> None:
    text = "Phase 1.\nStep 1. Lift the full bag out of the trash bin;\n"
    neighbours = [TRASH_BAG, TRASH_CAN, SHREDDER]
    voting = GenerationSettings(subject_votes=2)
    guard = step_guard(TRASH_BAG, "Empty the trash bins", voting, neighbours)
    assert guard is not None and not guard.refuse(text)
    strict = step_guard(TRASH_BAG, "Empty the trash bins", GenerationSettings(), neighbours)
    assert strict is not None and strict.refuse(text)
    assert strict.refused == [
        "Lift the full bag out of the trash bin (names the source task's subject)"
    ]


def test_an_imported_tree_with_a_long_summary_as_task_still_votes() -> None:
    # Imported BehaviorTree.CPP trees may carry a summary longer than any one-line task.
    summary = "Navigate to the kitchen and wait for the operator, " * 8
    imported = _kb_tree("imported", summary.strip(), [["Lift the full bag", "Carry the bag"]])
    assert vouched_words({"bag"}, TRASH_BAG, [imported, TRASH_CAN], votes=2) == {"bag"}
    assert vouched_words({"kitchen"}, TRASH_BAG, [imported, TRASH_CAN], votes=1) == frozenset()
