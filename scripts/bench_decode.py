#!/usr/bin/env python3
"""Tokens/s of one Phase-Step prompt, side by side: free text, grammar through create_completion,
grammar through localbt's fast path (localbt.llm.fastdecode), per packaged model.

Why side by side in one run: the machine's load changes from minute to minute; the three paths are
interleaved within each repeat so that they see the same load, and the medians are compared.
Seconds are per call (prompt evaluation included, as in calls.jsonl); the free-text call decodes
exactly as many tokens as the constrained answer so both carry the same prompt cost.

    .venv/bin/python scripts/bench_decode.py                 # both packaged models, 2 threads
    .venv/bin/python scripts/bench_decode.py --model smollm2-135m --repeat 5
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

from localbt.generation.grammar import GrammarSpec, build_gbnf, max_tokens
from localbt.generation.prompts import CHAT_INSTRUCTION, phase_step_prompt
from localbt.kb.store import load_kb
from localbt.llm.base import Sampling
from localbt.llm.fastdecode import greedy_decode
from localbt.llm.presets import load_decoder

#: The decoder's own repetition settings (the paper's frequency penalty 0.2).
PENALTIES = Sampling().to_json()
PACKAGED = ("gemma-3-270m", "smollm2-135m")


def prompt_tokens(decoder: Any, text: str) -> list[int]:
    """The tokens localbt's decoder sends (chat models get their template around the prompt)."""
    return list(decoder.tokenize(decoder.format_prompt(text)))


def via_create_completion(llama: Any, tokens: list[int], grammar: str | None,
                          max_tokens: int) -> tuple[int, str, float]:
    from llama_cpp import LlamaGrammar

    llama.reset()
    start = time.perf_counter()
    compiled = LlamaGrammar.from_string(grammar, verbose=False) if grammar else None
    out = llama.create_completion(prompt=tokens, max_tokens=max_tokens, temperature=0.0,
                                  top_p=1.0, min_p=0.0, typical_p=1.0, top_k=0, seed=0,
                                  grammar=compiled, **PENALTIES)
    seconds = time.perf_counter() - start
    return int(out["usage"]["completion_tokens"]), out["choices"][0]["text"], seconds


def via_fast(llama: Any, tokens: list[int], grammar: str | None,
             max_tokens: int) -> tuple[int, str, float]:
    llama.reset()
    start = time.perf_counter()
    out, text, _ = greedy_decode(llama, tokens, grammar, max_tokens, [], **PENALTIES)
    return len(out), text, time.perf_counter() - start


def bench_model(name: str, threads: int, repeat: int, target: str) -> dict[str, Any]:
    decoder = load_decoder(name, threads=threads)
    llama = decoder._llama  # the raw llama_cpp.Llama: both paths decode on the same one
    source = load_kb().get("wheel-assembly")
    instruction = CHAT_INSTRUCTION if decoder.prompt_style == "chat" else None
    text = phase_step_prompt(source, target, instruction=instruction)
    tokens = prompt_tokens(decoder, text)
    spec = GrammarSpec(phases=(3, 4), steps=(2, 4))
    grammar = build_gbnf(spec)
    budget = max_tokens(spec)

    # Warm-up (page the weights in, first-call allocations), not timed.
    via_fast(llama, tokens, grammar, 8)
    rates: dict[str, list[float]] = {"free": [], "grammar": [], "fast": [], "fast-free": []}
    identical = True
    n_out = 0
    for _ in range(repeat):
        n_cc, text_cc, s_cc = via_create_completion(llama, tokens, grammar, budget)
        n_fast, text_fast, s_fast = via_fast(llama, tokens, grammar, budget)
        n_free, text_free, s_free = via_create_completion(llama, tokens, None, n_cc)
        n_ff, text_ff, s_ff = via_fast(llama, tokens, None, n_cc)
        identical &= (n_cc, text_cc) == (n_fast, text_fast) and (n_free, text_free) == (n_ff, text_ff)
        rates["grammar"].append(n_cc / s_cc)
        rates["fast"].append(n_fast / s_fast)
        rates["free"].append(n_free / s_free)
        rates["fast-free"].append(n_ff / s_ff)
        n_out = n_cc
    med = {k: statistics.median(v) for k, v in rates.items()}
    return {
        "model": decoder.model_id, "prompt_tokens": len(tokens), "completion_tokens": n_out,
        "free": med["free"], "grammar": med["grammar"], "fast": med["fast"],
        "fast_free": med["fast-free"], "ratio": med["fast"] / med["free"],
        "identical": identical,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", action="append", help="preset name or GGUF path (repeatable; "
                        "default: every packaged model)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--target", default="Desktop assembly", help="target task of the prompt")
    args = parser.parse_args(argv)
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    import llama_cpp

    print(f"llama-cpp-python {llama_cpp.__version__}, {args.threads} threads, "
          f"median of {args.repeat}; tokens/s per call (prompt evaluation included)")
    header = (f"{'model':<14} {'prompt':>6} {'out':>4} {'free':>7} {'grammar':>8} "
              f"{'fast':>7} {'fast-free':>9} {'fast/free':>9} {'identical':>9}")
    print(header)
    failed = False
    for name in args.model or PACKAGED:
        r = bench_model(name, args.threads, args.repeat, args.target)
        failed |= not r["identical"]
        print(f"{r['model']:<14} {r['prompt_tokens']:>6} {r['completion_tokens']:>4} "
              f"{r['free']:>7.1f} {r['grammar']:>8.1f} {r['fast']:>7.1f} "
              f"{r['fast_free']:>9.1f} {r['ratio']:>9.2f} {'yes' if r['identical'] else 'NO':>9}",
              flush=True)
    print("free: create_completion without grammar; grammar: create_completion(grammar=...); "
          "fast: localbt.llm.fastdecode with the grammar; fast-free: fast path without grammar.")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
