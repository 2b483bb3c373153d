#!/usr/bin/env python3
"""Which label should the source ranker learn? Train it on each candidate label, compare.

The ranker (``localbt.generation.source_ranker``) learns from the knowledge base's own entries
which retrieved procedure is the better source; what "better" means is the label. This trains
one ranker per label variant on the same targets (evaluation tasks left out, as ``localbt
train-ranker`` leaves them out), with or without the product features, and reports the concept
coverage of each ranker's first procedure copied verbatim, each reference task's own entry held
out (as ``scripts/content_ceiling.py --ranking learned --k 1`` does for the shipped ranker).

    .venv/bin/python scripts/ranker_labels.py            # about 2 minutes

Figures: docs/retrieval.md, "The label decides what the ranker learns".
"""

from __future__ import annotations

import math
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

from localbt.evaluation.concepts import read_concepts
from localbt.generation.source_ranker import (
    FEATURES,
    SourceRanker,
    procedure_steps,
    procedure_words,
)
from localbt.kb.retrieve import get_retriever
from localbt.text import step_parts
from localbt.training.ranker import (
    Example,
    RankerSettings,
    build_examples,
    fit,
    procedure_verbs,
    verb_coverage,
)
from localbt.tree import TaskTree

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
from content_ceiling import neighbour_coverages  # noqa: E402  (the script's held-out logic)

#: The features without the products (the first ranker's set).
BASE_FEATURES = FEATURES.index("rank") + 1

Label = Callable[[str, str], float]


def idf(sets: dict[str, frozenset[str]]) -> dict[str, float]:
    """log(N / (1 + entries using it)) for every item of ``sets``."""
    counts: dict[str, int] = {}
    for items in sets.values():
        for item in items:
            counts[item] = counts.get(item, 0) + 1
    return {w: math.log(len(sets) / (1 + c)) for w, c in counts.items()}


def weighted_share(target: frozenset[str], candidate: frozenset[str], w: dict[str, float]) -> float:
    total = sum(w.get(x, 0.0) for x in target)
    return sum(w.get(x, 0.0) for x in target & candidate) / total if total > 0 else 0.0


def step_pairs(tree: TaskTree) -> frozenset[tuple[str, str]]:
    """(verb, object word) of every step: "Tape the box shut" -> (tape, box), (tape, shut)."""
    out = set()
    for step in procedure_steps(tree):
        parts = step_parts(step)
        out.update((parts.verb, word) for word in parts.object)
    return frozenset(out)


def labels(entries: list[TaskTree]) -> dict[str, Label]:
    words = {e.id: procedure_words(e) for e in entries}
    verbs = {e.id: procedure_verbs(e) for e in entries}
    pairs = {e.id: step_pairs(e) for e in entries}
    word_idf, verb_idf = idf(words), idf(verbs)

    return {
        "IDF-weighted step words": lambda t, c: weighted_share(words[t], words[c], word_idf),
        "(verb, object word) pairs": lambda t, c: verb_coverage(pairs[t], pairs[c]),
        "step verbs": lambda t, c: verb_coverage(verbs[t], verbs[c]),
        "half verbs, half IDF words": lambda t, c: (
            0.5 * verb_coverage(verbs[t], verbs[c])
            + 0.5 * weighted_share(words[t], words[c], word_idf)
        ),
        "IDF-weighted step verbs": lambda t, c: weighted_share(verbs[t], verbs[c], verb_idf),
    }


def first_coverage(ranker: SourceRanker, concept_file: str | None) -> list[float]:
    """Concept coverage of the ranker's first source, verbatim, own entry held out."""
    return [
        neighbour_coverages(task, 1, None, "learned", ranker)[0][1]
        for task in read_concepts(concept_file)
    ]


def main() -> int:
    retriever = get_retriever(None)
    examples, held = build_examples(retriever)
    entries = [e for e in retriever.kb if e.id not in held]
    settings = RankerSettings()
    general = str(REPO / "localbt" / "data" / "concepts-general.tsv")
    print("| label | features | dev 35 | all 45 | general 30 |")
    print("|---|---|---:|---:|---:|")
    for name, label in labels(entries).items():
        for width in (BASE_FEATURES, len(FEATURES)):
            relabelled = [
                Example(
                    e.target,
                    e.candidates,
                    tuple(tuple(r[:width]) + (0.0,) * (len(FEATURES) - width) for r in e.rows),
                    tuple(label(e.target, c) for c in e.candidates),
                )
                for e in examples
            ]
            # Zero columns (the products, for the 11-signal rows) keep their zero weights.
            weights, mean, scale = fit(relabelled, settings)
            ranker = SourceRanker(tuple(weights), tuple(mean), tuple(scale), {}, settings.sure)
            dev = first_coverage(ranker, None)
            gen = first_coverage(ranker, general)
            print(
                f"| {name} | {width} | {statistics.mean(dev[:35]):.3f} | "
                f"{statistics.mean(dev):.3f} | {statistics.mean(gen):.3f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
