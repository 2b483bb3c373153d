"""One Phase-Step fragment: prompt -> grammar-constrained decode -> 3-layer tree.

This is the paper's section 3.1 with a local model: the source tree and the target description
make the prompt, the grammar (``localbt.generation.grammar``) fixes the answer's form and bounds, and the
answer is read back into phases of steps. Because the grammar writes the numbering, reading the
answer back cannot fail; if the token budget still cut the answer, the complete prefix is kept
and the tree says so (``extra["generation"]["truncated"]``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

from localbt.encoder import get_encoder
from localbt.errors import DecodeError, UsageError
from localbt.generation import grammar as gmod
from localbt.generation.grammar import GrammarSpec, build_gbnf, max_tokens
from localbt.generation.neighbours import foreign_subject_words
from localbt.generation.prompts import CHAT_INSTRUCTION, phase_step_prompt, source_phases
from localbt.generation.selection import same_task
from localbt.generation.stepguard import StepGuard, affinity_judge
from localbt.llm.base import FINISH_LENGTH, Completion, Decoder, Sampling
from localbt.taskspec import TaskSpec, parse_task
from localbt.text import ARTICLES, drop_plural_s
from localbt.tree import ACTION, SourceRef, TaskTree, three_layer

_PHASE_RE = re.compile(r"^Phase\s+(\d+)\s*[.:]?$")
_STEP_RE = re.compile(r"^Step\s+(\d+)\s*[.:]\s*(?P<text>.*?)\s*(?P<end>[;.])?$")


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


@dataclass(frozen=True)
class DecodedAnswer:
    """The phases read from one answer, and whether the answer was cut short."""

    phases: list[list[str]]
    truncated: bool
    completion: Completion
    prompt: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: Steps the decode-time guard sent back, each with its reason.
    refused: tuple[str, ...] = field(default_factory=tuple)


def read_answer(text: str, *, source: str = "<answer>") -> tuple[list[list[str]], bool]:
    """Read Phase-Step text as the grammar writes it; returns (phases, complete).

    Only finished steps are kept (a step ends with ``;`` or ``.``); a phase without steps is
    dropped. Text before the first "Phase"/"Step" line or an unreadable line raises
    ``DecodeError`` naming the line (that cannot come from a grammar-constrained decode).
    """
    phases: list[list[str]] = []
    current: list[str] | None = None
    complete = True
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line:
            continue
        m = _PHASE_RE.match(line)
        if m:
            if current:
                phases.append(current)
            current = []
            continue
        m = _STEP_RE.match(line)
        if m:
            if current is None:  # an answer of steps with no "Phase 1." is one phase
                current = []
            body = m.group("text").strip()
            if m.group("end") is None:
                complete = False  # cut inside a step: keep only the finished ones
                continue
            if body:
                current.append(body)
            continue
        if lineno == len(lines) and _is_cut_header(line):
            complete = False  # the budget ran out inside "Phase N." or "Step N."
            continue
        raise DecodeError(f"{source}:{lineno}: not a Phase-Step line: {line[:60]!r}")
    if current:
        phases.append(current)
    if text and not text.endswith("\n") and not text.rstrip().endswith("."):
        complete = False
    return phases, complete


def _is_cut_header(line: str) -> bool:
    """A line that is the start of a "Phase N." or "Step N." header (a cut answer's tail)."""
    head = re.sub(r"\d+", "1", line)
    return any(full.startswith(head) for full in ("Phase 1.", "Step 1. "))


def is_chat(decoder: Decoder) -> bool:
    return getattr(decoder, "prompt_style", "completion") == "chat"


def build_prompt(
    decoder: Decoder, source: TaskTree, target: str, settings: GenerationSettings
) -> str:
    instruction = CHAT_INSTRUCTION if (settings.chat_instruction and is_chat(decoder)) else None
    return phase_step_prompt(source, target, instruction=instruction)


def decode_answer(
    decoder: Decoder,
    source: TaskTree,
    target: str,
    spec: GrammarSpec,
    *,
    purpose: str = "phase-step",
    settings: GenerationSettings | None = None,
    neighbours: Sequence[TaskTree] = (),
) -> DecodedAnswer:
    """Prompt, decode under the grammar of ``spec``, read back; raises ``DecodeError`` if empty.
    ``neighbours``: the other procedures retrieved for the target (``step_guard``)."""
    settings = settings or GenerationSettings()
    prompt = build_prompt(decoder, source, target, settings)
    completion = decoder.complete(
        prompt,
        grammar=build_gbnf(spec),
        max_tokens=max_tokens(spec),
        purpose=purpose,
        sampling=settings.sampling(),
        guard=(guard := step_guard(source, target, settings, neighbours)),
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


def step_guard(
    source: TaskTree,
    target: str,
    settings: GenerationSettings,
    neighbours: Sequence[TaskTree] = (),
) -> StepGuard | None:
    """The decode-time guard the settings ask for, or None when every refusal is off. The
    ``neighbours`` (other procedures retrieved for the target) may vouch for words of the
    source's subject (``localbt.generation.neighbours``)."""
    other_task = not same_task(source.task, target)
    copies = settings.refuse_source_copies and other_task
    off_target = settings.refuse_off_target and other_task
    foreign = (
        foreign_subject_words(source, target, neighbours, votes=settings.subject_votes)
        if settings.refuse_source_subject and other_task
        else frozenset()
    )
    if not (settings.refuse_repeats or copies or off_target or foreign):
        return None
    judge = None
    if off_target:
        judge = affinity_judge(target, source.task, get_encoder)
    steps = [s for phase in source_phases(source.root) for s in phase] if copies else []
    return StepGuard(
        source_steps=steps,
        retries=settings.guard_retries,
        answer_retries=settings.guard_answer_retries,
        off_target=judge,
        foreign_words=foreign,
        check_repeats=settings.refuse_repeats,
    )


def decode_phases(
    decoder: Decoder, source: TaskTree, target: str, spec: GrammarSpec, **options: Any
) -> list[list[str]]:
    """The phases of ``decode_answer``'s answer (same arguments: ``purpose``, ``settings``)."""
    return decode_answer(decoder, source, target, spec, **options).phases


def _clamp(lo: int, hi: int, limit: int) -> tuple[int, int]:
    lo = max(1, min(lo, limit))
    hi = max(lo, min(hi, limit))
    return lo, hi


def spec_for(
    task: TaskSpec,
    source: TaskTree,
    settings: GenerationSettings | None = None,
    *,
    phases: int | None = None,
) -> GrammarSpec:
    """Grammar bounds for a task: an exact phase count when asked for, else the source's shape.

    Without a count, the answer has as many phases as the source (a greedy tiny model given
    room for one more phase fills it with repeats of earlier steps: docs/evaluation.md), and
    each phase one step fewer to one step more than the source's phases have. With an exact count
    smaller than the source's, phases may hold the source's steps spread over fewer phases.
    """
    settings = settings or GenerationSettings()
    shape = [len(p) for p in source_phases(source.root)] or [3]
    n_src = len(shape)
    wanted = phases if phases is not None else task.phases
    if settings.phases is not None:
        p_range = settings.phases
    elif wanted is not None:
        p_range = (wanted, wanted)
    else:
        p_range = (n_src, n_src)
    p_range = _clamp(*p_range, gmod.MAX_PHASES)
    if settings.steps is not None:
        s_range = settings.steps
    else:
        lo, hi = min(shape) - 1, max(shape) + 1
        spread = math.ceil(sum(shape) / p_range[1]) + 1
        hi = max(hi, spread)
        if p_range == (1, 1):
            lo = max(lo, 2)  # expanding a step into one step would expand nothing
            s_range = (lo, hi)
        elif settings.balanced:
            # Every phase as long as the source's average phase (spread over the asked-for
            # phase count): the balanced tree the paper's structure ratio rewards, R = 1.
            per_phase = max(2, round(sum(shape) / p_range[1]))
            s_range = (per_phase, per_phase)
        else:
            s_range = (lo, hi)
    s_range = _clamp(*s_range, gmod.MAX_STEPS)
    src_steps = [step for phase in source_phases(source.root) for step in phase]
    return GrammarSpec(
        phases=p_range,
        steps=s_range,
        verbs=task.verbs,
        max_step_words=settings.max_step_words,
        max_word_chars=settings.max_word_chars,
        banned_steps=tuple(dict.fromkeys(src_steps)) if settings.ban_source_steps else (),
        banned_words=source_only_words(src_steps, task) if settings.ban_source_words else (),
    )


#: Words never banned: they carry structure, not the source's subject.
_KEEP = ARTICLES | frozenset(
    "and or of to in on at into onto from with for by up down off out over under "
    "it its them this that all each both other another new next then until".split()
)
_WORD = re.compile(r"[A-Za-z][A-Za-z0-9'-]*")


def _stem(word: str) -> str:
    return drop_plural_s(word.lower())


def source_only_words(steps: list[str], task: TaskSpec) -> tuple[str, ...]:
    """Words after the verb of the source's steps that the target text does not use.

    They name the source's subject ("wheel", "conveyor", "hub" for wheel assembly); a tiny model
    that is not allowed to write them has to name the target's own parts instead.
    """
    wanted = {_stem(w) for w in _WORD.findall(task.text)}
    out: dict[str, None] = {}
    for step in steps:
        for w in _WORD.findall(step)[1:]:
            lw = w.lower()
            if len(lw) < 3 or lw in _KEEP or _stem(lw) in wanted:
                continue
            out[lw] = None
    return tuple(out)


def drop_repeats(phases: list[list[str]]) -> tuple[list[list[str]], int]:
    """Remove steps equal (case and spacing aside) to an earlier step; each phase keeps one."""
    seen: set[str] = set()
    out: list[list[str]] = []
    dropped = 0
    for steps in phases:
        kept: list[str] = []
        for step in steps:
            key = " ".join(step.lower().split())
            if key in seen:
                dropped += 1
                continue
            seen.add(key)
            kept.append(step)
        if not kept:  # a phase of repeats only: keep its first step so the phase count holds
            kept = [steps[0]]
            dropped -= 1
        out.append(kept)
    return out, dropped


def target_text(task: TaskSpec, phases: int | None) -> str:
    """The target description of the prompt; ``--phases N`` rides in it as the paper's option."""
    if phases is not None and task.phases is None:
        return f"{task.text} in {phases} phase{'s' if phases != 1 else ''}"
    return task.text


def source_ref(source: TaskTree, score: float | None = None) -> SourceRef:
    return SourceRef(id=source.id or source.task, task=source.task, score=score)


def reused_fragment(
    task: TaskSpec, source: TaskTree, *, phases: int | None = None, score: float | None = None
) -> TaskTree | None:
    """The source's own phases as the fragment of ``task``, when the source *is* the task.

    A knowledge-base procedure written for exactly this task is better than anything the small
    model writes from it: given its own tree, the model shifts steps between phases and drops
    some (docs/evaluation.md, "Content first"). None when the source is not a plain three-layer
    tree (root, phases, Actions) or the task asks for another number of phases than it has.
    """
    wanted = phases if phases is not None else task.phases
    kids = source.root.children
    if not kids or any(p.is_leaf or not p.children for p in kids):
        return None
    if any(s.type != ACTION or s.children for p in kids for s in p.children):
        return None
    if wanted is not None and wanted != len(kids):
        return None
    steps = [[s.name for s in p.children] for p in kids]
    return TaskTree(
        task=task.text,
        root=three_layer(task.text, steps),
        source=source_ref(source, score),
        extra={"generation": {"reused": source.id or source.task}},
    )


def generate_fragment(
    spec_or_task: TaskSpec | str,
    source: TaskTree,
    decoder: Decoder,
    *,
    phases: int | None = None,
    settings: GenerationSettings | None = None,
    score: float | None = None,
    purpose: str = "phase-step",
    neighbours: Sequence[TaskTree] = (),
) -> TaskTree:
    """A 3-layer tree for the task, prompted with ``source``; ``neighbours`` are the other
    procedures retrieved for it (they vouch for words of the source's subject: ``step_guard``)."""
    task = parse_task(spec_or_task) if isinstance(spec_or_task, str) else spec_or_task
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
