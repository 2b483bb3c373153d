"""Fitting the primitive-test threshold and verb encoding on the shipped labeled verbs.

The paper's threshold (0.5) belongs to the Universal Sentence Encoder; our encoder scores near
synonyms lower, so the threshold is fitted again: for each encoding, the threshold that
maximizes F1 on training folds is scored on the held-out fold (stratified k-fold, fixed fold
assignment, so the figures are reproducible). ``scripts/construct_report.py`` writes them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from localbt.config import DEFAULT_VERBS
from localbt.construction.grounding import similarities


@dataclass(frozen=True)
class Scores:
    precision: float
    recall: float
    f1: float
    tp: int
    fp: int
    fn: int
    tn: int


@dataclass(frozen=True)
class EncodingResult:
    encoding: str
    cv: Scores  # held-out predictions of all folds pooled
    threshold: float  # fitted on all rows
    full: Scores  # all rows at that threshold
    paper: Scores  # all rows at the paper's 0.5


def score(pred: Sequence[bool], gold: Sequence[bool]) -> Scores:
    tp = sum(p and g for p, g in zip(pred, gold))
    fp = sum(p and not g for p, g in zip(pred, gold))
    fn = sum(g and not p for p, g in zip(pred, gold))
    tn = len(gold) - tp - fp - fn
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return Scores(round(precision, 4), round(recall, 4), round(f1, 4), tp, fp, fn, tn)


def best_threshold(values: Sequence[float], gold: Sequence[bool]) -> float:
    """The threshold (a midpoint between neighbouring scores) with the highest F1; ties go
    to the lower threshold, which favours recall (a missed primitive costs an extra call)."""
    ordered = sorted(set(values))
    cands = [ordered[0] - 1e-6] + [(a + b) / 2 for a, b in zip(ordered, ordered[1:])]
    best, best_f1 = cands[0], -1.0
    for t in cands:
        f1 = score([v >= t for v in values], gold).f1
        if f1 > best_f1:
            best, best_f1 = t, f1
    return round(best, 4)


def folds(gold: Sequence[bool], k: int) -> list[int]:
    """Stratified fold index per row: positives and negatives dealt round-robin in file order."""
    out = [0] * len(gold)
    counters = {True: 0, False: 0}
    for i, g in enumerate(gold):
        out[i] = counters[g] % k
        counters[g] += 1
    return out


def verb_scores(verbs: Sequence[str], capability: tuple[str, ...], encoding: str) -> list[float]:
    """Best angular similarity of each verb to the capability list (head in L scores 1)."""

    sims = similarities(list(verbs), capability, encoding).max(axis=1)
    out = []
    for v, s in zip(verbs, sims):
        head = v.split(" ", 1)[0]
        out.append(1.0 if v in capability or head in capability else float(s))
    return out


def calibrate(
    rows: Sequence[tuple[str, bool]],
    encoding: str,
    *,
    capability: tuple[str, ...] = DEFAULT_VERBS,
    k: int = 5,
) -> EncodingResult:
    verbs = [v for v, _ in rows]
    gold = [g for _, g in rows]
    values = verb_scores(verbs, capability, encoding)
    fold_of = folds(gold, k)
    pred = [False] * len(rows)
    for f in range(k):
        train = [i for i in range(len(rows)) if fold_of[i] != f]
        t = best_threshold([values[i] for i in train], [gold[i] for i in train])
        for i in range(len(rows)):
            if fold_of[i] == f:
                pred[i] = values[i] >= t
    threshold = best_threshold(values, gold)
    return EncodingResult(
        encoding=encoding,
        cv=score(pred, gold),
        threshold=threshold,
        full=score([v >= threshold for v in values], gold),
        paper=score([v >= 0.5 for v in values], gold),
    )
