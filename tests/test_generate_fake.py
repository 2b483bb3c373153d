"""decode_phases / generate_fragment with a scripted decoder: prompt, grammar, read-back, records."""

from __future__ import annotations

import json

import pytest
from paper_trees import WHEEL

from localbt.errors import DecodeError
from localbt.generation.answer import read_answer
from localbt.generation.fragment import decode_phases, generate_fragment
from localbt.generation.grammar import GrammarSpec, build_gbnf, max_tokens
from localbt.generation.prompts import CHAT_INSTRUCTION
from localbt.generation.request import spec_for
from localbt.generation.settings import GenerationSettings
from localbt.llm import FakeDecoder
from localbt.llm.base import grammar_sha256
from localbt.taskspec import parse_task
from localbt.tree import phases_of, validate

ANSWER = (
    "Phase 1.\nStep 1. Place the case on the table;\nStep 2. Open the case.\n"
    "Phase 2.\nStep 1. Insert the motherboard;\nStep 2. Fasten screws.\n"
)


def test_decode_phases_reads_answer_and_records_call() -> None:
    fake = FakeDecoder([ANSWER])
    spec = GrammarSpec(phases=(2, 4), steps=(1, 4))
    phases = decode_phases(fake, WHEEL, "Desktop assembly", spec)
    assert phases == [["Place the case on the table", "Open the case"], ["Insert the motherboard", "Fasten screws"]]
    (call,) = fake.calls
    assert call.purpose == "phase-step"
    assert call.prompt.endswith("Target Task: Desktop assembly\nProcedures:\n")
    assert call.grammar_sha256 == grammar_sha256(build_gbnf(spec))
    assert call.max_tokens == max_tokens(spec)
    assert call.sampling["frequency_penalty"] == 0.2
    data = call.to_json()
    json.dumps(data)
    for key in ("purpose", "prompt", "output", "prompt_tokens", "completion_tokens", "seconds", "grammar_sha256", "model"):
        assert key in data


def test_generate_fragment_builds_valid_three_layer_tree_with_source() -> None:
    fake = FakeDecoder([ANSWER])
    tree = generate_fragment(parse_task("Desktop assembly"), WHEEL, fake, score=0.5)
    validate(tree.root)
    assert tree.task == "Desktop assembly" and tree.root.name == "Desktop assembly"
    assert tree.source is not None and (tree.source.id, tree.source.task, tree.source.score) == ("wheel-assembly", "Wheel assembly", 0.5)
    assert len(phases_of(tree.root)) == 2
    assert "generation" not in tree.extra


def test_phases_option_rides_in_target_and_grammar() -> None:
    fake = FakeDecoder([ANSWER])
    generate_fragment(parse_task("Desktop assembly"), WHEEL, fake, phases=2)
    (call,) = fake.calls
    assert "Target Task: Desktop assembly in 2 phases\n" in call.prompt
    assert call.grammar is not None and "root ::= phase1 phase2\n" in call.grammar


def test_spec_from_source_shape_and_exact_counts() -> None:
    plain = spec_for(parse_task("Desktop assembly"), WHEEL)
    # As many phases as the source (3), each as long as its mean phase (8 / 3 -> 3 steps).
    assert plain.phases == (3, 3) and plain.steps == (3, 3) and plain.verbs is None
    ranged = spec_for(parse_task("Desktop assembly"), WHEEL, GenerationSettings(balanced=False))
    assert ranged.phases == (3, 3) and ranged.steps == (1, 4)
    five = spec_for(parse_task("Make coffee with coffee machine in 5 phases"), WHEEL)
    assert five.phases == (5, 5) and five.steps == (2, 2)
    one = spec_for(parse_task("Install CPU in 1 phase, only use the following verb: pick, place"), WHEEL)
    assert one.phases == (1, 1) and one.steps[0] >= 2 and one.steps[1] >= 8
    assert one.verbs == ("pick", "place")
    fixed = spec_for(parse_task("Desktop assembly"), WHEEL, GenerationSettings(phases=(1, 2), steps=(3, 3)))
    assert fixed.phases == (1, 2) and fixed.steps == (3, 3)


def test_source_shape_keeps_each_phase_as_long_as_the_sources() -> None:
    """``source_shape``: the grammar asks phase i for exactly the source's phase i length; an
    asked-for phase count or step range still wins, and the plain spec carries no shape."""
    lengths = tuple(len(p) for p in phases_of(WHEEL.root))
    assert len(set(lengths)) > 1  # the fixture's phases differ, or the test shows nothing
    shaped = spec_for(parse_task("Desktop assembly"), WHEEL, GenerationSettings(source_shape=True))
    assert shaped.shape == lengths and shaped.phases == (len(lengths), len(lengths))
    assert spec_for(parse_task("Desktop assembly"), WHEEL).shape == ()
    asked = spec_for(parse_task("Desktop assembly in 2 phases"), WHEEL, GenerationSettings(source_shape=True))
    assert asked.shape == () and asked.phases == (2, 2)
    fixed = GenerationSettings(source_shape=True, steps=(3, 3))
    assert spec_for(parse_task("Desktop assembly"), WHEEL, fixed).shape == ()


def test_truncated_answer_keeps_complete_prefix_and_says_so() -> None:
    fake = FakeDecoder(["Phase 1.\nStep 1. Pick the cup;\nStep 2. Place the cup.\nPhase 2.\nStep 1. Wipe the"])
    tree = generate_fragment(parse_task("Table setting"), WHEEL, fake)
    assert phases_of(tree.root) == [["Pick the cup", "Place the cup"]]
    assert tree.extra["generation"]["truncated"] is True


def test_budget_cut_is_reported() -> None:
    from localbt.generation.fragment import decode_answer

    spec = GrammarSpec(phases=(1, 1), steps=(1, 1), max_step_words=1)
    long = "Phase 1.\n" + "".join(f"Step {i}. Pick;\n" for i in range(1, 40))
    answer = decode_answer(FakeDecoder([long]), WHEEL, "Table setting", spec)
    assert answer.truncated and answer.completion.finish_reason == "length"
    assert answer.notes and answer.phases and all(s == "Pick" for s in answer.phases[0])


def test_text_outside_the_form_is_named() -> None:
    fake = FakeDecoder(["Phase 1.\nStep 1. Pick the cup.\n" + "x " * 100])
    with pytest.raises(DecodeError, match="not a Phase-Step line"):
        generate_fragment(parse_task("Table setting"), WHEEL, fake)


def test_steps_without_phase_header_are_one_phase() -> None:
    assert read_answer("Step 1. Pick the CPU;\nStep 2. Place the CPU.\n") == ([["Pick the CPU", "Place the CPU"]], True)


def test_crlf_and_blank_lines() -> None:
    phases, complete = read_answer("Phase 1.\r\n\r\nStep 1. Pick the cup.\r\n")
    assert phases == [["Pick the cup"]] and complete


@pytest.mark.parametrize("answer", ["", "\n\n", "Phase 1.\n", "Phase 1.\nStep 1. Pick the"])
def test_nothing_usable_raises_decode_error(answer: str) -> None:
    with pytest.raises(DecodeError, match="no complete step"):
        decode_phases(FakeDecoder([answer]), WHEEL, "Table setting", GrammarSpec((1, 2), (1, 3)))


def test_garbage_line_named() -> None:
    with pytest.raises(DecodeError, match=r":2: not a Phase-Step line"):
        read_answer("Phase 1.\nSure! Here is the task")


def test_chat_models_get_the_instruction() -> None:
    fake = FakeDecoder([ANSWER], prompt_style="chat")
    generate_fragment(parse_task("Desktop assembly"), WHEEL, fake)
    assert fake.calls[0].prompt.startswith(CHAT_INSTRUCTION)
    off = FakeDecoder([ANSWER], prompt_style="chat")
    generate_fragment(parse_task("Desktop assembly"), WHEEL, off, settings=GenerationSettings(chat_instruction=False))
    assert off.calls[0].prompt.startswith("Source Task:")


def test_settings_reach_the_decoder() -> None:
    fake = FakeDecoder([ANSWER])
    generate_fragment(parse_task("Desktop assembly"), WHEEL, fake, settings=GenerationSettings(frequency_penalty=0.7, repeat_penalty=1.1))
    assert fake.calls[0].sampling == {"frequency_penalty": 0.7, "presence_penalty": 0.0, "repeat_penalty": 1.1}


def test_fake_decoder_callable_and_exhaustion() -> None:
    fake = FakeDecoder(lambda prompt: "Phase 1.\nStep 1. Echo " + str(len(prompt)) + ".\n")
    assert fake.complete("abc", max_tokens=50).text == "Phase 1.\nStep 1. Echo 3.\n"
    empty = FakeDecoder([])
    with pytest.raises(DecodeError, match="no scripted answer"):
        empty.complete("abc", max_tokens=5)
    empty.enqueue("hello")
    assert empty.complete("abc", max_tokens=5).text == "hello"
    assert len(empty.calls) == 1


def test_bans_come_from_the_source_when_asked() -> None:
    task = parse_task("Car door assembly")
    off = spec_for(task, WHEEL)
    assert off.banned_steps == () and off.banned_words == ()
    on = spec_for(task, WHEEL, GenerationSettings(ban_source_steps=True, ban_source_words=True))
    assert on.banned_steps[:2] == ("Put car at a conveyor", "Lift the car") and len(on.banned_steps) == 8
    # "car" is the target's own word, so it stays allowed; structure words are never banned.
    assert on.banned_words == ("conveyor", "wheel", "hub", "screws")
    fake = FakeDecoder([ANSWER])
    generate_fragment(task, WHEEL, fake, settings=GenerationSettings(ban_source_steps=True))
    assert '"Put" ban' in (fake.calls[0].grammar or "")


def test_repeated_steps_dropped_but_phase_count_kept() -> None:
    looping = (
        "Phase 1.\nStep 1. Put tea in a kettle;\nStep 2. Add tea to the kettle;\n"
        "Step 3. Add tea to  the Kettle;\nStep 4. Boil water.\n"
        "Phase 2.\nStep 1. Boil water;\nStep 2. Add tea to the kettle.\n"
    )
    tree = generate_fragment(parse_task("Make tea in 2 phases"), WHEEL, FakeDecoder([looping]))
    assert phases_of(tree.root) == [["Put tea in a kettle", "Add tea to the kettle", "Boil water"], ["Boil water"]]
    assert tree.extra["generation"]["dropped_repeats"] == 2
    kept = generate_fragment(parse_task("Make tea in 2 phases"), WHEEL, FakeDecoder([looping]),
                             settings=GenerationSettings(drop_repeated_steps=False))
    assert sum(len(p) for p in phases_of(kept.root)) == 6 and "generation" not in kept.extra
