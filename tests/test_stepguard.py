"""The decode-time step guard: which finished lines it refuses, and where steps begin."""

from __future__ import annotations

from dataclasses import replace

from localbt.generation.request import step_guard
from localbt.generation.settings import GenerationSettings
from localbt.generation.stepguard import StepGuard
from tests.paper_trees import WHEEL


def test_checkpoints_are_where_a_step_text_begins() -> None:
    g = StepGuard()
    assert g.checkpoint("Phase 1.\nStep 1.")
    assert g.checkpoint("Phase 1.\nStep 1. ")
    assert g.checkpoint("Phase 1.\nStep 1. Pick the cup;\nStep 12.")
    assert not g.checkpoint("Phase 1.\nStep 1. Pick")
    assert not g.checkpoint("Phase 1.")
    assert not g.checkpoint("Phase 1.\nStep 1. Pick the cup;\n")


def test_a_repeated_step_is_refused_with_its_reason() -> None:
    g = StepGuard()
    text = "Phase 1.\nStep 1. Insert the screws;\nPhase 2.\nStep 1. Insert screws;\n"
    assert g.refuse(text)
    assert g.refused == ["Insert screws (repeats an earlier step)"]
    assert not g.refuse("Phase 1.\nStep 1. Insert the screws;\nStep 2. Tighten the screws.\n")


def test_phase_lines_and_first_steps_are_never_refused() -> None:
    g = StepGuard(source_steps=["Lift the car"])
    assert not g.refuse("Phase 1.\n")
    assert not g.refuse("Phase 1.\nStep 1. Pick the RAM;\n")
    assert g.refuse("Phase 1.\nStep 1. Lift the car;\n")  # a source copy
    assert g.refused == ["Lift the car (copies a source step)"]


def test_repeats_can_be_allowed_and_off_target_steps_refused() -> None:
    g = StepGuard(check_repeats=False, off_target=lambda step: "wheel" in step)
    assert not g.refuse("Phase 1.\nStep 1. Pick the RAM;\nStep 2. Pick the RAM;\n")
    assert g.refuse("Phase 1.\nStep 1. Pick the wheel;\n")
    assert "closer to the source task" in g.refused[0]


def test_settings_decide_the_guard() -> None:
    off = GenerationSettings(refuse_repeats=False, refuse_source_copies=False,
                             refuse_off_target=False, refuse_source_subject=False,
                             refuse_task_restatement=False)
    assert step_guard(WHEEL, "Desktop assembly", off) is None
    # By default a close source's steps are welcome; its own subject ("wheel") is not.
    g = step_guard(WHEEL, "Desktop assembly", GenerationSettings())
    assert g is not None and not g.source_steps and g.off_target is None
    assert g.foreign_words == {"wheel"}
    assert g.reason("Pick the wheel", []) == "names the source task's subject"
    assert g.reason("Pick the desktop case", []) is None
    assert step_guard(WHEEL, "Bicycle wheel assembly", GenerationSettings()).foreign_words == set()  # type: ignore[union-attr]
    copies = step_guard(WHEEL, "Desktop assembly", GenerationSettings(refuse_source_copies=True))
    assert copies is not None and "Align wheel with wheel hub" in copies.source_steps
    # Copying is right when the source's task is the target itself.
    same = step_guard(WHEEL, "Wheel assembly in 3 phases", GenerationSettings())
    assert same is not None and not same.source_steps


def test_the_off_target_judge_uses_the_encoder(encoder) -> None:  # type: ignore[no-untyped-def]
    from localbt.generation.stepguard import affinity_judge

    calls: list[int] = []

    def get() -> object:
        calls.append(1)
        return encoder

    judge = affinity_judge("Desktop assembly", "Wheel assembly", get)
    assert not calls  # nothing loaded before the first judgement
    assert judge("Align the wheel with the wheel hub")
    assert not judge("Insert the RAM into the motherboard slot")
    assert calls == [1]


def test_the_very_task_gets_no_copy_or_off_target_refusal() -> None:
    on = GenerationSettings(refuse_off_target=True, refuse_source_copies=True)
    g = step_guard(WHEEL, "Wheel assembly", on)
    assert g is not None and g.off_target is None and g.check_repeats and not g.foreign_words
    assert step_guard(WHEEL, "Desktop assembly", on).off_target is not None  # type: ignore[union-attr]


def test_a_step_that_restates_the_target_or_the_source_task_is_refused() -> None:
    g = step_guard(WHEEL, "Empty the trash bins in 4 phases", GenerationSettings())
    assert g is not None and set(g.task_lines) == {
        "Empty the trash bins in 4 phases", "Empty the trash bins", "Wheel assembly"}
    text = "Phase 1.\nStep 1. Empty the trash bin;\n"
    assert g.refuse(text) and g.refused == ["Empty the trash bin (restates the task)"]
    assert g.reason("Wheel assembly", []) == "restates the task"
    # A step that does part of the task stays, even when it names the task's object.
    assert g.reason("Lift the full bag out of the trash bin", []) is None
    assert g.reason("Carry the trash bins to the curb", []) is None
    # Another verb on the task's object is a part of it, however alike the words.
    unpack = step_guard(WHEEL, "Unpack the panels, roof, nesting box and ramp", GenerationSettings())
    assert unpack is not None
    assert unpack.reason("Pick up the panels, roof, nesting box and ramp", []) is None
    assert unpack.reason("Unpack the panels, the roof, the nesting box and the ramp", []) == "restates the task"
    # The task's own procedure: its line is the target's, once.
    own = step_guard(WHEEL, "Wheel assembly", GenerationSettings())
    assert own is not None and own.task_lines == ("Wheel assembly",)
    # An imported source whose task line is a long summary is compared as it is, never parsed
    # into an error.
    summary = replace(WHEEL, task="Patrol the warehouse aisles and report " + "obstacles " * 40)
    long = step_guard(summary, "Patrol the warehouse", GenerationSettings())
    assert long is not None and summary.task.strip() in long.task_lines
    off = step_guard(WHEEL, "Desktop assembly", GenerationSettings(refuse_task_restatement=False))
    assert off is not None and off.task_lines == ()


def test_paraphrased_repeats_are_refused() -> None:
    g = step_guard(WHEEL, "Birdhouse assembly", GenerationSettings())
    assert g is not None
    assert g.reason("Screw the legs to the birdhouse", ["Attach the legs to the birdhouse"])
    assert g.reason("Place the roof on the birdhouse", ["Pick the roof"]) is None


def test_finished_words_stop_where_a_later_character_could_still_change_a_word() -> None:
    from localbt.text import finished_words

    assert finished_words("Attach the legs to the b") == "Attach the legs to the"
    assert finished_words("Attach the legs ") == "Attach the legs"
    assert finished_words("Attach") == ""
    assert finished_words("") == ""


def test_a_line_is_sent_back_early_only_when_its_end_cannot_save_it() -> None:
    g = step_guard(WHEEL, "Birdhouse assembly", GenerationSettings())
    assert g is not None
    done = "Phase 1.\nStep 1. Attach the legs;\nStep 2. "
    # The verb and object of an earlier step without a place, the object closed by "to".
    assert g.refuse_early(done + "Attach the legs to the ")
    assert g.refused == ["Attach the legs to the ... (repeats an earlier step)"]
    # ... and every full line with that beginning is refused by ``refuse`` too.
    assert g.refuse(done + "Attach the legs to the roof;\n")
    # Not yet certain: the object may go on ("legs" -> "legs of the stand" is the same object,
    # but "leg rest" is not), and an earlier step with a place may differ in its place.
    assert not g.refuse_early(done + "Attach the legs ")
    assert not g.refuse_early(done + "Attach the leg")
    placed = "Phase 1.\nStep 1. Attach the legs to the base;\nStep 2. "
    assert not g.refuse_early(placed + "Attach the legs to the ")
    # A word of the source's subject is certain as soon as it is finished.
    assert not g.refuse_early(done + "Pick the wheel")
    assert g.refuse_early(done + "Pick the wheel ")
    assert g.refused[-1] == "Pick the wheel ... (names the source task's subject)"
    # Phase lines and the lines before a step's text are never refused.
    assert not g.refuse_early("Phase 1.\nStep 1. Attach the legs;\nPhase 2")


def test_refusals_are_bounded_per_answer() -> None:
    g = StepGuard(answer_retries=2)
    text = "Phase 1.\nStep 1. Insert the screws;\nStep 2. Insert screws;\n"
    assert g.refuse(text) and g.refuse(text)
    assert not g.refuse(text) and not g.refuse_early(text + "Step 3. Insert the screws into ")
    assert len(g.refused) == 2


def test_settings_from_key_value_pairs() -> None:
    import pytest

    from localbt.errors import UsageError
    from localbt.generation.settings import settings_from_pairs

    assert settings_from_pairs([]) is None
    s = settings_from_pairs(["guard_retries=2", "guard-answer-retries=none", "steps=3,3"])
    assert s is not None and s.guard_retries == 2 and s.guard_answer_retries is None
    assert s.steps == (3, 3)
    assert settings_from_pairs(["guard_answer_retries=8"]).guard_answer_retries == 8  # type: ignore[union-attr]
    with pytest.raises(UsageError, match="unknown setting"):
        settings_from_pairs(["no_such=1"])
