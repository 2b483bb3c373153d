"""One Phase-Step fragment: prompt -> grammar-constrained decode -> 3-layer tree.

This is the paper's section 3.1 with a local model: the source tree and the target description
make the prompt, the grammar (``localbt.generation.grammar``) fixes the answer's form and bounds, and the
answer is read back into phases of steps. Because the grammar writes the numbering, reading the
answer back cannot fail; if the token budget still cut the answer, the complete prefix is kept
and the tree says so (``extra["generation"]["truncated"]``).

The pieces are apart by concern: the knobs (``localbt.generation.settings``), what the decode is
asked with (``localbt.generation.request``), reading the answer (``localbt.generation.answer``)
and the KB's own procedure used as it is (``localbt.generation.reuse``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from localbt.errors import DecodeError
from localbt.generation.answer import DecodedAnswer, drop_repeats, read_answer
from localbt.generation.grammar import GrammarSpec, build_gbnf, max_tokens
from localbt.generation.request import build_prompt, spec_for, step_guard, target_text
from localbt.generation.reuse import source_ref
from localbt.generation.settings import GenerationSettings
from localbt.llm.base import FINISH_LENGTH, Decoder
from localbt.taskspec import TaskSpec
from localbt.tree import TaskTree, three_layer


def decode_answer(
    decoder: Decoder,
    source: TaskTree,
    target: str,
    spec: GrammarSpec,
    *,
    purpose: str = "phase-step",
    settings: GenerationSettings | None = None,
    neighbours: Sequence[TaskTree] = (),
    own_source: bool | None = None,
    target_core: str | None = None,
) -> DecodedAnswer:
    """Prompt, decode under the grammar of ``spec``, read back; raises ``DecodeError`` if empty.
    ``neighbours``: the other procedures retrieved for the target; ``own_source``: whether the
    source is the target's own procedure; ``target_core``: the target's parsed core, when the
    caller has it (all three: ``step_guard``)."""
    settings = settings or GenerationSettings()
    prompt = build_prompt(decoder, source, target, settings)
    completion = decoder.complete(
        prompt,
        grammar=build_gbnf(spec),
        max_tokens=max_tokens(spec),
        purpose=purpose,
        sampling=settings.sampling(),
        guard=(
            guard := step_guard(
                source, target, settings, neighbours, own_source=own_source, target_core=target_core
            )
        ),
    )
    phases, complete = read_answer(completion.text, source=f"{purpose} answer for {target!r}")
    truncated = completion.finish_reason == FINISH_LENGTH or not complete
    if not phases:
        raise DecodeError(
            f"{purpose}: {getattr(decoder, 'model_id', 'model')} gave no complete step for "
            f"{target!r} ({completion.completion_tokens} tokens, finish {completion.finish_reason})"
        )
    notes = ("answer cut by the token budget; kept the complete prefix",) if truncated else ()
    refused = tuple(guard.refused) if guard is not None else ()
    return DecodedAnswer(phases, truncated, completion, prompt, notes, refused)


def decode_phases(
    decoder: Decoder, source: TaskTree, target: str, spec: GrammarSpec, **options: Any
) -> list[list[str]]:
    """The phases of ``decode_answer``'s answer (same arguments: ``purpose``, ``settings``)."""
    return decode_answer(decoder, source, target, spec, **options).phases


def generate_fragment(
    task: TaskSpec,
    source: TaskTree,
    decoder: Decoder,
    *,
    phases: int | None = None,
    settings: GenerationSettings | None = None,
    score: float | None = None,
    purpose: str = "phase-step",
    neighbours: Sequence[TaskTree] = (),
    own_source: bool | None = None,
) -> TaskTree:
    """A 3-layer tree for the parsed ``task``, prompted with ``source``; ``neighbours`` are the
    other procedures retrieved for it (they vouch for words of the source's subject), and
    ``own_source`` says whether ``source`` is the task's own KB procedure (``step_guard``)."""
    settings = settings or GenerationSettings()
    gspec = spec_for(task, source, settings, phases=phases)
    answer = decode_answer(
        decoder,
        source,
        target_text(task, phases),
        gspec,
        purpose=purpose,
        settings=settings,
        neighbours=neighbours,
        own_source=own_source,
        target_core=task.core,
    )
    phases_out = answer.phases
    dropped = 0
    if settings.drop_repeated_steps:
        phases_out, dropped = drop_repeats(answer.phases)
    info: dict[str, object] = {}
    if answer.truncated:
        info["truncated"] = True
    if dropped:
        info["dropped_repeats"] = dropped
    if answer.refused:
        info["refused_steps"] = len(answer.refused)
    extra = {"generation": info} if info else {}
    return TaskTree(
        task=task.text,
        root=three_layer(task.text, phases_out),
        source=source_ref(source, score),
        extra=extra,
    )
