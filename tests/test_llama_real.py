"""The real packaged models through llama.cpp: every grammar shape compiles against the real
vocabulary and decodes into a readable answer, greedily and deterministically.

``LlamaGrammar.from_string`` parses nothing, so each grammar is compiled by llama.cpp itself
(``check_grammar``) and then used in a real decode. Decodes use small bounds to stay fast.
"""

from __future__ import annotations

import itertools
import re

import pytest
from paper_trees import WHEEL

from localbt.generation.answer import read_answer
from localbt.generation.fragment import decode_answer, generate_fragment
from localbt.generation.grammar import GrammarSpec, build_gbnf
from localbt.generation.request import spec_for
from localbt.generation.settings import GenerationSettings
from localbt.taskspec import parse_task
from localbt.tree import phases_of, validate

pytestmark = pytest.mark.model


PHASES = [(1, 1), (3, 3), (1, 2), (2, 4)]
STEPS = [(1, 1), (2, 2), (1, 3), (2, 5)]
VERBS = [None, ("pick", "drop", "push", "pull", "rotate", "move", "place"), ("pick up", "place")]
WORDS = [1, 12]
WHEEL_STEPS = tuple(x for phase in phases_of(WHEEL.root) for x in phase)
BANS = [{}, {"banned_steps": WHEEL_STEPS, "banned_words": ("conveyor", "wheel", "hub", "car", "screws")}]

#: Expansion grammars: the sub-steps speak only of the parent step's own noun phrases.
PHRASES = [("CPU fan",), ("CPU fan", "motherboard", "screwdriver")]

ALL_SPECS = [
    GrammarSpec(phases=p, steps=s, verbs=v, max_step_words=w, **b)  # type: ignore[arg-type]
    for p, s, v, w, b in itertools.product(PHASES, STEPS, VERBS, WORDS, BANS)
] + [
    GrammarSpec(phases=(1, 1), steps=s, verbs=v, phrases=ph)
    for s, v, ph in itertools.product(STEPS, VERBS, PHRASES)
] + [
    GrammarSpec(phases=(1, 1), steps=s, verbs=VERBS[1], phrases=ph, paired_verbs=("move", "place"))
    for s, ph in itertools.product(STEPS, PHRASES)
]

#: One small spec per shape class, each decoded for real: exact/range phases, steps fixed or a
#: range starting at 1 or above, free verb / whitelist / phrasal whitelist, one word / many.
DECODED = [
    GrammarSpec(phases=(1, 1), steps=(2, 2), max_step_words=5),
    GrammarSpec(phases=(1, 2), steps=(1, 2), max_step_words=4),
    GrammarSpec(phases=(2, 2), steps=(1, 1), max_step_words=4),
    GrammarSpec(phases=(1, 1), steps=(2, 3), verbs=VERBS[1], max_step_words=5),
    GrammarSpec(phases=(1, 1), steps=(1, 2), verbs=VERBS[2], max_step_words=5),
    GrammarSpec(phases=(1, 1), steps=(1, 2), max_step_words=1),
    GrammarSpec(phases=(1, 2), steps=(1, 2), max_step_words=5, **BANS[1]),  # type: ignore[arg-type]
    GrammarSpec(phases=(1, 1), steps=(2, 3), verbs=VERBS[1], max_step_words=5, **BANS[1]),  # type: ignore[arg-type]
    GrammarSpec(phases=(1, 1), steps=(2, 4), verbs=VERBS[1], phrases=PHRASES[1],
                paired_verbs=("move",)),
    GrammarSpec(phases=(1, 1), steps=(2, 3), phrases=PHRASES[1]),
    GrammarSpec(phases=(2, 2), steps=(1, 2), max_step_words=4, shape=(2, 1)),
]


def test_every_grammar_shape_compiles(packaged_decoder) -> None:  # type: ignore[no-untyped-def]
    for spec in ALL_SPECS:
        packaged_decoder.check_grammar(build_gbnf(spec))
    # ... and every grammar the program derives from the shipped KB's source shapes.
    from localbt.kb.store import load_kb

    kb = load_kb()
    settings = [
        GenerationSettings(),
        GenerationSettings(ban_source_steps=True, ban_source_words=True),
        GenerationSettings(source_shape=True),
    ]
    tasks = [parse_task(t) for t in (
        "Desktop assembly", "Make coffee with coffee machine in 5 phases",
        "Install CPU in desktop in 1 phase, only use the following verb: pick, drop, push, pull, rotate, move, place",
    )]
    seen = set()
    for source in kb.entries.values():
        for task, st in itertools.product(tasks, settings):
            g = build_gbnf(spec_for(task, source, st))
            if g not in seen:
                seen.add(g)
                packaged_decoder.check_grammar(g)


def test_a_broken_grammar_is_refused(packaged_decoder) -> None:  # type: ignore[no-untyped-def]
    from localbt.errors import DecodeError

    with pytest.raises(DecodeError, match="rejected the GBNF"):
        packaged_decoder.check_grammar('root ::= "a" undefined_rule\n')


def _check_answer(text: str, spec: GrammarSpec) -> None:
    phases, complete = read_answer(text)
    assert complete, text
    assert spec.phases[0] <= len(phases) <= spec.phases[1], text
    if spec.shape:
        assert tuple(len(steps) for steps in phases) == spec.shape, text
    for steps in phases:
        assert spec.steps[0] <= len(steps) <= spec.steps[1], text
        for step in steps:
            words = step.split(" ")
            assert len(words) <= spec.max_step_words and step[0].isupper(), text
            if spec.verbs:
                assert any(step == v.capitalize() or step.startswith(v.capitalize() + " ") for v in spec.verbs), text
            if spec.phrases:
                np = "|".join(re.escape(p) for p in spec.phrases)
                assert re.fullmatch(rf"[A-Z][a-z]*(?: up)? the (?:{np})(?: [a-z ]+ the (?:{np}))?", step), text
    banned = {" ".join(b.split()) for b in spec.banned_steps}
    assert not banned & {s for p in phases for s in p}, text
    for w in spec.banned_words:
        assert not re.search(rf"(?<=\s){w}\b", text, re.I), text
    # The numbering came from the grammar.
    assert re.findall(r"^Phase (\d+)\.$", text, re.M) == [str(i) for i in range(1, len(phases) + 1)]


@pytest.mark.parametrize("spec", DECODED, ids=lambda s: f"p{s.phases}-s{s.steps}-v{bool(s.verbs)}-w{s.max_step_words}-b{bool(s.banned_steps)}-x{len(s.shape)}")
def test_each_shape_decodes_for_real(packaged_decoder, spec: GrammarSpec) -> None:  # type: ignore[no-untyped-def]
    answer = decode_answer(packaged_decoder, WHEEL, "Table setting", spec, purpose="test")
    assert not answer.truncated
    _check_answer(answer.completion.text, spec)
    call = packaged_decoder.calls[-1]
    assert call.prompt_tokens > 50 and call.completion_tokens > 0 and call.seconds > 0


def test_full_generation_valid_and_deterministic(packaged_decoder) -> None:  # type: ignore[no-untyped-def]
    settings = GenerationSettings(max_step_words=8)
    a = generate_fragment(parse_task("Desktop assembly"), WHEEL, packaged_decoder, settings=settings)
    b = generate_fragment(parse_task("Desktop assembly"), WHEEL, packaged_decoder, settings=settings)
    validate(a.root)
    assert 2 <= len(phases_of(a.root)) <= 4
    assert a == b
    assert packaged_decoder.calls[-1].output == packaged_decoder.calls[-2].output
    if packaged_decoder.prompt_style == "chat":
        assert packaged_decoder.calls[-1].prompt.startswith("<|im_start|>")
    else:
        assert packaged_decoder.calls[-1].prompt.startswith("Source Task: Wheel assembly\n")
