"""Prompt-prefix reuse (issue 26, item 3): what it could save, and why the decoder does not do it.

A job's Phase-Step call and its expansion calls are all prompted with the same source procedure,
and so are jobs adapted from the same source: keeping that prefix's KV cache between calls
would save its evaluation. Two measurements, on the default model and settings, the tasks' own
KB entries held out:

- default: the complete trees of the first ``--tasks`` concept tasks (``localbt run``'s work).
  For every call, its prompt is evaluated again alone and timed; prints per job the calls, the
  seconds of the calls, the seconds their prompts take to evaluate, and the part of that a
  kept source prefix would have spared (the prompt up to its last blank line, for every call
  after the job's first). That is the most reuse could save.
- ``--cuts N``: the Phase-Step prompts of the first N tasks, each evaluated whole and then cut
  into two batches at every place: at how many places the cut changes the logits of the last
  token. A kept prefix is a cut, so reuse changes answers unless every prompt is always cut at
  the same place; that protocol was built and measured (branch ``prefix-two-batch``,
  docs/benchmarks.md, "Prompt-prefix reuse").

Needs a quiet machine: a few minutes with the defaults.

    .venv/bin/python scripts/bench_prefix.py --tasks 10
    .venv/bin/python scripts/bench_prefix.py --cuts 3
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from localbt.evaluation.concepts import read_concepts
from localbt.llm import presets
from localbt.llm.llama_internals import LlamaInternals
from localbt.pipeline import Pipeline


def _tokens(decoder: Any, prompt: str) -> list[int]:
    return list(decoder.tokenize(decoder.format_prompt(prompt)))


def _source_part(decoder: Any, prompt: str) -> int:
    """Tokens of ``prompt`` up to its last blank line (the source procedure), 0 if none."""
    cut = prompt.rfind("\n\n")
    return len(_tokens(decoder, prompt[: cut + 2])) if cut > 0 else 0


def _eval_seconds(decoder: Any, tokens: list[int]) -> float:
    llama = decoder._llama  # a measurement of the backend itself
    llama.reset()
    began = time.perf_counter()
    llama.eval(tokens)
    return time.perf_counter() - began


def prompt_share(tasks: list[str]) -> None:
    decoder = presets.load_decoder(None)
    pipeline = Pipeline(decoder=decoder, holdout=True)
    pipeline.generate("Sweep the garage floor")  # warm: encoder, ranker, model
    pipeline.forget_calls()
    print("| task | calls | call seconds | prompt evaluation s | of it, a kept source prefix |")
    print("|---|---:|---:|---:|---:|")
    totals = [0.0, 0.0, 0.0]
    for task in tasks:
        result = pipeline.generate(task)
        pipeline.forget_calls()
        calls = list(result.calls)
        decode = sum(c.seconds for c in calls)
        prompt = spared = 0.0
        for n, call in enumerate(calls):
            decoder.set_adapter(bool(call.adapter))  # the weights the call ran with
            tokens = _tokens(decoder, call.prompt)
            prompt += _eval_seconds(decoder, tokens)
            if n > 0:
                spared += _eval_seconds(decoder, tokens[: _source_part(decoder, call.prompt)])
        totals = [totals[0] + decode, totals[1] + prompt, totals[2] + spared]
        print(f"| {task} | {len(calls)} | {decode:.1f} | {prompt:.2f} | {spared:.2f} |")
    decode, prompt, spared = totals
    print(
        f"| all {len(tasks)} | | {decode:.1f} | {prompt:.2f} ({prompt / decode:.1%}) |"
        f" {spared:.2f} ({spared / decode:.1%}) |"
    )


def count_cuts(tasks: list[str]) -> None:
    """Each task's Phase-Step prompt cut at every place: how many cuts change the last logits."""
    import numpy as np

    decoder = presets.load_decoder(None)
    pipeline = Pipeline(decoder=decoder, holdout=True)
    prompts = []
    for task in tasks:
        prompts.append(pipeline.fragment(task).calls[0].prompt)
        pipeline.forget_calls()
    decoder.set_adapter(False)  # the base model's logits
    llama = decoder._llama  # a measurement of the backend itself
    internals = LlamaInternals(llama)
    print("| prompt tokens | cuts | cuts that change the last logits | largest change |")
    print("|---:|---:|---:|---:|")
    for prompt in prompts:
        tokens = _tokens(decoder, prompt)
        llama.reset()
        llama.eval(tokens)
        whole = internals.logits().copy()
        changed, largest = 0, 0.0
        for cut in range(1, len(tokens)):
            llama.reset()
            llama.eval(tokens[:cut])
            llama.eval(tokens[cut:])
            diff = float(np.abs(internals.logits() - whole).max())
            changed += diff > 0
            largest = max(largest, diff)
        print(f"| {len(tokens)} | {len(tokens) - 1} | {changed} | {largest:.3f} |")
    llama.reset()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=10, help="first N concept tasks (default 10)")
    parser.add_argument("--cuts", type=int, default=0, metavar="N", help="the cut count instead")
    args = parser.parse_args()
    tasks = [c.task for c in read_concepts()]
    if args.cuts:
        count_cuts(tasks[: args.cuts])
    else:
        prompt_share(tasks[: args.tasks])
    return 0


if __name__ == "__main__":
    sys.exit(main())
