"""Which calls a trained adapter decodes: only those whose source is another task.

The adapter learned to rewrite a neighbour's procedure into the target's; a source that retrieval
finds close (similarity >= ``GenerationSettings.adapter_below``) is the target in other words,
and the base model keeps it better (docs/evaluation.md). Real retrieval, scripted decoder.
"""

from __future__ import annotations

import pytest

from localbt.generation.settings import GenerationSettings
from localbt.llm.fake import FakeDecoder
from localbt.pipeline import Pipeline

ANSWER = "Phase 1.\nStep 1. Pick the part;\nStep 2. Place the part on the table.\n"


def test_the_threshold_decides_and_none_means_always() -> None:
    settings = GenerationSettings()
    assert settings.adapter_for(0.30) and settings.adapter_for(None)
    assert not settings.adapter_for(settings.adapter_below or 0.0)
    assert not settings.adapter_for(0.99)
    always = GenerationSettings(adapter_below=None)
    assert always.adapter_for(0.99) and always.adapter_for(1.0)


def test_a_decoder_without_an_adapter_records_none() -> None:
    plain = FakeDecoder([ANSWER])
    plain.set_adapter(False)
    plain.complete("Target Task: x\n", max_tokens=20)
    assert plain.calls[0].adapter is None and "adapter" not in plain.calls[0].to_json()


@pytest.mark.encoder
@pytest.mark.parametrize("below", [0.65, None])
def test_close_sources_go_to_the_base_model(encoder, below) -> None:  # type: ignore[no-untyped-def]
    settings = GenerationSettings(adapter_below=below)
    seen: dict[str, tuple[float | None, bool | None]] = {}
    for task in ("Replace a light bulb", "Water the plants"):
        decoder = FakeDecoder(lambda prompt: ANSWER, adapter=True)
        found = Pipeline(decoder=decoder, holdout=True, settings=settings).fragment(task)
        assert found.fragment.source is not None
        score = found.fragment.source.score
        seen[task] = (score, found.calls[0].adapter)
        assert decoder.adapter_active() == found.calls[0].adapter  # left so for the expansion
    scores = sorted(score for score, _ in seen.values() if score is not None)
    assert scores[0] < 0.65 <= scores[-1], seen  # one close source, one far: both sides tried
    for score, used in seen.values():
        assert used is (below is None or score is None or score < below), seen


@pytest.mark.encoder
def test_a_named_source_is_adapted_with_the_adapter(encoder) -> None:  # type: ignore[no-untyped-def]
    decoder = FakeDecoder(lambda prompt: ANSWER, adapter=True)
    decoder.set_adapter(False)
    found = Pipeline(decoder=decoder).fragment("Desktop assembly", source="wheel-assembly")
    assert found.calls[0].adapter is True


def test_subject_refusal_is_for_far_sources_only() -> None:
    settings = GenerationSettings()
    assert settings.for_source(0.30).refuse_source_subject
    assert settings.for_source(None).refuse_source_subject  # a named source: refused
    assert not settings.for_source(settings.subject_refusal_below or 0.0).refuse_source_subject
    assert GenerationSettings(subject_refusal_below=None).for_source(0.99).refuse_source_subject
    off = GenerationSettings(refuse_source_subject=False)
    assert off.for_source(0.30) is off


class _GuardSpy(FakeDecoder):
    """A scripted decoder that keeps the step guard each call was given."""

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.guards: list[object] = []

    def complete(self, prompt, **kwargs):  # type: ignore[no-untyped-def]
        self.guards.append(kwargs.get("guard"))
        return super().complete(prompt, **kwargs)


@pytest.mark.encoder
@pytest.mark.parametrize("below", [0.65, None])
def test_a_close_source_keeps_its_own_words(encoder, below) -> None:  # type: ignore[no-untyped-def]
    """The held-out "Replace a light bulb" retrieves "Replace a headlight bulb" (similarity above
    0.65): under the default no call of the job refuses "headlight"; with the refusal at every
    similarity, the Phase-Step call does."""
    decoder = _GuardSpy(lambda prompt: ANSWER)
    settings = GenerationSettings(subject_refusal_below=below)
    found = Pipeline(decoder=decoder, holdout=True, settings=settings).generate(
        "Replace a light bulb"
    )
    assert found.fragment.source is not None and (found.fragment.source.score or 0) >= 0.65
    foreign = [getattr(g, "foreign_words", frozenset()) for g in decoder.guards]
    assert len(foreign) == len(found.calls) >= 1
    if below is None:
        assert "headlight" in foreign[0]
    else:
        assert not any(foreign), foreign
