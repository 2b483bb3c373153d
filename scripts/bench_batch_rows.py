#!/usr/bin/env python3
"""Can a guess of several tokens be checked in one batch without changing a single logit?

Speculative decoding ("prompt lookup": guess the next tokens from text already seen, evaluate
them in one batch, keep them while the greedy choice agrees) changes no output only if the
logits of a token evaluated inside a batch are the bits of the same token evaluated alone. This
script measures both halves on the packaged models, with llama-cpp-python's public API only:

* the time of one ``Llama.eval`` of 1, 2, 4, 8, 12, 16 tokens after the same prefix;
* the logits of 12 tokens evaluated one by one against the same 12 evaluated in one batch
  (``logits_all=True``): how many rows are bit-identical, and the largest difference.

    .venv/bin/python scripts/bench_batch_rows.py                 # both presets, 2 threads
    .venv/bin/python scripts/bench_batch_rows.py --models gemma-3-270m

Figures and what follows from them: docs/benchmarks.md, "What a refusal costs and what it buys".
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from localbt import config
from localbt.llm import presets

TEXT = (
    "Phase 1.\nStep 1. Fill the water tank with water;\nStep 2. Place a filter in the basket;\n"
    "Step 3. Add ground coffee to the filter.\nPhase 2.\nStep 1. Place the cup under the spout;\n"
)
PREFIX = 20  # tokens evaluated before the measured ones
ROWS = 12  # tokens compared one by one against one batch
SIZES = (1, 2, 4, 8, 12, 16)


def measure(name: str, threads: int, repeat: int) -> None:
    import llama_cpp
    import numpy as np

    model = presets.resolve(name)
    llama = llama_cpp.Llama(
        model_path=str(model.path),
        n_ctx=256,
        n_batch=64,
        n_threads=threads,
        n_threads_batch=threads,
        logits_all=True,
        seed=0,
        verbose=False,
    )
    tokens = llama.tokenize(TEXT.encode("utf-8"), add_bos=True)
    if len(tokens) < PREFIX + max(ROWS, *SIZES):
        raise SystemExit(f"{name}: the sample text is too short ({len(tokens)} tokens)")
    head, tail = tokens[:PREFIX], tokens[PREFIX:]
    for size in SIZES:
        times = []
        for _ in range(repeat):
            llama.reset()
            llama.eval(head)
            start = time.perf_counter()
            llama.eval(tail[:size])
            times.append(time.perf_counter() - start)
        if size == 1:
            one = statistics.median(times)
        t = statistics.median(times)
        print(f"{name}: eval of {size:2d} token(s) {t * 1000:6.1f} ms ({t / one:.2f}x one token)")
    llama.reset()
    llama.eval(head)
    single = []
    for token in tail[:ROWS]:
        llama.eval([token])
        single.append(np.array(llama.scores[llama.n_tokens - 1], copy=True))
    llama.reset()
    llama.eval(head)
    llama.eval(tail[:ROWS])
    batch = [np.array(llama.scores[PREFIX + i], copy=True) for i in range(ROWS)]
    diffs = [float(np.max(np.abs(a - b))) for a, b in zip(single, batch)]
    same = sum(d == 0.0 for d in diffs)
    print(f"{name}: {same} of {ROWS} rows bit-identical, largest |difference| {max(diffs):.4f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="gemma-3-270m,smollm2-135m")
    ap.add_argument("--threads", type=int, default=config.threads())
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    for name in (m.strip() for m in args.models.split(",") if m.strip()):
        measure(name, args.threads, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
