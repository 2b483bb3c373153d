"""What one Phase-Step decode is asked with: the prompt, the grammar's bounds, the step guard.

Each piece is built from the parsed task (``TaskSpec``), the source tree and the settings, so
that the pipeline, construction's expansion and the training pairs send the same bytes.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from localbt.encoder import get_encoder
from localbt.generation import grammar as gmod
from localbt.generation.grammar import GrammarSpec
from localbt.generation.neighbours import foreign_subject_words
from localbt.generation.prompts import CHAT_INSTRUCTION, phase_step_prompt, source_phases
from localbt.generation.settings import GenerationSettings
from localbt.generation.stepguard import StepGuard, affinity_judge
from localbt.llm.base import Decoder
from localbt.taskspec import TaskSpec, retrieval_text, same_task
from localbt.text import ARTICLES, drop_plural_s
from localbt.tree import TaskTree


def is_chat(decoder: Decoder) -> bool:
    return getattr(decoder, "prompt_style", "completion") == "chat"


def build_prompt(
    decoder: Decoder, source: TaskTree, target: str, settings: GenerationSettings
) -> str:
    instruction = CHAT_INSTRUCTION if (settings.chat_instruction and is_chat(decoder)) else None
    return phase_step_prompt(source, target, instruction=instruction)


def target_text(task: TaskSpec, phases: int | None) -> str:
    """The target description of the prompt; ``--phases N`` rides in it as the paper's option."""
    if phases is not None and task.phases is None:
        return f"{task.text} in {phases} phase{'s' if phases != 1 else ''}"
    return task.text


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
    exact: tuple[int, ...] = ()
    if (
        settings.source_shape
        and settings.phases is None
        and settings.steps is None
        and p_range == (n_src, n_src)
        and n_src > 1
        and max(shape) <= gmod.MAX_STEPS
    ):
        exact = tuple(shape)
        s_range = (min(shape), max(shape))
    src_steps = [step for phase in source_phases(source.root) for step in phase]
    return GrammarSpec(
        phases=p_range,
        steps=s_range,
        shape=exact,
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


def step_guard(
    source: TaskTree,
    target: str,
    settings: GenerationSettings,
    neighbours: Sequence[TaskTree] = (),
    *,
    own_source: bool | None = None,
    target_core: str | None = None,
) -> StepGuard | None:
    """The decode-time guard the settings ask for, or None when every refusal is off. The
    ``neighbours`` (other procedures retrieved for the target) may vouch for words of the
    source's subject (``localbt.generation.neighbours``); ``target_core``: the target's parsed
    core, so that a job's task is parsed once (None: derived from ``target``)."""
    other_task = not (same_task(source.task, target) if own_source is None else own_source)
    copies = settings.refuse_source_copies and other_task
    off_target = settings.refuse_off_target and other_task
    foreign = (
        foreign_subject_words(source, target, neighbours, votes=settings.subject_votes)
        if settings.refuse_source_subject and other_task
        else frozenset()
    )
    lines = (
        task_lines(target, source.task if other_task else None, target_core=target_core)
        if settings.refuse_task_restatement
        else ()
    )
    if not (settings.refuse_repeats or copies or off_target or foreign or lines):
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
        task_lines=lines,
        check_repeats=settings.refuse_repeats,
    )


def task_lines(
    target: str, source_task: str | None, *, target_core: str | None = None
) -> tuple[str, ...]:
    """The task lines no step may say again (``StepGuard.task_lines``): the target's and the
    source's, each as written and as its core ("Make coffee" of "Make coffee with coffee
    machine in 5 phases"; an imported summary that is no task line, as it is)."""
    out: dict[str, None] = {target: None}
    out[target_core if target_core is not None else retrieval_text(target)] = None
    if source_task:
        out[source_task] = None
        out[retrieval_text(source_task)] = None
    return tuple(out)
