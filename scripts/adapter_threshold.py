"""Where the trained adapter should decode: concept coverage for each ``adapter_below`` value.

Under ``GenerationSettings.adapter_below`` = t a task's tree is the base model's tree when its
source's retrieval similarity is at least t, and the adapter's tree otherwise; both models are
deterministic, so two ``localbt eval`` runs (one with ``--set adapter_below=none`` on the
adapted model, one on the base model) give every threshold's figure exactly, task by task,
without decoding again. Prints one row per threshold: mean concept coverage of the first
``--first`` tasks and of all tasks in each pair of results, and how many tasks went to the base
model.

    .venv/bin/localbt eval --holdout --prompts auto --determinism 0 --models gemma-3-270m \\
        --concepts localbt/data/concepts.tsv --out /tmp/base
    .venv/bin/localbt eval --holdout --prompts auto --determinism 0 --set adapter_below=none \\
        --concepts localbt/data/concepts.tsv --out /tmp/tuned
    .venv/bin/python scripts/adapter_threshold.py /tmp/base/results.json /tmp/tuned/results.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

THRESHOLDS = (0.0, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.9, 1.01)


def _trees(path: Path) -> dict[str, dict[str, Any]]:
    return {t["task"]: t for t in json.loads(path.read_text(encoding="utf-8"))["trees"]}


def coverage_at(
    base: dict[str, dict[str, Any]], tuned: dict[str, dict[str, Any]], threshold: float
) -> tuple[list[float], int]:
    """Per-task concept coverage (in ``base``'s order) under ``adapter_below`` = ``threshold``,
    and the number of tasks the base model answers."""
    out: list[float] = []
    to_base = 0
    for task, tree in base.items():
        score = tree["source"]["score"]
        keep = score is not None and score >= threshold
        to_base += keep
        out.append((tree if keep else tuned[task])["measures"]["concept_coverage"])
    return out, to_base


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pairs", nargs="+", type=Path, help="BASE.json TUNED.json [BASE TUNED ...]")
    parser.add_argument("--first", type=int, default=35, help="also the mean of the first N tasks")
    args = parser.parse_args()
    if len(args.pairs) % 2:
        parser.error("results come in pairs: base model, then adapter")
    runs = [(_trees(b), _trees(t)) for b, t in zip(args.pairs[::2], args.pairs[1::2])]
    for base, tuned in runs:
        if set(base) != set(tuned):
            print("adapter_threshold: the two runs hold other tasks", file=sys.stderr)
            return 1
        if any(base[t]["source"]["id"] != tuned[t]["source"]["id"] for t in base):
            print("adapter_threshold: the two runs chose other sources", file=sys.stderr)
            return 1
    heads = []
    for (base, _), path in zip(runs, args.pairs[::2]):
        if len(base) > args.first:
            heads.append(f"{path.parent.name} first {args.first}")
        heads.append(f"{path.parent.name} all {len(base)}")
    print("| adapter_below | " + " | ".join(heads) + " | to the base model |")
    print("|---:|" + "---:|" * len(heads) + "---|")
    for threshold in THRESHOLDS:
        cells: list[str] = []
        counts: list[str] = []
        for base, tuned in runs:
            values, to_base = coverage_at(base, tuned, threshold)
            if len(values) > args.first:
                cells.append(f"{statistics.mean(values[: args.first]):.3f}")
            cells.append(f"{statistics.mean(values):.3f}")
            counts.append(f"{to_base}/{len(values)}")
        print(f"| {threshold:.2f} | " + " | ".join(cells) + f" | {', '.join(counts)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
