"""The real decoder: answers do not depend on earlier calls, and the adapter switch is exact.

Every call starts from an empty KV cache, so a prompt gets the same answer whatever was decoded
before it (a kept prefix would not: llama.cpp's logits depend on the batches a prompt was cut
into). The shipped adapter switched off answers as the base model does, and switched on again
as it did before.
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
        phase_step_prompt(wheel, "Desktop assembly in 2 phases"),
        phase_step_prompt(wheel, "Desktop assembly in 3 phases"),  # a long shared prefix
        phase_step_prompt(coffee, "Make tea"),
        phase_step_prompt(wheel, "Office chair assembly"),
    ]


def _answers(decoder: Any, prompts: list[str]) -> list[str]:
    return [
        decoder.complete(p, grammar=GRAMMAR, max_tokens=72, purpose="test").text for p in prompts
    ]


def test_an_answer_does_not_depend_on_the_calls_before_it(gemma, prompts) -> None:  # type: ignore[no-untyped-def]
    alone = {p: _answers(LlamaDecoder(gemma.path, model_id="alone"), [p])[0] for p in prompts}
    in_turn = prompts + prompts[::-1]
    assert _answers(gemma, in_turn) == [alone[p] for p in in_turn]


def test_the_adapter_switches_off_to_the_base_model_and_back(gemma, prompts) -> None:  # type: ignore[no-untyped-def]
    tuned = presets.load_decoder("gemma-3-270m-kb")
    assert tuned.adapter is not None
    tuned.set_adapter(True)  # the process-wide decoder: a pipeline may have left it off
    base = _answers(gemma, prompts[:3])
    with_adapter = _answers(tuned, prompts[:3])
    assert with_adapter != base  # the adapter changes answers: the switch below is seen
    assert [c.adapter for c in tuned.calls[-3:]] == [True] * 3
    tuned.set_adapter(False)
    assert _answers(tuned, prompts[:3]) == base
    assert [c.adapter for c in tuned.calls[-3:]] == [False] * 3
    tuned.set_adapter(True)
    assert _answers(tuned, prompts[:3]) == with_adapter
    assert gemma.calls[-1].adapter is None
