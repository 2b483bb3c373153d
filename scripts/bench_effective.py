#!/usr/bin/env python3
"""Effective speed of the pipeline's LLM calls against plain llama-cpp-python, in one run.

For every job the default pipeline generates the tree; then every LLM call the job made is
replayed on a second ``llama_cpp.Llama`` loaded from the same GGUF file: the same prompt text,
plain ``create_completion`` (no grammar, no step guard), temperature 0, asked for exactly as many
tokens as the pipeline's call kept. Jobs and replays alternate, so both see the same machine load.

    effective rate = kept completion tokens / seconds of the pipeline's calls
    plain rate     = the same number of tokens / seconds of the plain calls
    ratio          = effective / plain (issue 16 goal: >= 0.9)

The pipeline's seconds include what a call does beyond decoding its kept tokens: steps the guard
refused and decoded again, the guard's encoder judgements, grammar rejections. Both sides keep
their own prompt-prefix reuse (llama-cpp-python's for the plain calls, localbt's for its own).

    .venv/bin/python scripts/bench_effective.py               # the 30 evaluation targets
    .venv/bin/python scripts/bench_effective.py --limit 10
    .venv/bin/python scripts/bench_effective.py --set guard_retries=0   # settings as localbt eval --set
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

from localbt.config import REPO_DIR
from localbt.evaluation.tasks import read_tasks
from localbt.generation.settings import settings_from_pairs
from localbt.pipeline import Pipeline

#: Context of the plain Llama: room for the longest Phase-Step prompt and answer.
PLAIN_CTX = 8192


def plain_llama(decoder: Any) -> Any:
    """A second Llama on the decoder's model file, with the same threads."""
    import llama_cpp

    return llama_cpp.Llama(
        model_path=str(decoder.path),
        n_threads=decoder.threads,
        n_threads_batch=decoder.threads,
        n_ctx=PLAIN_CTX,
        seed=0,
        verbose=False,
    )


def replay(llama: Any, decoder: Any, prompt: str, n_tokens: int) -> tuple[int, float]:
    """Plain create_completion of ``n_tokens`` tokens on ``prompt``: (tokens made, seconds)."""
    tokens = decoder.tokenize(prompt)
    start = time.perf_counter()
    out = llama.create_completion(
        prompt=tokens, max_tokens=n_tokens, temperature=0.0, top_k=0, top_p=1.0, min_p=0.0, seed=0
    )
    return int(out["usage"]["completion_tokens"]), time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default=str(REPO_DIR / "localbt" / "data" / "eval_tasks.txt"))
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a generation setting, as `localbt eval --set` takes it (repeatable)",
    )
    args = ap.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    pipe = Pipeline(settings=settings_from_pairs(args.settings))
    decoder = pipe.decoder
    llama = plain_llama(decoder)
    kept = pipe_seconds = plain_tokens = plain_seconds = 0.0
    refused = refused_tokens = calls = 0
    per_call_ratio: list[float] = []
    for target in read_tasks(args.tasks)[: args.limit]:
        result = pipe.generate(target.task)
        job_kept = job_pipe = job_plain = 0.0
        for call in result.calls:
            if call.completion_tokens < 1:
                continue
            made, seconds = replay(llama, decoder, call.prompt, call.completion_tokens)
            kept += call.completion_tokens
            pipe_seconds += call.seconds
            plain_tokens += made
            plain_seconds += seconds
            refused += len(call.refused)
            refused_tokens += call.refused_tokens
            calls += 1
            job_kept += call.completion_tokens
            job_pipe += call.seconds
            job_plain += seconds
            per_call_ratio.append((call.completion_tokens / call.seconds) / (made / seconds))
        if job_pipe:
            print(
                f"{target.task}: {len(result.calls)} call(s), {job_kept:.0f} kept tokens, "
                f"pipeline {job_kept / job_pipe:.1f} tok/s, plain {job_kept / job_plain:.1f} tok/s",
                flush=True,
            )
        else:
            print(f"{target.task}: no LLM call", flush=True)
    if not calls:
        print("no LLM calls were made")
        return 1
    effective, plain = kept / pipe_seconds, plain_tokens / plain_seconds
    print()
    print(
        f"model {decoder.model_id}, {decoder.threads} threads; {calls} calls, {kept:.0f} kept "
        f"tokens, {refused} refused steps ({refused_tokens} tokens decoded for them)"
    )
    print(f"pipeline: {kept:.0f} tokens in {pipe_seconds:.1f} s = {effective:.1f} tokens/s")
    print(
        f"plain create_completion: {plain_tokens:.0f} tokens in {plain_seconds:.1f} s = "
        f"{plain:.1f} tokens/s"
    )
    print(
        f"ratio effective/plain: {effective / plain:.2f} (per call: median "
        f"{statistics.median(per_call_ratio):.2f}, min {min(per_call_ratio):.2f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
