"""One task, however it is phrased: the key that reuse of a KB entry and ``--holdout`` compare."""

from __future__ import annotations

import pytest

from localbt.generation.selection import same_task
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
