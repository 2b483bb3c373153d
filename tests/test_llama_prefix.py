"""The real decoder's prompt-prefix reuse and adapter switch change no answer.

A call keeps the KV cache of the prompt prefix it shares with the previous call; llama.cpp's CPU
logits do not depend on where the prompt was split, so every answer equals the one an empty
cache gives, in any call order. The shipped adapter switched off answers as the base model does,
and switched on again as a freshly loaded base-plus-adapter does.
"""

from __future__ import annotations

from typing import Any

import pytest

from localbt.generation.grammar import GrammarSpec, build_gbnf
from localbt.generation.prompts import phase_step_prompt
from localbt.kb.store import load_kb
from localbt.llm import presets
from localbt.llm.llama import LlamaDecoder

pytestmark = pytest.mark.model

GRAMMAR = build_gbnf(GrammarSpec.exact(2, (2, 3), max_step_words=8))


@pytest.fixture(scope="module")
def prompts() -> list[str]:
    kb = load_kb()
    wheel, coffee = kb.get("wheel-assembly"), kb.get("coffee-making")
    return [
        phase_step_prompt(wheel, "Desktop assembly"),
        phase_step_prompt(wheel, "Office chair assembly"),  # the same source: a long prefix
        phase_step_prompt(coffee, "Make tea"),  # another source: only "Source Task: " shared
        phase_step_prompt(wheel, "Desktop assembly"),  # the first prompt again, whole
    ]


def _answers(decoder: Any, prompts: list[str]) -> list[str]:
    return [
        decoder.complete(p, grammar=GRAMMAR, max_tokens=72, purpose="test").text for p in prompts
    ]


def test_reuse_answers_as_an_empty_cache_in_any_order(gemma, prompts) -> None:  # type: ignore[no-untyped-def]
    fresh = LlamaDecoder(gemma.path, model_id="fresh", reuse_prefix=False)
    want = _answers(fresh, prompts)
    assert fresh.prompt_tokens_evaluated == fresh.prompt_tokens_sent
    reusing = LlamaDecoder(gemma.path, model_id="reusing")
    assert _answers(reusing, prompts) == want
    assert _answers(reusing, prompts[::-1]) == want[::-1]
    saved = reusing.prompt_tokens_sent - reusing.prompt_tokens_evaluated
    assert saved > reusing.prompt_tokens_sent // 4, (saved, reusing.prompt_tokens_sent)


def test_the_adapter_switches_off_to_the_base_model_and_back(gemma, prompts) -> None:  # type: ignore[no-untyped-def]
    tuned = presets.load_decoder("gemma-3-270m-kb")
    assert tuned.adapter is not None and tuned.adapter_active() is True
    base = _answers(gemma, prompts[:3])
    with_adapter = _answers(tuned, prompts[:3])
    assert with_adapter != base  # the adapter changes answers: the switch below is seen
    tuned.set_adapter(False)
    assert _answers(tuned, prompts[:3]) == base
    assert [c.adapter for c in tuned.calls[-3:]] == [False] * 3
    tuned.set_adapter(True)
    assert _answers(tuned, prompts[:3]) == with_adapter
    assert tuned.calls[-1].adapter is True and gemma.calls[-1].adapter is None
