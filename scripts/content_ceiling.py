#!/usr/bin/env python3
"""How much of a task's content do the knowledge base's nearest procedures hold?

For every reference task of a concepts file, the task's own entry left out (as ``localbt eval
--holdout`` does), this copies retrieval's top procedures verbatim and measures their concept
coverage: retrieval's first (or, ``--ranking learned``, the learned source ranker's first, as
the pipeline adapts it), and the best of the first k chosen with the answer key (an
oracle no program has). A generated tree adapts one retrieved procedure; a small model adds
little the source does not say, so these figures bound what source choice and adaptation can
reach with this knowledge base, without running a model (seconds, not minutes).

    .venv/bin/python scripts/content_ceiling.py                  # shipped reference set
    .venv/bin/python scripts/content_ceiling.py --concepts FILE --k 1 3 10 --per-task

Figures: docs/evaluation.md, "What the knowledge base holds for a held-out task".
"""

from __future__ import annotations

import argparse
import statistics
import sys

from localbt.errors import LocalBTError
from localbt.evaluation.concepts import ConceptTask, coverage, read_concepts
from localbt.generation.source_ranker import DEPTH, SourceRanker
from localbt.kb.retrieve import get_retriever
from localbt.pipeline import ranked_sources
from localbt.taskspec import parse_task, same_task
from localbt.tree import TaskTree

#: Retrieval looks this much deeper than the largest k, so that held-out entries leave enough.
SLACK = 8


def held_out_candidates(
    task: ConceptTask,
    depth: int,
    kb_dir: str | None,
    ranking: str = "retrieval",
    ranker: SourceRanker | None = None,
) -> list[TaskTree]:
    """The ``depth`` best KB entries for ``task`` other than its own, in retrieval's order or
    (``ranking="learned"``) in the pipeline's learned order (``ranker``, default the shipped one)."""
    retriever = get_retriever(kb_dir)
    spec = parse_task(task.task)
    hits = retriever.search(spec.core, max(depth, DEPTH) + SLACK, normalize=False)
    found = [(retriever.kb.get(i), s) for i, s in hits]
    found = [(t, s) for t, s in found if not same_task(t.task, task.task)]
    if ranking == "learned":
        found = ranked_sources(retriever, spec, found, ranker)
    return [t for t, _ in found[:depth]]


def neighbour_coverages(
    task: ConceptTask,
    depth: int,
    kb_dir: str | None,
    ranking: str = "retrieval",
    ranker: SourceRanker | None = None,
) -> list[tuple[str, float]]:
    """(KB task, coverage of its procedure) for ``held_out_candidates``."""
    return [
        (t.task, coverage(t, task.concepts))
        for t in held_out_candidates(task, depth, kb_dir, ranking, ranker)
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--concepts", help="reference tasks (default: localbt/data/concepts.tsv)")
    ap.add_argument("--kb", help="knowledge-base folder (default: the packaged kb/)")
    ap.add_argument("--k", type=int, nargs="+", default=[3, 10, 30], help="oracle depths")
    ap.add_argument("--first", type=int, default=35, help="also report the first N tasks (dev)")
    ap.add_argument("--per-task", action="store_true", help="one line per task")
    ap.add_argument(
        "--ranking",
        choices=("retrieval", "learned"),
        default="retrieval",
        help="order of the candidates: retrieval's, or the learned source ranker's",
    )
    args = ap.parse_args(argv)
    if min(args.k) < 1:
        print("content_ceiling: --k must be at least 1", file=sys.stderr)
        return 2
    try:
        tasks = read_concepts(args.concepts)
        depth = max(args.k)
        table = [neighbour_coverages(t, depth, args.kb, args.ranking) for t in tasks]
    except LocalBTError as exc:
        print(f"content_ceiling: {exc}", file=sys.stderr)
        return 1
    if args.per_task:
        for task, rows in zip(tasks, table):
            best = max(rows, key=lambda r: r[1], default=("-", 0.0))
            first = rows[0] if rows else ("-", 0.0)
            print(
                f"{task.task[:40]:40} first {first[1]:.2f} ({first[0][:30]}) "
                f"best of {depth} {best[1]:.2f} ({best[0][:30]})"
            )
    groups = [(f"first {args.first}", table[: args.first]), (f"all {len(table)}", table)]
    print(
        f"| verbatim procedure, own entry held out ({args.ranking} order) | "
        + " | ".join(g for g, _ in groups)
        + " |"
    )
    print("|---|" + "---:|" * len(groups))
    print(
        (
            "| retrieval's first | "
            if args.ranking == "retrieval"
            else "| the learned ranker's first | "
        )
        + " | ".join(
            f"{statistics.mean(r[0][1] if r else 0.0 for r in rows):.3f}" for _, rows in groups
        )
        + " |"
    )
    for k in args.k:
        cells = [
            f"{statistics.mean(max((c for _, c in r[:k]), default=0.0) for r in rows):.3f}"
            for _, rows in groups
        ]
        print(f"| best of the first {k}, chosen with the answer key | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
