"""The part-mating classifier against hand labels, and the paper's two source counts."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from localbt.evaluation.mating import classify, count_mating, is_mating

LABELS = Path(__file__).parent / "data" / "mating_labels.tsv"

#: Measured on the 64 labelled steps: accuracy 0.953, Cohen's kappa 0.905 (3 misses: verbs
#: outside the rule lists). Floors sit a little below, so a regression fails.
ACCURACY_FLOOR = 0.93
KAPPA_FLOOR = 0.85


def _labelled() -> list[tuple[str, int]]:
    text = LABELS.read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    rows = list(csv.DictReader(lines, delimiter="\t"))
    return [(r["step"], int(r["label"])) for r in rows]


def agreement(pairs: list[tuple[int, int]]) -> tuple[float, float]:
    """(accuracy, Cohen's kappa) of (label, prediction) pairs."""
    n = len(pairs)
    po = sum(1 for y, p in pairs if y == p) / n
    py = sum(y for y, _ in pairs) / n
    pp = sum(p for _, p in pairs) / n
    pe = py * pp + (1 - py) * (1 - pp)
    return po, (po - pe) / (1 - pe)


def test_labelled_set_is_big_enough_and_balanced() -> None:
    rows = _labelled()
    assert len(rows) >= 40
    positives = sum(y for _, y in rows)
    assert 0.25 * len(rows) < positives < 0.75 * len(rows)


def test_agreement_with_hand_labels() -> None:
    pairs = [(y, int(is_mating(s))) for s, y in _labelled()]
    accuracy, kappa = agreement(pairs)
    assert accuracy >= ACCURACY_FLOOR, accuracy
    assert kappa >= KAPPA_FLOOR, kappa


def test_paper_source_counts() -> None:
    wheel = ["Put car at a conveyor", "Lift the car", "Pick the wheel", "Approach conveyor",
             "Align wheel with wheel hub", "Insert screws", "Fasten screws", "Leave the conveyor"]
    desktop = ["Attach the CPU to the motherboard", "Connect the CPU fan to the motherboard",
               "Secure the CPU with screws", "Connect the RAM to the motherboard",
               "Secure the RAM with screws", "Connect the graphics card to the motherboard",
               "Connect the hard drive to the motherboard", "Secure the hard drive with screws"]
    assert count_mating(wheel) == 1  # paper 4.4: "only 1 part-mating operation"
    assert count_mating(desktop) == 5  # paper 4.4: "5 part-mating operations"


@pytest.mark.parametrize(
    ("step", "expected"),
    [
        ("Insert the screws", False),
        ("Insert the battery into the remote", True),
        ("Secure the lid with bolts", False),
        ("Bolt the lid to the housing", True),
        ("Plug in the charger", True),
        ("Carefully attach the hose", True),
        ("Detach the hose", False),
        ("", False),
    ],
)
def test_rules(step: str, expected: bool) -> None:
    assert is_mating(step) is expected


def test_classify_explains() -> None:
    call = classify("Align the rotor with the stator")
    assert call.verb == "align" and call.object == ("rotor",)
    assert call.preposition == "with" and call.complement == ("stator",)
    assert call.mating and "align" in call.rule
