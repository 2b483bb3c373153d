"""Learn the source ranker (``localbt.generation.source_ranker``) from a knowledge base's own entries.

Every entry with a task line is a target; its candidates are what retrieval returns for its task,
the entry's own task left out (as ``--holdout`` leaves it out) and, unless ``all_entries``, every
entry of an evaluation task left out on both sides (``localbt.training.holdout``), so the
held-out measure never meets a ranker that saw its tasks. A candidate is as good as the share of
the target's actions (the verbs its steps start with) that the candidate's steps also do: what a
procedure does, not how its task line reads. An earlier label, the share of the target's step
words weighted by rarity (IDF), rewarded a procedure for naming the target's object (rare words)
more than for doing its work (common verbs), and taught the ranker to pick "Cut and serve a
wedding cake" for "Bake a cake" (docs/retrieval.md, "Source choice"). The weights minimize the
cross-entropy between the ranker's softmax over a target's candidates and a sharp softmax of
those labels (a listwise loss), by full-batch gradient descent from zero: no randomness, the
same file from the same KB.

Cost: one encoder pass per target (about 30 s for the shipped KB) and a few seconds of numpy.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

from localbt.errors import KBError, LocalBTError
from localbt.generation.source_ranker import (
    DEPTH,
    FEATURE_VERSION,
    FEATURES,
    Retrieved,
    SourceRanker,
    features,
    procedure_steps,
)
from localbt.taskspec import TaskSpec, parse_task
from localbt.text import step_parts
from localbt.training.holdout import held_out_ids
from localbt.tree import TaskTree

Item = TypeVar("Item")

#: Retrieval looks this much deeper than ``DEPTH``, so that left-out entries leave enough.
SLACK = 12
#: Folds of the cross-validated figure ``train_ranker`` reports (split by entry id).
FOLDS = 5


@dataclass(frozen=True)
class RankerSettings:
    """The fit's settings. ``sharpness``: the label softmax's temperature (small: learn to put
    the best candidate first); chosen, with ``l2``, by the cross-validated figure over the KB."""

    sharpness: float = 0.05
    l2: float = 1e-3
    #: ``SourceRanker.sure``: the cross-validated figure is 0.3182 with it, 0.3178 without (only
    #: 22 of 1,877 targets have a candidate that close once their own task is left out).
    sure: float = 0.85
    learning_rate: float = 0.5
    iterations: int = 800


@dataclass(frozen=True)
class Example:
    """One target entry: its candidates' feature rows and labels, in retrieval order."""

    target: str
    candidates: tuple[str, ...]
    rows: tuple[tuple[float, ...], ...]
    labels: tuple[float, ...]


def _spec(tree: TaskTree) -> TaskSpec | None:
    try:
        return parse_task(tree.task)
    except LocalBTError:
        return None  # an imported summary, not a task line: no target


def procedure_verbs(tree: TaskTree) -> frozenset[str]:
    """The actions a procedure does: the first word of each of its steps."""
    return frozenset(v for step in procedure_steps(tree) if (v := step_parts(step).verb))


def verb_coverage(target: frozenset[Item], candidate: frozenset[Item]) -> float:
    """Share of the target's step verbs that the candidate's steps use (0 for no verbs); any
    other items of a procedure are shared the same way."""
    return len(target & candidate) / len(target) if target else 0.0


def build_examples(
    retriever: Any, *, all_entries: bool = False
) -> tuple[list[Example], dict[str, str]]:
    """The training examples of ``retriever``'s KB, and the entries left out (id -> the
    evaluation task it is)."""
    kb = retriever.kb
    entries = list(kb)
    held = {} if all_entries else held_out_ids(entries)
    usable = [e for e in entries if e.id not in held]
    verbs = {e.id: procedure_verbs(e) for e in usable}
    keys = kb.task_keys
    targets = [(e, spec) for e in usable if (spec := _spec(e)) is not None and spec.key]
    found = retriever.search_many([s.core for _, s in targets], DEPTH + SLACK, normalize=False)
    examples: list[Example] = []
    for (entry, spec), hits in zip(targets, found):
        kept = [(i, s) for i, s in hits if i not in held and keys.get(i) != spec.key][:DEPTH]
        if len(kept) < 2:
            continue  # nothing to choose between
        views = retriever.view_scores(spec.core, [i for i, _ in kept])
        candidates = [Retrieved(kb.get(i), s, v) for (i, s), v in zip(kept, views)]
        rows = features(spec, candidates)
        labels = [verb_coverage(verbs[entry.id], verbs[i]) for i, _ in kept]
        examples.append(
            Example(
                entry.id, tuple(i for i, _ in kept), tuple(tuple(r) for r in rows), tuple(labels)
            )
        )
    return examples, held


def fit(
    examples: Sequence[Example], settings: RankerSettings
) -> tuple[list[float], list[float], list[float]]:
    """Weights, feature means and scales that minimize the listwise loss (see the module)."""
    import numpy as np

    if not examples:
        raise KBError("no training example: the knowledge base needs entries with task lines")
    d = len(FEATURES)
    x = np.zeros((len(examples), DEPTH, d))
    y = np.full((len(examples), DEPTH), -np.inf)
    mask = np.zeros((len(examples), DEPTH), dtype=bool)
    for k, ex in enumerate(examples):
        n = len(ex.rows)
        x[k, :n] = ex.rows
        y[k, :n] = ex.labels
        mask[k, :n] = True
    flat = x[mask]
    mean = flat.mean(axis=0)
    scale = flat.std(axis=0)
    scale[scale < 1e-9] = 1.0  # a constant feature: weight stays at zero anyway
    z = np.where(mask[..., None], (x - mean) / scale, 0.0)
    wanted = np.exp((y - y.max(axis=1, keepdims=True)) / settings.sharpness)
    wanted /= wanted.sum(axis=1, keepdims=True)
    w = np.zeros(d)
    for _ in range(settings.iterations):
        s = np.where(mask, z @ w, -np.inf)
        p = np.exp(s - s.max(axis=1, keepdims=True))
        p /= p.sum(axis=1, keepdims=True)
        grad = np.einsum("kjd,kj->d", z, p - wanted) / len(examples) + settings.l2 * w
        w -= settings.learning_rate * grad
    return (
        [round(float(v), 9) for v in w],
        [round(float(v), 9) for v in mean],
        [round(float(v), 9) for v in scale],
    )


def _fold(entry_id: str) -> int:
    return int(hashlib.sha256(entry_id.encode("utf-8")).hexdigest()[:8], 16) % FOLDS


def _chosen_label(ranker: SourceRanker, ex: Example) -> float:
    return ex.labels[ranker.order_rows(ex.rows)[0]]


def cross_validated(examples: Sequence[Example], settings: RankerSettings) -> dict[str, float]:
    """Mean label of retrieval's first, of the ranker's first (trained without the fold), and of
    the best candidate, over ``FOLDS`` folds split by entry id."""
    chosen: list[float] = []
    for fold in range(FOLDS):
        train = [e for e in examples if _fold(e.target) != fold]
        test = [e for e in examples if _fold(e.target) == fold]
        if not train or not test:
            continue
        weights, mean, scale = fit(train, settings)
        ranker = SourceRanker(tuple(weights), tuple(mean), tuple(scale), {}, settings.sure)
        chosen.extend(_chosen_label(ranker, e) for e in test)
    n = max(1, len(chosen))
    return {
        "retrieval_first": round(sum(e.labels[0] for e in examples) / max(1, len(examples)), 4),
        "ranker_first": round(sum(chosen) / n, 4),
        "best_candidate": round(sum(max(e.labels) for e in examples) / max(1, len(examples)), 4),
    }


def train_ranker(
    kb_dir: str | Path | None = None,
    *,
    all_entries: bool = False,
    settings: RankerSettings | None = None,
) -> SourceRanker:
    """A ranker trained on the KB in ``kb_dir`` (default: the shipped one); ``about`` records
    the KB hash, the encoder, the settings, the entries left out and the cross-validated figure."""
    from localbt.encoder import ENCODER_ID
    from localbt.kb.retrieve import get_retriever

    settings = settings or RankerSettings()
    retriever = get_retriever(kb_dir)
    examples, held = build_examples(retriever, all_entries=all_entries)
    weights, mean, scale = fit(examples, settings)
    about = {
        "kb_content_hash": retriever.kb.content_hash,
        "encoder": ENCODER_ID,
        "feature_version": FEATURE_VERSION,
        "settings": asdict(settings),
        "examples": len(examples),
        "held_out": sorted(held),
        "cross_validated": cross_validated(examples, settings),
    }
    return SourceRanker(tuple(weights), tuple(mean), tuple(scale), about, settings.sure)
