"""Expansion of non-primitive steps with a scripted decoder (the primitive test uses the real
encoder): recursion, depth limit, cycles, answers that repeat the step or are unusable, the
verb-restricted strategy, reuse of answers, and conditions inside expansions."""

from __future__ import annotations

import itertools
from dataclasses import replace

import pytest
from test_grammar import admits

from localbt.config import DEFAULT_VERBS
from localbt.construction.capabilities import RobotProfile
from localbt.construction.construct import construct as construct_with_palette
from localbt.construction.expansion import (
    EXPANDED,
    KEPT,
    NO_PHRASE,
    PRIMITIVE,
    VERBS,
    normalize,
    own_phrases,
)
from localbt.construction.palette import default_palette
from localbt.errors import UsageError
from localbt.llm.fake import FakeDecoder
from localbt.tree import ACTION, SEQUENCE, TaskTree, three_layer, validate, walk

#: The default palette without its decompositions: every non-primitive step goes to the decoder.
LLM_ONLY = replace(default_palette(), decompositions={})


def construct(*args, **kw):  # type: ignore[no-untyped-def]
    """Construction by the LLM strategies alone (tests/test_skills.py covers decomposition)."""
    return construct_with_palette(*args, palette=LLM_ONLY, **kw)

pytestmark = pytest.mark.encoder

SOURCE = TaskTree(
    "Wheel assembly",
    three_layer(
        "Wheel assembly",
        [
            ["Put car at a conveyor", "Lift the car"],
            ["Pick the wheel", "Approach conveyor", "Align wheel with wheel hub"],
            ["Insert screws", "Fasten screws", "Leave the conveyor"],
        ],
    ),
    id="wheel-assembly",
)


def answer(*steps: str) -> str:
    lines = ["Phase 1."]
    for i, s in enumerate(steps, 1):
        lines.append(f"Step {i}. {s}{'.' if i == len(steps) else ';'}")
    return "\n".join(lines) + "\n"


def fragment(*phases: list[str]) -> TaskTree:
    return TaskTree("Desktop assembly", three_layer("Desktop assembly", list(phases)))


def by_target(table: dict[str, str]):  # type: ignore[no-untyped-def]
    """A fake decoder answering by the target line of the prompt."""

    def respond(prompt: str) -> str:
        target = prompt.rsplit("Target Task: ", 1)[1].split("\n", 1)[0]
        for key, text in table.items():
            if target.startswith(key):
                return text
        raise AssertionError(f"unexpected target {target!r}")

    return FakeDecoder(respond)


@pytest.fixture(autouse=True)
def _encoder(encoder):  # type: ignore[no-untyped-def]
    return encoder


def test_recursive_expansion_replaces_the_step_in_place() -> None:
    dec = by_target({"Install CPU": answer("Pick the CPU", "Place the CPU in the socket")})
    res = construct(fragment(["Pick the wheel", "Install CPU"]), source=SOURCE, decoder=dec)
    phase = res.tree.root.children[0]
    assert [c.type for c in phase.children] == [ACTION, SEQUENCE]
    sub = phase.children[1]
    assert sub.name == "Install CPU"
    assert [c.name for c in sub.children] == ["Pick the CPU", "Place the CPU in the socket"]
    validate(res.tree.root)
    assert len(dec.calls) == 1
    call = dec.calls[0]
    assert call.purpose == "expand"
    assert "Source Task: Wheel assembly" in call.prompt
    assert "Target Task: Install CPU in 1 phase\nProcedures:" in call.prompt
    assert call.grammar is not None and "Phase 1." in call.grammar and "Phase 2." not in call.grammar
    hows = {r.path: r.how for r in res.steps}
    assert hows == {
        "root/Phase 1/Step 1": PRIMITIVE,
        "root/Phase 1/Step 2": EXPANDED,
        "root/Phase 1/Step 2/Step 1": PRIMITIVE,
        "root/Phase 1/Step 2/Step 2": PRIMITIVE,
    }
    assert res.primitive_rate == 1.0 and res.depth_counts == {0: 1, 1: 2}
    assert res.tree.extra["construction"]["strategy"] == "recursive"


def test_depth_limit_stops_the_recursion() -> None:
    counter = itertools.count(1)

    def respond(prompt: str) -> str:
        n = next(counter)
        return answer(f"Assemble part {n}a", f"Calibrate part {n}b")

    dec = FakeDecoder(respond)
    res = construct(fragment(["Install CPU"]), source=SOURCE, decoder=dec, depth_limit=2)
    assert len(dec.calls) == 1 + 2  # depth 0, then its two sub-steps at depth 1
    leaves = res.final_leaves
    assert len(leaves) == 4 and all(r.depth == 2 for r in leaves)
    assert all(r.how == KEPT and r.note == "depth limit 2 reached" for r in leaves)
    assert res.primitive_rate == 0.0
    assert max(r.depth for r in res.steps) == 2

    dec0 = FakeDecoder(respond)
    res0 = construct(fragment(["Install CPU"]), source=SOURCE, decoder=dec0, depth_limit=0)
    assert dec0.calls == [] and res0.steps[0].note == "depth limit 0 reached"


def test_cycle_is_not_expanded_again() -> None:
    dec = by_target(
        {
            "Install CPU": answer("Assemble the CPU", "Place the CPU"),
            "Assemble the CPU": answer("Install the CPU", "Pick the CPU"),
        }
    )
    res = construct(fragment(["Install CPU"]), source=SOURCE, decoder=dec)
    assert len(dec.calls) == 2
    again = next(r for r in res.steps if r.step == "Install the CPU")
    assert again.how == KEPT and again.note is not None and again.note.startswith("cycle")
    assert again.depth == 2
    assert normalize("Install the CPU.") == normalize("install CPU")


def test_expansion_that_returns_the_step_itself_keeps_the_leaf() -> None:
    dec = by_target({"Install CPU": answer("Install CPU")})
    res = construct(fragment(["Pick the wheel", "Install CPU"]), source=SOURCE, decoder=dec)
    assert res.tree.root.children[0].children[1].type == ACTION
    rep = res.steps[1]
    assert rep.how == KEPT and rep.note == "expansion returned only the step itself"


def test_repeating_sub_steps_are_dropped() -> None:
    dec = by_target({"Install RAM": answer("Pick the RAM", "Install RAM")})
    res = construct(fragment(["Install RAM"]), source=SOURCE, decoder=dec)
    sub = res.tree.root.children[0].children[0]
    assert sub.type == SEQUENCE and [c.name for c in sub.children] == ["Pick the RAM"]
    assert "dropped 1" in (res.steps[0].note or "")


@pytest.mark.parametrize("text", [None, "", "Sure! Here is how to install a CPU."])
def test_unusable_expansion_keeps_the_leaf(text: str | None) -> None:
    dec = FakeDecoder([] if text is None else [text])
    res = construct(fragment(["Install CPU"]), source=SOURCE, decoder=dec)
    rep = res.steps[0]
    assert res.tree.root.children[0].children[0].type == ACTION
    assert rep.how == KEPT and (rep.note or "").startswith("unusable expansion")


def test_verb_restricted_strategy_is_one_level_and_whitelisted() -> None:
    dec = by_target(
        {
            "Install CPU": answer(
                "Pick the CPU", "Place the CPU in the socket", "Push the CPU to secure it"
            ),
            "Install RAM": answer("Pick the RAM", "Install the RAM module"),  # no whitelist here
        }
    )
    res = construct(
        fragment(["Install CPU", "Install RAM"]), source=SOURCE, decoder=dec, strategy="verbs"
    )
    assert len(dec.calls) == 2
    call = dec.calls[0]
    assert call.purpose == "expand-verbs"
    assert (
        "Target Task: Install CPU in 1 phase, only use the following verb: "
        "pick, drop, push, pull, rotate, move, place\n" in call.prompt
    )
    assert call.grammar is not None
    # The step names one thing (the CPU): Move, whose skill needs an object and a target, has
    # nothing to move it to, so the grammar leaves it out.
    assert 'verb ::= "Pick" | "Drop" | "Push" | "Pull" | "Rotate" | "Place"' in call.grammar
    cpu = next(r for r in res.steps if r.step == "Install CPU")
    assert cpu.how == VERBS and cpu.substeps == 3
    subs = [r for r in res.steps if r.depth == 1]
    assert [r.primitive for r in subs] == [True, True, True, True, False]
    bad = subs[-1]
    assert bad.how == KEPT and bad.note == "verb-restricted answer is not primitive"
    pushed = next(r for r in subs if r.step.startswith("Push"))
    assert pushed.condition == "if secured"


def test_strategy_none_only_grounds() -> None:
    dec = FakeDecoder([])
    res = construct(
        fragment(["Install CPU", "Tighten clamps for stability"]),
        source=SOURCE,
        decoder=dec,
        strategy="none",
    )
    assert dec.calls == []
    assert res.steps[0].how == KEPT and "strategy none" in (res.steps[0].note or "")
    assert res.tree.root.children[0].children[1].type == "Fallback"


def test_identical_steps_share_one_call() -> None:
    dec = by_target({"Install CPU": answer("Pick the CPU", "Place the CPU")})
    res = construct(fragment(["Install CPU"], ["Install CPU"]), source=SOURCE, decoder=dec)
    assert len(dec.calls) == 1
    assert res.tree.root.children[0].children == res.tree.root.children[1].children
    assert "reused" in (res.steps[-3].note or "")


def test_condition_above_an_expanded_step_and_inside_it() -> None:
    dec = by_target(
        {"Assemble the frame": answer("Pick the frame", "Push down the frame to secure it")}
    )
    res = construct(fragment(["Assemble the frame for stability"]), source=SOURCE, decoder=dec)
    node = res.tree.root.children[0].children[0]
    assert node.type == "Fallback" and node.children[0].name == "if stable"
    sub = node.children[1]
    assert sub.type == SEQUENCE and sub.name == "Assemble the frame for stability"
    assert sub.children[1].type == "Fallback" and sub.children[1].children[0].name == "if secured"
    assert "Target Task: Assemble the frame for stability in 1 phase" in dec.calls[0].prompt


def test_constructing_a_complete_tree_again_changes_nothing() -> None:
    dec = by_target({"Install CPU": answer("Pick the CPU", "Push down the CPU to secure it")})
    res = construct(fragment(["Install CPU", "Move robot arm to desired location"]), source=SOURCE,
                    decoder=dec)
    again = construct(res.tree, source=SOURCE, decoder=FakeDecoder([]), strategy="none")
    assert again.tree.root == res.tree.root
    assert sum(1 for _, n in walk(again.tree.root) if n.type == "Condition") == 2


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(UsageError, match="strategy"):
        construct(fragment(["Pick the cup"]), source=SOURCE, decoder=FakeDecoder([]), strategy="x")
    with pytest.raises(UsageError, match="depth limit"):
        construct(fragment(["Pick the cup"]), source=SOURCE, decoder=FakeDecoder([]), depth_limit=-1)


def test_sub_steps_restating_the_step_count_as_the_step_itself() -> None:
    dec = by_target(
        {
            "Install the desktop": answer(
                "Install the desktop in the first phase", "Install desktop in the second phase"
            )
        }
    )
    res = construct(fragment(["Install the desktop"]), source=SOURCE, decoder=dec)
    rep = res.steps[0]
    assert rep.how == KEPT and rep.note == "expansion returned only the step itself"


def test_the_grammar_lets_sub_steps_speak_only_of_the_steps_own_nouns() -> None:
    dec = FakeDecoder([answer("Pick the solder paste", "Place the solder paste on the pads")])
    res = construct(fragment(["Apply solder paste to the pads"]), source=SOURCE, decoder=dec,
                    strategy="verbs")
    assert res.steps[0].how == VERBS
    grammar = dec.calls[0].grammar
    assert grammar is not None
    ok = "Phase 1.\nStep 1. Pick the solder paste;\nStep 2. Place the solder paste on the pads.\n"
    assert admits(grammar, ok)
    # The source's steps and the task's other parts are out of reach.
    for step in ("Pick the wheel", "Place the solder paste on the wheel", "Move the RAM"):
        assert not admits(grammar, f"Phase 1.\nStep 1. {step};\nStep 2. Pick the pads.\n"), step
    assert own_phrases("Attach the CPU fan to the motherboard with a screwdriver") == (
        "CPU fan", "motherboard", "screwdriver")
    # "to test them" is what the step is for, not where anything goes.
    assert own_phrases("Run the wipers with washer fluid to test them") == ("wipers", "washer fluid")


@pytest.mark.parametrize("strategy", ["verbs", "recursive"])
def test_a_step_naming_nothing_is_not_expanded(strategy: str) -> None:
    dec = FakeDecoder([])
    res = construct(fragment(["Rest until it dries"]), source=SOURCE, decoder=dec,
                    strategy=strategy, profile=RobotProfile("strict", DEFAULT_VERBS, 0.9))
    rep = res.steps[0]
    assert rep.how == KEPT and rep.note == NO_PHRASE
    assert dec.calls == []
