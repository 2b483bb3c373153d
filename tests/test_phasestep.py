"""Phase-Step text: render, parse, the identity between them, and clear errors."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from localbt.errors import ParseError, ValidationError
from localbt.formats.phasestep import check_step_text, parse, render, render_tree
from localbt.tree import action, condition, fallback, sequence, three_layer

PAPER = [
    ["Put car at a conveyor", "Lift the car"],
    ["Pick the wheel", "Approach conveyor", "Align wheel with wheel hub"],
]


def test_render_matches_the_paper_form() -> None:
    assert render(PAPER) == (
        "Phase 1.\n"
        "Step 1. Put car at a conveyor;\n"
        "Step 2. Lift the car.\n"
        "Phase 2.\n"
        "Step 1. Pick the wheel;\n"
        "Step 2. Approach conveyor;\n"
        "Step 3. Align wheel with wheel hub.\n"
    )


def test_parse_reads_the_paper_form() -> None:
    assert parse(render(PAPER)) == PAPER


def test_tolerates_crlf_blank_lines_stray_spaces_and_a_preamble() -> None:
    text = (
        "Procedures:\r\n\r\n  Phase 1.  \r\n Step 1.   Put  car at a conveyor ;\r\n"
        "\r\nStep 2. Lift the car\r\n   Phase 2.\r\nStep 1. Pick the wheel;\r\n"
        "Step 2. Approach conveyor.\r\nStep 3. Align wheel with wheel hub"
    )
    assert parse(text) == PAPER


def test_a_step_wrapped_over_two_lines_is_one_step() -> None:
    text = "Phase 1.\nStep 1. Move robot arm to\n   desired location;\nStep 2. Tighten clamps.\n"
    assert parse(text) == [["Move robot arm to desired location", "Tighten clamps"]]


def test_several_items_on_one_line() -> None:
    text = "Phase 1. Step 1. Pick the wheel; Step 2. Lift it. Phase 2. Step 1. Drop it."
    assert parse(text) == [["Pick the wheel", "Lift it"], ["Drop it"]]


def test_steps_without_a_phase_header_are_one_phase() -> None:
    assert parse("Step 1. Pick the cup;\nStep 2. Place the cup.") == [
        ["Pick the cup", "Place the cup"]
    ]


def test_a_phase_title_is_dropped() -> None:
    assert parse("Phase 1: Preparation\nStep 1. Pick the cup.") == [["Pick the cup"]]


@pytest.mark.parametrize(
    ("text", "line", "column", "needle"),
    [
        ("Phase 1.\nStep 2. Pick.", 2, 1, "expected 'Step 1.'"),
        ("Phase 1.\nStep 1. Pick.\nPhase 3.\nStep 1. Drop.", 3, 1, "expected 'Phase 2.'"),
        ("Phase 2.\nStep 1. Pick.", 1, 1, "expected 'Phase 1.'"),
        ("Phase 1.\nPhase 2.\nStep 1. Pick.", 1, 1, "Phase 1 has no steps"),
        ("Phase 1.\nStep 1. Pick.\nPhase 2.\n", 3, 1, "Phase 2 has no steps"),
        ("Phase 1.\nStep 1. Pick the cup; drop it;", 2, 21, "';' inside a step"),
        ("Phase 1.\nStep 1. Pick.\nand then drop", 3, 1, "text after the end of Step 1"),
        ("Hello there", 1, 1, "expected 'Phase 1.' or 'Step 1.'"),
        ("", 1, 1, "no 'Phase 1.' or 'Step 1.' found"),
        ("Phase 1.\nStep 1. ;", 2, 1, "step has no text"),
        ("Phase 1.\n  Step 1. Pick.\n  Step 3. Drop.", 3, 3, "found 'Step 3'"),
    ],
)
def test_malformed_text_names_line_and_column(
    text: str, line: int, column: int, needle: str
) -> None:
    with pytest.raises(ParseError) as info:
        parse(text, source="answer.txt")
    err = info.value
    assert (err.line, err.column) == (line, column), str(err)
    assert needle in str(err)
    assert str(err).startswith(f"answer.txt:{line}:{column}: ")


@pytest.mark.parametrize(
    "bad",
    ["", " Pick", "Pick ", "Pick  the cup", "Pick; drop", "Pick\nthe cup", "Go to Step 3. now",
     "Finish phase 2: quickly", "Tab\there"],
)
def test_render_refuses_text_that_would_not_read_back(bad: str) -> None:
    with pytest.raises(ValidationError) as info:
        render([["Pick the cup", bad]], task="Demo")
    assert "Demo/Phase 1/Step 2" in str(info.value)


def test_render_refuses_empty_phases_and_trees() -> None:
    with pytest.raises(ValidationError, match="at least one phase"):
        render([])
    with pytest.raises(ValidationError, match="Phase 2 has no steps"):
        render([["Pick"], []])


def test_render_tree_of_a_three_layer_tree_is_exact() -> None:
    root = three_layer("Wheel assembly", PAPER)
    assert parse(render_tree(root)) == PAPER


def test_render_tree_of_an_expanded_tree_lists_actions_without_conditions() -> None:
    root = sequence("Desk", [
        sequence("Phase 1", [
            fallback("guard", [condition("if reaches desired location"),
                               action("Move robot arm to desired location")]),
            sequence("Expanded", [action("Pick the screw"), action("Place the screw")]),
        ]),
        action("Drop the tool"),
    ])
    assert parse(render_tree(root)) == [
        ["Move robot arm to desired location", "Pick the screw", "Place the screw"],
        ["Drop the tool"],
    ]


# --- properties -------------------------------------------------------------------------------

_WORD = st.text(
    alphabet=st.sampled_from("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"
                             "éüßçñ-',()/.!?:\"&<>"),
    min_size=1,
    max_size=9,
)
STEP = st.lists(_WORD, min_size=1, max_size=7).map(" ".join).filter(
    lambda t: _valid_step(t)
)
PHASES = st.lists(st.lists(STEP, min_size=1, max_size=6), min_size=1, max_size=6)


def _valid_step(text: str) -> bool:
    try:
        check_step_text(text)
    except ValidationError:
        return False
    return True


@settings(max_examples=300, deadline=None)
@given(PHASES)
def test_render_then_parse_is_the_identity(phases: list[list[str]]) -> None:
    assert parse(render(phases)) == phases
    assert parse(render_tree(three_layer("Task", phases))) == phases


@settings(max_examples=200, deadline=None)
@given(PHASES, st.randoms(use_true_random=False))
def test_harmless_noise_does_not_change_the_result(
    phases: list[list[str]], rnd: random.Random
) -> None:
    lines = render(phases).splitlines()
    noisy: list[str] = []
    for line in lines:
        if rnd.random() < 0.3:
            noisy.append(" " * rnd.randint(0, 3))
        pad_left, pad_right = " " * rnd.randint(0, 2), " " * rnd.randint(0, 2)
        # Swap or drop a terminator, unless the step text itself ends in '.' (then the text's
        # own period would read as the terminator: that is not harmless).
        if line.startswith("Step") and not line[:-1].endswith(".") and rnd.random() < 0.3:
            line = line[:-1] + rnd.choice([".", ";", ""])
        noisy.append(pad_left + line + pad_right)
    text = rnd.choice(["\n", "\r\n"]).join(noisy)
    assert parse(text) == phases
