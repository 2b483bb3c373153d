"""The fast decode loop gives the very bytes of llama-cpp-python's create_completion.

Both packaged models, real llama.cpp: Phase-Step grammars (fixed and ranged phase counts), a verb
whitelist grammar, free text, stop strings and non-default penalties. Each case decodes the same
tokens from an empty cache through both paths and compares tokens, text and finish reason. (The
decoder's reuse of a prompt's first batch across calls is tested in tests/test_llama_prefix.py.)
"""

from __future__ import annotations

from typing import Any

import pytest

from localbt.generation.grammar import GrammarSpec, build_gbnf
from localbt.generation.prompts import expansion_target, phase_step_prompt
from localbt.kb.store import load_kb

pytestmark = pytest.mark.model

PENALTIES = {"frequency_penalty": 0.2, "presence_penalty": 0.0, "repeat_penalty": 1.0}


def _straight(llama: Any, tokens: list[int], grammar: str | None, max_tokens: int,
              stop: list[str], penalties: dict[str, float]) -> tuple[int, str, str]:
    """The straightforward path: create_completion at temperature 0, from an empty cache."""
    from llama_cpp import LlamaGrammar

    llama.reset()
    compiled = LlamaGrammar.from_string(grammar, verbose=False) if grammar is not None else None
    result = llama.create_completion(
        prompt=tokens, max_tokens=max_tokens, temperature=0.0, top_p=1.0, min_p=0.0,
        typical_p=1.0, top_k=0, seed=0, stop=stop, grammar=compiled, **penalties,
    )
    choice = result["choices"][0]
    return int(result["usage"]["completion_tokens"]), choice["text"], choice["finish_reason"]


def _fast(llama: Any, tokens: list[int], grammar: str | None, max_tokens: int,
          stop: list[str], penalties: dict[str, float],
          stats: dict[str, int] | None = None) -> tuple[int, str, str]:
    from localbt.llm.fastdecode import greedy_decode

    llama.reset()
    out, text, finish = greedy_decode(llama, tokens, grammar, max_tokens, stop, stats=stats,
                                      **penalties)
    return len(out), text, finish


@pytest.fixture(scope="module")
def kb():  # type: ignore[no-untyped-def]
    return load_kb()


def _prompt_tokens(decoder: Any, prompt: str) -> list[int]:
    return list(decoder.tokenize(decoder.format_prompt(prompt)))


def _cases(kb: Any) -> list[tuple[str, str, str | None, int, list[str], dict[str, float]]]:
    wheel = kb.get("wheel-assembly")
    coffee = kb.get("coffee-making")
    ps_exact = build_gbnf(GrammarSpec.exact(2, (2, 3), max_step_words=6))
    ps_range = build_gbnf(GrammarSpec(phases=(1, 3), steps=(1, 3), max_step_words=8))
    verbs = build_gbnf(GrammarSpec.exact(
        1, (2, 4), verbs=("pick", "drop", "push", "pull", "rotate", "move", "place"),
        max_step_words=6))
    return [
        ("phase-step exact", phase_step_prompt(wheel, "Desktop assembly"), ps_exact, 64, [],
         PENALTIES),
        ("phase-step range", phase_step_prompt(coffee, "Make tea"), ps_range, 48, [],
         PENALTIES),
        ("verb whitelist", phase_step_prompt(wheel, expansion_target("Install CPU in desktop")),
         verbs, 48, [], PENALTIES),
        ("free text, stop", phase_step_prompt(wheel, "Desktop assembly"), None, 40,
         ["Phase 3."], PENALTIES),
        ("grammar, penalties", phase_step_prompt(coffee, "Desktop assembly"), ps_range, 40,
         [], {"frequency_penalty": 0.5, "presence_penalty": 0.3, "repeat_penalty": 1.3}),
    ]


def test_fast_path_matches_create_completion(packaged_decoder, kb) -> None:  # type: ignore[no-untyped-def]
    llama = packaged_decoder._llama
    rejected = 0
    for label, prompt, grammar, max_tokens, stop, penalties in _cases(kb):
        tokens = _prompt_tokens(packaged_decoder, prompt)
        want = _straight(llama, tokens, grammar, max_tokens, stop, penalties)
        stats: dict[str, int] = {}
        got = _fast(llama, tokens, grammar, max_tokens, stop, penalties, stats)
        assert got == want, f"{packaged_decoder.model_id}, {label}: {got!r} != {want!r}"
        assert want[0] > 0, f"{label}: nothing decoded"
        if grammar is not None:
            rejected += stats["rejected"]
    # The fallback (mask the whole vocabulary) ran: the comparison covered both branches.
    assert rejected > 0


def test_bad_grammar_is_a_decode_error(smollm) -> None:  # type: ignore[no-untyped-def]
    from localbt.errors import DecodeError
    from localbt.llm.fastdecode import greedy_decode

    tokens = _prompt_tokens(smollm, "Phase 1.")
    with pytest.raises(DecodeError, match="root ::= step"):
        greedy_decode(smollm._llama, tokens, 'root ::= step\n', 4, [], **PENALTIES)


class _Refuse:
    """A guard that refuses the finished step lines listed in ``steps`` (and records them)."""

    def __init__(self, steps: set[str] = frozenset(), retries: int = 3) -> None:  # type: ignore[assignment]
        from localbt.generation.stepguard import StepGuard

        self.steps, self.retries, self._cp = set(steps), retries, StepGuard()
        self.seen: list[str] = []

    def checkpoint(self, text: str) -> bool:
        return self._cp.checkpoint(text)

    def refuse(self, text: str) -> bool:
        line = text.rstrip("\n").rsplit("\n", 1)[-1]
        self.seen.append(line)
        return line.split(". ", 1)[-1].rstrip(";.") in self.steps

    def refuse_early(self, text: str) -> bool:
        return False


def _guarded(llama: Any, tokens: list[int], grammar: str, guard: Any) -> tuple[str, dict[str, int]]:
    from localbt.llm.fastdecode import greedy_decode

    llama.reset()
    stats: dict[str, int] = {}
    _, text, _ = greedy_decode(llama, tokens, grammar, 96, [], stats=stats, guard=guard,
                               **PENALTIES)
    return text, stats


def test_a_guard_that_refuses_nothing_changes_nothing(packaged_decoder, kb) -> None:  # type: ignore[no-untyped-def]
    llama = packaged_decoder._llama
    grammar = build_gbnf(GrammarSpec.exact(2, (2, 3), max_step_words=6))
    tokens = _prompt_tokens(packaged_decoder, phase_step_prompt(kb.get("wheel-assembly"), "Desktop assembly"))
    plain = _fast(llama, tokens, grammar, 96, [], PENALTIES)[1]
    guard = _Refuse()
    text, stats = _guarded(llama, tokens, grammar, guard)
    assert text == plain and stats["refused"] == 0
    # Asked once per finished line after the first step began ("Phase 1." comes before it).
    assert guard.seen == plain.rstrip("\n").split("\n")[1:]


def test_a_refused_step_is_decoded_again_from_its_start(packaged_decoder, kb) -> None:  # type: ignore[no-untyped-def]
    from localbt.generation.answer import read_answer

    llama = packaged_decoder._llama
    grammar = build_gbnf(GrammarSpec.exact(2, (2, 3), max_step_words=6))
    tokens = _prompt_tokens(packaged_decoder, phase_step_prompt(kb.get("wheel-assembly"), "Desktop assembly"))
    plain = _fast(llama, tokens, grammar, 96, [], PENALTIES)[1]
    first = read_answer(plain)[0][0][0]
    text, stats = _guarded(llama, tokens, grammar, _Refuse({first}))
    phases, complete = read_answer(text)
    assert complete and len(phases) == 2
    assert stats["refused"] >= 1
    assert first not in [s for p in phases for s in p] or stats["refused"] == 3
    assert phases[0][0] != first
    # Deterministic, and the decoder is left clean: a plain decode afterwards is unchanged.
    assert _guarded(llama, tokens, grammar, _Refuse({first}))[0] == text
    assert _fast(llama, tokens, grammar, 96, [], PENALTIES)[1] == plain


def test_refusals_are_bounded_per_step(packaged_decoder, kb) -> None:  # type: ignore[no-untyped-def]
    class Everything(_Refuse):
        def refuse(self, text: str) -> bool:
            super().refuse(text)
            return text.rstrip("\n").rsplit("\n", 1)[-1].startswith("Step")

    llama = packaged_decoder._llama
    grammar = build_gbnf(GrammarSpec.exact(1, (2, 2), max_step_words=6))
    tokens = _prompt_tokens(packaged_decoder, phase_step_prompt(kb.get("wheel-assembly"), "Desktop assembly"))
    text, stats = _guarded(llama, tokens, grammar, Everything(retries=2))
    assert text.count("Step ") == 2  # the answer still finishes
    assert stats["refused"] == 4  # two refusals at each of the two steps


def test_sending_a_line_back_early_changes_no_answer_and_saves_tokens(packaged_decoder, kb) -> None:  # type: ignore[no-untyped-def]
    """``refuse_early`` only fires when the finished line would be refused anyway: the answer is
    the same token for token, with fewer tokens decoded for the refused lines."""
    from localbt.generation.request import step_guard
    from localbt.generation.settings import GenerationSettings

    class Late:
        """The same guard, asked only about finished lines."""

        def __init__(self, guard: Any) -> None:
            self.guard, self.retries = guard, guard.retries
            self.checkpoint, self.refuse = guard.checkpoint, guard.refuse

        def refuse_early(self, text: str) -> bool:
            return False

    llama = packaged_decoder._llama
    source = kb.get("wheel-assembly")
    grammar = build_gbnf(GrammarSpec.exact(3, (3, 3), max_step_words=8))
    tokens = _prompt_tokens(packaged_decoder, phase_step_prompt(source, "Bicycle repair"))
    late = Late(step_guard(source, "Bicycle repair", GenerationSettings()))
    early = step_guard(source, "Bicycle repair", GenerationSettings())
    text_late, stats_late = _guarded(llama, tokens, grammar, late)
    text_early, stats_early = _guarded(llama, tokens, grammar, early)
    assert text_early == text_late
    assert stats_early["refused"] == stats_late["refused"] > 0
    assert any(" ... (" in r for r in early.refused)  # some line went back before its end
    assert stats_early["discarded"] < stats_late["discarded"]
