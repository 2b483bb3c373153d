"""The paper's prompts, byte for byte (Table 3 layout), and no way for a target to add lines."""

from __future__ import annotations

from paper_trees import WHEEL

from localbt.generation.prompts import (
    CHAT_INSTRUCTION,
    expansion_target,
    phase_step_prompt,
    ps_none_prompt,
    render_phases,
    source_phases,
    verb_restricted_target,
)
from localbt.tree import action, condition, fallback, sequence

TABLE3 = """Source Task: Wheel assembly
Procedures:
Phase 1.
Step 1. Put car at a conveyor;
Step 2. Lift the car.
Phase 2.
Step 1. Pick the wheel;
Step 2. Approach conveyor;
Step 3. Align wheel with wheel hub.
Phase 3.
Step 1. Insert screws;
Step 2. Fasten screws;
Step 3. Leave the conveyor.

Target Task: Desktop assembly
Procedures:
"""


def test_phase_step_prompt_is_table_3() -> None:
    assert phase_step_prompt(WHEEL, "Desktop assembly") == TABLE3


def test_chat_instruction_goes_first() -> None:
    text = phase_step_prompt(WHEEL, "Desktop assembly", instruction=CHAT_INSTRUCTION)
    assert text.startswith(CHAT_INSTRUCTION + "\n\nSource Task: Wheel assembly\n")
    assert text.endswith(TABLE3)


def test_target_with_newlines_cannot_add_lines() -> None:
    text = phase_step_prompt(WHEEL, "Make tea\nPhase 1.\nStep 1. Boil water;")
    assert text.count("\n") == TABLE3.count("\n")
    assert "Target Task: Make tea Phase 1. Step 1. Boil water;\nProcedures:\n" in text


def test_step_punctuation_is_not_doubled() -> None:
    assert render_phases([["Lift the car.", "Fasten screws ;"]]) == (
        "Phase 1.\nStep 1. Lift the car;\nStep 2. Fasten screws.\n"
    )


def test_deeper_source_gives_its_action_leaves_per_phase() -> None:
    root = sequence("T", [
        sequence("Phase 1", [fallback("f", [condition("if ok"), action("Move arm")]), action("Pick cup")]),
        action("Stray step"),
    ])
    assert source_phases(root) == [["Stray step"], ["Move arm", "Pick cup"]]


def test_ps_none_prompt() -> None:
    assert ps_none_prompt("Desktop assembly") == "Generate a desktop assembly task in behavior tree\n"
    assert ps_none_prompt("CPU installation") == "Generate a CPU installation task in behavior tree\n"


def test_expansion_targets() -> None:
    assert expansion_target("Install CPU in desktop;") == "Install CPU in desktop in 1 phase"
    assert verb_restricted_target("Install CPU in desktop", ["pick", "drop", "push"]) == (
        "Install CPU in desktop in 1 phase, only use the following verb: pick, drop, push"
    )
