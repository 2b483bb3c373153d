#!/usr/bin/env python3
"""Can the packaged model itself tell which retrieved procedure fits a task? A measured probe.

For every reference task (its own entry held out), the learned ranker's first ``--k``
candidates are scored with the 270M model's log-probabilities, three ways, and the best-scoring
candidate's procedure is copied verbatim and measured with concept coverage:

* ``reverse``: log P(the target task line | the candidate's procedure, "The task these
  procedures carry out: ") - the same target tokens for every candidate, so comparable as sums;
* ``pmi_mean`` / ``pmi_sum``: log P(procedure | "Task: <target>") - log P(procedure | "Task: a
  task"), per token mean and sum: how much knowing the target raises the procedure's likelihood.

    .venv/bin/python scripts/source_judge.py --k 4                 # about 15 min on 2 cores
    .venv/bin/python scripts/source_judge.py --k 4 --concepts localbt/data/concepts-general.tsv

Figures: docs/retrieval.md, "The model as a judge does not help" (it did not: no scorer beat
the ranker's own first choice, and each costs about 19 s a task).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))

from content_ceiling import held_out_candidates  # noqa: E402

from localbt.evaluation.concepts import coverage, read_concepts  # noqa: E402
from localbt.generation.prompts import one_line, render_phases, source_phases  # noqa: E402

SCORERS = ("ranker", "reverse", "pmi_mean", "pmi_sum", "oracle")


class TokenScorer:
    """Per-token log-probabilities of a continuation after a prefix, from the packaged GGUF."""

    def __init__(self) -> None:
        import llama_cpp

        from localbt.llm import presets
        from localbt.llm.llama import _quiet_stderr

        with _quiet_stderr():
            self.llm = llama_cpp.Llama(
                model_path=str(presets.resolve(None).path),
                n_ctx=1024,
                n_threads=2,
                logits_all=True,
                verbose=False,
            )

    def logprobs(self, prefix: str, continuation: str) -> list[float]:
        import numpy as np

        def tokens(text: str) -> list[int]:
            return list(self.llm.tokenize(text.encode("utf-8"), add_bos=False, special=False))

        head = [self.llm.token_bos(), *tokens(prefix)]
        tail = tokens(continuation)
        ids = head + tail
        self.llm.reset()
        self.llm.eval(ids)
        rows = np.asarray(self.llm.scores[len(head) - 1 : len(ids) - 1], dtype=np.float64)
        top = rows.max(axis=1, keepdims=True)
        log_z = top[:, 0] + np.log(np.exp(rows - top).sum(axis=1))
        return list(rows[np.arange(len(tail)), tail] - log_z)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--concepts", help="reference tasks (default: localbt/data/concepts.tsv)")
    ap.add_argument("--k", type=int, default=4, help="candidates scored per task")
    ap.add_argument("--first", type=int, default=35, help="also report the first N tasks (dev)")
    args = ap.parse_args(argv)
    scorer = TokenScorer()
    chosen: dict[str, list[float]] = {name: [] for name in SCORERS}
    began = time.monotonic()
    tasks = read_concepts(args.concepts)
    for task in tasks:
        candidates = held_out_candidates(task, args.k, None, "learned")
        covered = [coverage(tree, task.concepts) for tree in candidates]
        scores: dict[str, list[float]] = {"reverse": [], "pmi_mean": [], "pmi_sum": []}
        for tree in candidates:
            steps = render_phases(source_phases(tree.root))
            scores["reverse"].append(
                sum(
                    scorer.logprobs(
                        f"Procedures:\n{steps}The task these procedures carry out: ",
                        one_line(task.task),
                    )
                )
            )
            given = scorer.logprobs(f"Task: {one_line(task.task)}\nProcedures:\n", steps)
            plain = scorer.logprobs("Task: a task\nProcedures:\n", steps)
            gain = [a - b for a, b in zip(given, plain)]
            scores["pmi_mean"].append(sum(gain) / len(gain))
            scores["pmi_sum"].append(sum(gain))
        chosen["ranker"].append(covered[0])
        chosen["oracle"].append(max(covered))
        for name, values in scores.items():
            chosen[name].append(covered[values.index(max(values))])
    n = min(args.first, len(tasks))
    print(
        f"| first procedure chosen by (of the ranker's first {args.k}) | first {n} | all {len(tasks)} |"
    )
    print("|---|---:|---:|")
    for name in SCORERS:
        values = chosen[name]
        print(f"| {name} | {statistics.mean(values[:n]):.3f} | {statistics.mean(values):.3f} |")
    print(f"{time.monotonic() - began:.0f} s, {len(tasks)} tasks")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
