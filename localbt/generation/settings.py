"""The decoding knobs of one generation, and reading them from ``KEY=VALUE`` texts.

Kept apart from the request and the answer because every stage that decodes (fragments,
expansion, training pairs) and every tool that varies them (``localbt eval --set``, the
benchmark scripts) needs them, and none of those needs the rest of the fragment's machinery.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace

from localbt.errors import UsageError
from localbt.llm.base import Sampling


@dataclass(frozen=True)
class GenerationSettings:
    """Decoding knobs of one generation (all of them go into the call records).

    ``phases``/``steps`` ``None`` mean "derive from the source tree's shape". The penalties are
    llama.cpp's; 0.2 frequency penalty is the paper's setting.
    """

    frequency_penalty: float = 0.2
    presence_penalty: float = 0.0
    repeat_penalty: float = 1.0
    phases: tuple[int, int] | None = None
    steps: tuple[int, int] | None = None
    max_step_words: int = 12
    max_word_chars: int = 16
    #: Without an explicit ``steps`` range: every phase gets the source's mean step count
    #: (R = 1), instead of a range around the source's shortest and longest phase.
    balanced: bool = True
    #: Without explicit ``phases`` or ``steps``: every phase exactly as long as the source's
    #: phase in its place (the grammar's ``shape``), before ``balanced``. A source whose phases
    #: differ in length, squeezed into equal ones, has steps moved across phases. Off: held
    #: out it lost on close sources (docs/evaluation.md, "phases shaped as the source's").
    source_shape: bool = False
    #: Put ``prompts.CHAT_INSTRUCTION`` before the prompt for chat (instruct) models.
    chat_instruction: bool = True
    #: Drop a step that repeats an earlier step of the answer word for word (tiny models loop);
    #: every phase keeps at least one step. The raw answer stays in the call record.
    drop_repeated_steps: bool = True
    #: Grammar refuses the source's steps word for word (tiny models copy them).
    ban_source_steps: bool = False
    #: Grammar refuses the source's own nouns that the target does not mention ("wheel", "hub").
    ban_source_words: bool = False
    #: While decoding, send back a step that repeats an earlier step of the answer, word for
    #: word or by meaning (``localbt.text.near_repeat``; ``localbt.generation.stepguard``): the
    #: model starts that step again with another first token.
    refuse_repeats: bool = True
    #: ... or that names the source task's own subject which the target lacks ("wheel" in a
    #: desktop assembly adapted from a wheel assembly).
    refuse_source_subject: bool = True
    #: ... unless this many other retrieved procedures use the word in their steps without being
    #: about it ("bag" when emptying the trash bins is adapted from replacing the trash bag:
    #: ``localbt.generation.neighbours``). None (the default): every word of the source's
    #: subject is refused; 2 cost held-out coverage (0.515 -> 0.490: docs/evaluation.md).
    subject_votes: int | None = None
    #: ... and only when the source's retrieval similarity is below this (None: at every
    #: similarity). A closer source is the task in other words, and its own words belong in the
    #: tree: refused, the model rewrote "Bake a loaf of bread" into "Cut the dough into four
    #: equal pieces" for "Bake bread" (docs/evaluation.md, "Subject refusal for far sources
    #: only"). A source named with ``source=`` has no similarity: refused.
    subject_refusal_below: float | None = 0.65
    #: ... or that says the target's or the source's task line again, nearly word for word
    #: and with the same verb (``localbt.text.restates``: "Empty the trash bins" in "Empty the
    #: trash bins"; "Vacuum the floor" in a living room adapted from "Vacuum the floor"): the
    #: whole task is not one of its steps.
    refuse_task_restatement: bool = True
    #: ... or that copies a step of the source. Off by default: a close source's steps are
    #: welcome where they fit the target (a correct procedure copied is still correct).
    refuse_source_copies: bool = False
    #: ... or whose embedding is closer to the source task than to the target. Off by default:
    #: it pushes the model away from a correct close source, into invention.
    refuse_off_target: bool = False
    #: Refusals at one step before the step is kept anyway.
    guard_retries: int = 6
    #: Refusals in one answer before every later step is kept (None: only ``guard_retries``).
    guard_answer_retries: int | None = None
    #: A model with a trained LoRA adapter (``localbt train``) decodes with it only when the
    #: source's retrieval similarity is below this. The adapter learned to rewrite another
    #: task's procedure into the target's; a closer source is the target in other words, and the
    #: base model keeps it better ("Vacuum the living room" <- "Vacuum the floor": 0.20 with the
    #: adapter, 1.00 without; docs/evaluation.md). None: the adapter decodes every call. A
    #: source named with ``source=`` has no similarity: the adapter decodes it.
    adapter_below: float | None = 0.65

    def adapter_for(self, similarity: float | None) -> bool:
        """Whether a trained adapter should decode a source of this retrieval similarity."""
        return self.adapter_below is None or similarity is None or similarity < self.adapter_below

    def for_source(self, similarity: float | None) -> GenerationSettings:
        """The settings every decode of a job whose chosen source has this retrieval
        similarity runs with: the source-subject refusal off at or above
        ``subject_refusal_below``."""
        if (
            self.refuse_source_subject
            and self.subject_refusal_below is not None
            and similarity is not None
            and similarity >= self.subject_refusal_below
        ):
            return replace(self, refuse_source_subject=False)
        return self

    def sampling(self) -> Sampling:
        return Sampling(
            frequency_penalty=self.frequency_penalty,
            presence_penalty=self.presence_penalty,
            repeat_penalty=self.repeat_penalty,
        )


def _setting_value(raw: str) -> tuple[str, object]:
    """``"KEY=VALUE"`` -> (key, value): whole numbers, decimals, true/false, none, ranges
    ``3,3`` or ``2..4``."""
    key, sep, value = raw.partition("=")
    key = key.strip().replace("-", "_")
    if not sep or not key:
        raise UsageError(f"--set {raw!r}: expected KEY=VALUE (e.g. frequency_penalty=0.5)")
    text = value.strip()
    if "," in text or ".." in text:
        parts = [p for p in text.replace("..", ",").split(",") if p.strip()]
        try:
            return key, tuple(int(p) for p in parts)
        except ValueError:
            raise UsageError(f"--set {raw!r}: a range is two whole numbers, e.g. 3,3") from None
    low = text.lower()
    if low in {"true", "false"}:
        return key, low == "true"
    if low == "none":
        return key, None
    try:
        return key, int(text)
    except ValueError:
        pass
    try:
        return key, float(text)
    except ValueError:
        raise UsageError(f"--set {raw!r}: {text!r} is not a number, true/false or none") from None


def settings_from_pairs(pairs: Sequence[str]) -> GenerationSettings | None:
    """The default ``GenerationSettings`` changed by ``KEY=VALUE`` texts (``localbt eval --set``,
    the benchmark scripts); None when there are none. An unknown key is a ``UsageError``."""
    if not pairs:
        return None
    base = GenerationSettings()
    known = {f.name for f in fields(base)}
    changes = {}
    for raw in pairs:
        key, value = _setting_value(raw)
        if key not in known:
            raise UsageError(f"--set {key}: unknown setting; known: {', '.join(sorted(known))}")
        changes[key] = value
    return replace(base, **changes)
