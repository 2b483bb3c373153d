#!/usr/bin/env python3
"""Training speed by number format, and whether llama.cpp computes what transformers trained.

1. LoRA training tokens/s (forward, backward and optimizer step, as ``localbt train`` runs them)
   in float32 and in bfloat16 autocast, on the same pairs of the shipped KB, interleaved pair by
   pair so both see the same machine load; the first pair of each is a warm-up, not counted.
2. With ``--adapter``: the mean log-probability per answer token of the adapter's own training
   pairs (from its manifest), in llama.cpp (Q4_K_M base + GGUF adapter) and in transformers
   (float32 + the same LoRA weights read back from the file), with and without the adapter.

    .venv/bin/python scripts/bench_train.py --pairs 8
    .venv/bin/python scripts/bench_train.py --pairs 0 --adapter models/gemma-3-270m-kb.lora.gguf
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from localbt.kb.store import load_kb
from localbt.llm import presets
from localbt.training.base import LlamaTokenizer, TokenizedPair, load_trainable, with_lora
from localbt.training.pairs import training_pair
from localbt.training.settings import TrainSettings
from localbt.training.trainer import answer_loss


def kb_pairs(ids: list[tuple[str, str]], gguf: Path) -> list[TokenizedPair]:
    """(target, source) KB ids -> the tokenized pairs training would make of them."""
    kb = load_kb()
    tokenizer = LlamaTokenizer(gguf)
    found = [training_pair(kb.get(target), kb.get(source)) for target, source in ids]
    out = [tokenizer.pair(p.prompt, p.answer) for p in found if p is not None]
    tokenizer.close()
    return out


def trainable(gguf: Path, settings: TrainSettings) -> tuple[Any, Any]:
    import torch

    net, _ = with_lora(load_trainable(gguf, threads=settings.threads), settings)
    params = [p for p in net.parameters() if p.requires_grad]
    return net, torch.optim.AdamW(params, lr=settings.learning_rate)


def speed(gguf: Path, pairs: list[TokenizedPair], layers: int | None, threads: int) -> None:
    import torch

    torch.manual_seed(0)
    torch.use_deterministic_algorithms(True)
    runs = {}
    for precision in ("float32", "bfloat16"):
        settings = TrainSettings(layers=layers, threads=threads, precision=precision)
        runs[precision] = trainable(gguf, settings)
    seconds: dict[str, list[float]] = {p: [] for p in runs}
    tokens = 0
    for i, pair in enumerate(pairs):
        ids = torch.tensor(pair.ids)
        for precision, (net, optimizer) in runs.items():
            start = time.perf_counter()
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bfloat16"):
                loss = answer_loss(net, ids, pair.prompt_len)
            loss.backward()
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
            if i:
                seconds[precision].append(time.perf_counter() - start)
        if i:
            tokens += len(pair.ids)
    print(
        f"training, {len(pairs) - 1} pairs after one warm-up, {tokens} tokens, "
        f"top {layers or 'all'} layers, {threads} threads:"
    )
    for precision, spent in seconds.items():
        per_pair = statistics.median(spent)
        print(
            f"  {precision:9s} {tokens / sum(spent):6.1f} tokens/s   "
            f"(median {per_pair:.2f} s per pair)"
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak RSS of this process (both models): {rss:.0f} MB")


def agreement(gguf: Path, adapter: Path, count: int) -> None:
    from localbt.training.verify import (
        llama_answer_logprob,
        load_adapter_into,
        transformers_answer_logprob,
    )

    manifest = json.loads(adapter.with_suffix(".json").read_text())
    pairs = kb_pairs([tuple(p) for p in manifest["pairs"]["trained_on"][:count]], gguf)
    plain = load_trainable(gguf, threads=2)
    tuned = load_adapter_into(load_trainable(gguf, threads=2), adapter)
    print(f"answer log-probability per token, {len(pairs)} of the adapter's training pairs:")
    print("  pair   llama.cpp base  llama.cpp+adapter  transformers base  transformers+LoRA")
    for i, pair in enumerate(pairs):
        row = (
            llama_answer_logprob(gguf, None, pair),
            llama_answer_logprob(gguf, adapter, pair),
            transformers_answer_logprob(plain, pair),
            transformers_answer_logprob(tuned, pair),
        )
        print(f"  {i:4d}   " + "  ".join(f"{v:16.3f}" for v in row))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=None, help="base preset (default: the default model)")
    parser.add_argument("--pairs", type=int, default=8, help="pairs for the speed test (0: skip)")
    parser.add_argument("--layers", type=int, default=6, help="adapted layers from the top")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--adapter", type=Path, help="a .lora.gguf with its manifest beside it")
    parser.add_argument("--agreement-pairs", type=int, default=4)
    args = parser.parse_args(argv)
    gguf = presets.resolve(args.model).path
    if args.pairs:
        # Consecutive KB entries as targets, each with the next entry as its source: the speed
        # depends on the pairs' lengths only.
        entries = [e.id for e in load_kb()][: args.pairs + 2]
        ids = [(a, b) for a, b in zip(entries, entries[1:]) if a and b][: args.pairs + 1]
        speed(gguf, kb_pairs(ids, gguf), args.layers, args.threads)
    if args.adapter is not None:
        agreement(gguf, args.adapter, args.agreement_pairs)
    return 0


if __name__ == "__main__":
    sys.exit(main())
