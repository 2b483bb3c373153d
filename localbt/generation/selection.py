"""Best-of-k: prompt with each of the top-k retrieved sources, keep the best answer.

Tiny models copy their source or repeat themselves; which source makes them do it least differs
from task to task, and the quality measures of ``localbt.evaluation.measures`` can tell afterwards. So the
pipeline can decode one candidate per retrieved source and keep the one with the highest score:

    score = w_affinity * target_affinity        (share of steps nearer the target than the source)
          + w_similarity * mean cos(step, target)
          + w_structure * R
          + w_phases * [phase count as asked]
          - w_copy * source_copy_rate
          - w_duplicate * duplicate_step_rate
          - w_short * [fewer than ``min_steps`` Actions]

Every term lies in 0..1, so a weight says how many "units" a measure is worth. Ties go to the
better-retrieved source (lower rank), so the choice is deterministic. A target affinity that is
undefined counts as neutral 0.5, except when the source task *is* the target: its own tree is
on target by definition and counts 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from localbt.encoder import get_encoder
from localbt.errors import UsageError
from localbt.evaluation import measures as metrics
from localbt.taskspec import parse_task
from localbt.tree import TaskTree


@dataclass(frozen=True)
class Weights:
    """How much each measure counts in ``score_candidate`` (see the module docstring)."""

    affinity: float = 1.0
    similarity: float = 0.5
    structure: float = 0.5
    phases: float = 0.5
    copy: float = 1.5
    duplicate: float = 1.5
    short: float = 0.5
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
    """The score of one candidate and the measures it was made of."""

    total: float
    structure_ratio: float
    source_copy_rate: float
    duplicate_step_rate: float
    target_affinity: float | None
    target_similarity: float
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


def score_candidate(
    tree: TaskTree,
    source: TaskTree | None,
    *,
    task: str,
    phases: int | None = None,
    encoder: Any = None,
    weights: Weights = DEFAULT_WEIGHTS,
) -> CandidateScore:
    """Score one fragment for ``task``; higher is better.

    ``encoder`` defaults to ``localbt.encoder.get_encoder()`` (needed for the affinity and
    similarity terms). ``phases`` is the asked-for phase count (``None``: not asked).
    """
    if encoder is None:

        encoder = get_encoder()
    r = metrics.structure_ratio(tree.root)
    # Copying the knowledge base's tree of the very same task is the right answer, not a defect.
    copy = 0.0 if source is not None and same_task(source.task, task) else (
        metrics.source_copy_rate(tree, source)
    )
    dup = metrics.duplicate_step_rate(tree)
    affinity = metrics.target_affinity(tree, task, None if source is None else source.task,
                                       encoder)
    steps = metrics.step_texts(tree)
    if steps:
        vecs = encoder.encode([task, *steps])
        similarity = float(sum(float(v @ vecs[0]) for v in vecs[1:]) / len(steps))
    else:
        similarity = 0.0
    phase_ok = metrics.phase_compliance(tree.root, phases)
    w = weights
    own = source is not None and same_task(source.task, task)
    total = (
        w.affinity * (1.0 if own else 0.5 if affinity is None else affinity)
        + w.similarity * max(0.0, similarity)
        + w.structure * r
        + w.phases * (1.0 if phase_ok in (True, None) else 0.0)
        - w.copy * copy
        - w.duplicate * dup
        - w.short * (1.0 if len(steps) < w.min_steps else 0.0)
    )
    return CandidateScore(
        total=total,
        structure_ratio=r,
        source_copy_rate=copy,
        duplicate_step_rate=dup,
        target_affinity=affinity,
        target_similarity=similarity,
        phase_ok=phase_ok,
        n_total=len(steps),
    )


def same_task(a: str, b: str) -> bool:
    """Same task once normalized (case, articles, punctuation, options such as "in N phases")."""

    try:
        return metrics.normalize_step(parse_task(a).core) == metrics.normalize_step(parse_task(b).core)
    except UsageError:
        return False


def same_task_first(
    sources: Sequence[tuple[TaskTree, Any]], task: str
) -> list[tuple[TaskTree, Any]]:
    """Only the retrieved source whose task *is* the target, when there is one.

    The knowledge base's own tree of the task is the answer best-of-k is looking for; decoding
    other candidates only risks choosing a worse tree (measured: docs/evaluation.md)."""
    for pair in sources:
        if same_task(pair[0].task, task):
            return [pair]
    return list(sources)


def best_of(
    candidates: Sequence[Candidate],
    *,
    task: str,
    phases: int | None = None,
    encoder: Any = None,
    weights: Weights = DEFAULT_WEIGHTS,
) -> Ranked:
    """The highest-scoring candidate (ties: lowest ``rank``, then first given)."""
    if not candidates:
        raise UsageError("best_of needs at least one candidate")
    scores = tuple(
        score_candidate(c.tree, c.source, task=task, phases=phases, encoder=encoder,
                        weights=weights)
        for c in candidates
    )
    order = sorted(
        range(len(candidates)),
        key=lambda i: (-round(scores[i].total, 9), candidates[i].rank, i),
    )
    i = order[0]
    return Ranked(best=candidates[i], best_score=scores[i], scores=scores, index=i)
