"""Prompt-prefix reuse: prompt tokens evaluated and seconds, with and without (issue 26, item 3).

The decoder keeps the KV cache of the prompt prefix a call shares with the previous call
(``localbt.llm.llama``). Two workloads, each run by a decoder that reuses and one that starts
every call from an empty cache, one after the other in this process, default model and
settings, the tasks' own KB entries held out (``Pipeline(holdout=True)``):

- ``as listed``: the concept-coverage tasks in file order (their sources mostly differ, so only
  the prompt's first words are shared);
- ``variants``: each task asked twice in a row, in 3 and then in 4 phases (same source, so the
  whole prompt up to the target's line is shared: a batch of variants of one job);
- ``whole jobs``: the complete trees of the tasks as listed (``localbt run``'s work: the
  Phase-Step call and the expansion calls of the non-primitive steps, all prompted with the
  same source).

Prints, per workload and decoder, the calls, the prompt tokens sent and evaluated, the wall
seconds, and whether every output is byte-identical between the two decoders (exit 1 if not).
Needs a quiet machine: about 12 minutes with the defaults.

    .venv/bin/python scripts/bench_prefix.py
    .venv/bin/python scripts/bench_prefix.py --tasks 5
    .venv/bin/python scripts/bench_prefix.py --cuts 3    # how cutting a prompt changes logits
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from localbt.evaluation.concepts import read_concepts
from localbt.formats.treejson import dumps
from localbt.llm import presets
from localbt.llm.llama import LlamaDecoder
from localbt.pipeline import Pipeline

#: A task outside the measured lists, run once per decoder before the timing starts.
WARM_UP = "Sweep the garage floor"


def _run(
    decoder: LlamaDecoder, tasks: list[str], whole: bool
) -> tuple[list[str], float, int, int, int]:
    """The fragments (``whole``: the complete trees) of ``tasks`` as JSON, the seconds they
    took, the calls made, the prompt tokens sent and evaluated."""
    pipeline = Pipeline(decoder=decoder, holdout=True)
    sent, evaluated = decoder.prompt_tokens_sent, decoder.prompt_tokens_evaluated
    out: list[str] = []
    seconds = 0.0
    calls = 0
    for task in tasks:
        began = time.perf_counter()
        if whole:
            result = pipeline.generate(task)
            out.append(dumps(result.tree))
            calls += len(result.calls)
        else:
            found = pipeline.fragment(task)
            out.append(dumps(found.fragment))
            calls += len(found.calls)
        seconds += time.perf_counter() - began
        pipeline.forget_calls()
    return (
        out,
        seconds,
        calls,
        decoder.prompt_tokens_sent - sent,
        decoder.prompt_tokens_evaluated - evaluated,
    )


def count_cuts(decoder: LlamaDecoder, prompts: list[str]) -> None:
    """For each prompt: at how many of its places a cut into two batches changes the logits of
    its last token, against the prompt evaluated in one batch (why the decoder's cut is a
    function of the prompt alone)."""
    import numpy as np

    from localbt.llm.llama_internals import LlamaInternals

    llama = decoder._llama  # noqa: SLF001 - a measurement of the backend itself
    internals = LlamaInternals(llama)
    print("| prompt tokens | cuts | cuts that change the last logits | largest change |")
    print("|---:|---:|---:|---:|")
    for prompt in prompts:
        tokens = decoder.tokenize(decoder.format_prompt(prompt))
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
    parser.add_argument(
        "--cuts",
        type=int,
        default=0,
        metavar="N",
        help="instead: cut the Phase-Step prompts of the first N tasks at every place (slow)",
    )
    args = parser.parse_args()
    tasks = [c.task for c in read_concepts()][: args.tasks]
    if args.cuts:
        decoder = presets.load_decoder(None)
        pipeline = Pipeline(decoder=decoder, holdout=True)
        prompts = []
        for task in [c.task for c in read_concepts()][: args.cuts]:
            prompts.append(pipeline.fragment(task).calls[0].prompt)
            pipeline.forget_calls()
        decoder.set_adapter(False)  # the base model's logits
        count_cuts(decoder, prompts)
        return 0
    workloads = {
        "as listed": (tasks, False),
        "variants": ([f"{t} in {n} phases" for t in tasks for n in (3, 4)], False),
        "whole jobs": (tasks, True),
    }
    model = presets.resolve(None)
    decoders: dict[str, Any] = {
        "reuse": presets.load_decoder(None),
        "empty cache": LlamaDecoder(
            model.path,
            model_id=model.name,
            prompt_style=model.prompting,
            adapter=model.adapter,
            reuse_prefix=False,
        ),
    }
    for decoder in decoders.values():  # the encoder, the ranker and the model warm, untimed
        _run(decoder, [WARM_UP], whole=True)
    print(f"model {model.name}; {len(tasks)} tasks, held out")
    print(
        "| workload | decoder | jobs | calls | prompt tokens sent | evaluated | seconds | s/job |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    same = True
    for label, (jobs, whole) in workloads.items():
        answers = {}
        for name, decoder in decoders.items():
            out, seconds, calls, sent, evaluated = _run(decoder, jobs, whole)
            answers[name] = out
            print(
                f"| {label} | {name} | {len(jobs)} | {calls} | {sent} | {evaluated} |"
                f" {seconds:.1f} | {seconds / len(jobs):.2f} |"
            )
        identical = answers["reuse"] == answers["empty cache"]
        same = same and identical
        print(f"| {label} | byte-identical output | {'yes' if identical else 'NO'} | | | | | |")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
