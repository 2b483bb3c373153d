"""Concept coverage: the matching rules of the reference file, and the shipped set itself."""

from __future__ import annotations

from importlib import resources

import pytest

from localbt.errors import FormatError
from localbt.evaluation.concepts import (
    coverage,
    covered,
    find_task,
    parse_concept,
    parse_concepts,
    read_concepts,
)
from localbt.tree import TaskTree, action, condition, fallback, sequence, three_layer

TEA = TaskTree(
    "Make tea",
    three_layer(
        "Make tea",
        [
            ["Boil water in the kettle", "Put a tea bag in the cups"],
            ["Pour the hot water into the cup", "Turn on the light"],
        ],
    ),
)


def test_groups_must_match_one_step() -> None:
    assert covered(TEA, [parse_concept("boil|heat + water|kettle")]) == [True]
    # "pour" and "bag" are both in the tree, but not in one step.
    assert covered(TEA, [parse_concept("pour + bag")]) == [False]


def test_short_alternatives_match_whole_words_and_plurals_only() -> None:
    assert covered(TEA, [parse_concept("cup")]) == [True]  # "cups"
    assert covered(TEA, [parse_concept("ket")]) == [False]  # not a prefix rule
    assert covered(TEA, [parse_concept("kett")]) == [True]  # prefix of "kettle"


def test_multi_word_alternatives_match_consecutive_words() -> None:
    assert covered(TEA, [parse_concept("turn on")]) == [True]
    assert covered(TEA, [parse_concept("on turn")]) == [False]


def test_conditions_and_the_root_do_not_count() -> None:
    root = sequence(
        "Milk tea", [fallback("f", [condition("if milk is added"), action("Stir the tea")])]
    )
    tree = TaskTree("Milk tea", root)
    assert coverage(tree, [parse_concept("milk")]) == 0.0
    assert coverage(tree, [parse_concept("stir")]) == 1.0


def test_bad_reference_lines_are_named() -> None:
    with pytest.raises(FormatError, match="refs:2"):
        parse_concepts("# c\nno tab here\n", source="refs")
    with pytest.raises(FormatError, match="twice"):
        parse_concepts("A\tx\na\ty\n")
    with pytest.raises(FormatError, match="empty alternative"):
        parse_concepts("A\tx|\n")


def test_shipped_reference_set() -> None:
    refs = read_concepts()
    assert len(refs) >= 35
    assert all(r.concepts for r in refs)
    assert find_task(refs, " make a cup of TEA ") is not None


def test_generalization_set_is_its_own_tasks() -> None:
    """The generalization set parses and shares no task with the development set."""
    general = read_concepts(str(resources.files("localbt").joinpath("data/concepts-general.tsv")))
    assert len(general) == 30
    assert all(r.concepts for r in general)
    dev = {r.task.lower() for r in read_concepts()}
    assert not dev & {r.task.lower() for r in general}
