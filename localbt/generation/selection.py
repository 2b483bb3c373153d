"""Best-of-k: prompt with each of the top-k retrieved sources, keep the answer with the right content.

The packaged models adapt a close source well and invent badly from a far one, so the choice
rewards what speaks for content and never closeness to the source as such:

    score = w_retrieval * retrieval score of the candidate's source (cosine, task vs KB tree)
          + w_agreement * mean over steps of the best word-similarity to another candidate's step
          + w_target    * share of the target's subject words ("kitchen", "table") the steps name
          + w_phases    * [phase count as asked]
          - w_repeat    * near-repeat rate (``localbt.text.near_repeat``)
          - w_short     * [fewer than ``min_steps`` Actions]
          - w_rank      * retrieval rank

Retrieval's first source keeps its lead unless another candidate is clearly better on content:
what several candidates agree on is likely the task's procedure, and a tree that never names what
the task works on is likely the source's. Ties go to the better-retrieved source (lower rank).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from typing import Any

from localbt.errors import UsageError
from localbt.taskspec import TaskSpec
from localbt.text import near_repeat_rate, step_similarity, step_words, subject_words
from localbt.tree import TaskTree, phase_compliance, step_texts


@dataclass(frozen=True)
class Weights:
    """How much each signal counts in ``score_candidate`` (see the module docstring)."""

    retrieval: float = 1.0
    agreement: float = 0.5
    target: float = 0.5
    phases: float = 0.5
    repeat: float = 1.5
    short: float = 0.5
    rank: float = 0.05
    min_steps: int = 4


DEFAULT_WEIGHTS = Weights()


@dataclass(frozen=True)
class Candidate:
    """One generated fragment, the source it was prompted with, and that source's rank."""

    tree: TaskTree
    source: TaskTree | None
    rank: int = 0


@dataclass(frozen=True)
class CandidateScore:
    """The score of one candidate and the signals it was made of."""

    total: float
    retrieval: float
    agreement: float
    target_words: float
    near_repeat_rate: float
    phase_ok: bool | None
    n_total: int

    def to_json(self) -> dict[str, Any]:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class Ranked:
    """``best_of``'s answer: the winner, its score, and every score in input order."""

    best: Candidate
    best_score: CandidateScore
    scores: tuple[CandidateScore, ...]
    index: int


def agreement(steps: Sequence[str], others: Sequence[Sequence[str]]) -> float:
    """Mean over ``steps`` of the best word-similarity to a step of another candidate."""
    pool = [s for other in others for s in other]
    if not steps or not pool:
        return 0.0
    return sum(max(step_similarity(s, o) for o in pool) for s in steps) / len(steps)


def target_word_share(steps: Sequence[str], task: TaskSpec) -> float:
    """Share of the task's subject words that some step names (1.0 when it has none)."""
    wanted = subject_words(task.core)
    if not wanted:
        return 1.0
    named = frozenset().union(*(step_words(s) for s in steps)) if steps else frozenset()
    return len(wanted & named) / len(wanted)


def score_candidate(
    tree: TaskTree,
    *,
    task: TaskSpec,
    rank: int = 0,
    others: Sequence[TaskTree] = (),
    phases: int | None = None,
    weights: Weights = DEFAULT_WEIGHTS,
) -> CandidateScore:
    """Score one fragment for ``task`` among ``others`` (the other candidates); higher is better.
    ``phases`` is the asked-for phase count (``None``: not asked)."""
    steps = step_texts(tree)
    retrieval = float(tree.source.score) if tree.source is not None and tree.source.score is not None else 0.0
    agree = agreement(steps, [step_texts(o) for o in others])
    target = target_word_share(steps, task)
    repeats = near_repeat_rate(steps)
    phase_ok = phase_compliance(tree.root, phases)
    w = weights
    total = (
        w.retrieval * retrieval
        + w.agreement * agree
        + w.target * target
        + w.phases * (1.0 if phase_ok in (True, None) else 0.0)
        - w.repeat * repeats
        - w.short * (1.0 if len(steps) < w.min_steps else 0.0)
        - w.rank * rank
    )
    return CandidateScore(
        total=total,
        retrieval=retrieval,
        agreement=agree,
        target_words=target,
        near_repeat_rate=repeats,
        phase_ok=phase_ok,
        n_total=len(steps),
    )


def same_task_first(
    sources: Sequence[tuple[TaskTree, Any]], own: Collection[str]
) -> list[tuple[TaskTree, Any]]:
    """Only the retrieved source whose task *is* the target, when there is one; ``own`` are
    the ids of the target's own KB entries (``KnowledgeBase.entries_of``).

    The knowledge base's own tree of the task is the answer best-of-k is looking for; decoding
    other candidates only risks choosing a worse tree (measured: docs/evaluation.md)."""
    for pair in sources:
        if pair[0].id in own:
            return [pair]
    return list(sources)


def best_of(
    candidates: Sequence[Candidate],
    *,
    task: TaskSpec,
    phases: int | None = None,
    weights: Weights = DEFAULT_WEIGHTS,
) -> Ranked:
    """The highest-scoring candidate (ties: lowest ``rank``, then first given)."""
    if not candidates:
        raise UsageError("best_of needs at least one candidate")
    scores = tuple(
        score_candidate(
            c.tree,
            task=task,
            rank=c.rank,
            others=[o.tree for o in candidates if o is not c],
            phases=phases,
            weights=weights,
        )
        for c in candidates
    )
    order = sorted(
        range(len(candidates)),
        key=lambda i: (-round(scores[i].total, 9), candidates[i].rank, i),
    )
    i = order[0]
    return Ranked(best=candidates[i], best_score=scores[i], scores=scores, index=i)
