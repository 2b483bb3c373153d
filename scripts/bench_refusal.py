"""What one refusal of the step guard costs, against decoding the refused tokens again.

Decodes one short Phase-Step answer with the packaged model through ``greedy_decode`` twice:
with a guard that refuses nothing, then with one that refuses the answer's first step once.
Every llama.cpp call of the loop is counted and timed in process CPU time
(``time.process_time``; run with ``--threads 1`` so that it is one thread's work, which a loaded
machine hardly changes): forward-pass tokens (``Llama.eval``), one-token grammar checks and
full-vocabulary grammar passes (``GreedySampler``), the rewind itself. Then one encoder
judgement (``stepguard.affinity_judge``): first call, a new step, the same step again.

    .venv/bin/python scripts/bench_refusal.py [--model gemma-3-270m] [--threads 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from localbt.encoder import get_encoder
from localbt.generation.answer import read_answer
from localbt.generation.grammar import GrammarSpec, build_gbnf
from localbt.generation.prompts import phase_step_prompt
from localbt.generation.stepguard import StepGuard, affinity_judge
from localbt.kb.store import load_kb
from localbt.llm import fastdecode
from localbt.llm.presets import load_decoder
from localbt.llm.rollback import Rollback
from localbt.llm.sampler import GreedySampler

PENALTIES = {"frequency_penalty": 0.2, "presence_penalty": 0.0, "repeat_penalty": 1.0}
COST: dict[str, list[float]] = defaultdict(list)  # what -> CPU seconds of each call
TOKENS: dict[str, int] = defaultdict(int)  # forward-pass tokens, by phase
_after_rewind = [False]


def _timed(owner: Any, name: str, key: str, count: Callable[..., int] | None = None) -> None:
    """Wrap ``owner.name`` so that every call adds its CPU seconds to ``COST[key]``."""
    inner = getattr(owner, name, None)
    if inner is None:  # an older version of the loop
        return

    def wrapper(*args: Any, **kw: Any) -> Any:
        c0 = time.process_time()
        try:
            return inner(*args, **kw)
        finally:
            COST[key].append(time.process_time() - c0)
            if count is not None:
                TOKENS[key] += count(*args, **kw)

    setattr(owner, name, wrapper)


class OneRefusal:
    """A guard that refuses the finished step lines in ``steps``, once each."""

    def __init__(self, steps: set[str]) -> None:
        self.steps, self.retries, self._cp = set(steps), 3, StepGuard()

    def checkpoint(self, text: str) -> bool:
        return self._cp.checkpoint(text)

    def refuse(self, text: str) -> bool:
        step = text.rstrip("\n").rsplit("\n", 1)[-1].split(". ", 1)[-1].rstrip(";.")
        if step in self.steps:
            self.steps.discard(step)
            return True
        return False


def decode(llama: Any, tokens: list[int], grammar: str, guard: Any) -> tuple[str, dict, dict]:
    """One answer from an empty cache: (text, stats, CPU seconds and counts by call)."""
    COST.clear()
    TOKENS.clear()
    llama.reset()
    stats: dict[str, int] = {}
    c0 = time.process_time()
    out, text, _ = fastdecode.greedy_decode(
        llama, tokens, grammar, 96, [], stats=stats, guard=guard, **PENALTIES
    )
    total = time.process_time() - c0
    cost = {k: (len(v), sum(v)) for k, v in COST.items()}
    cost["total"] = (1, total)
    cost["eval tokens"] = (TOKENS["eval"], 0.0)
    cost["prompt eval"] = (1, COST["eval"][0])
    stats["kept"] = len(out)
    return text, stats, cost


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="gemma-3-270m")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()

    decoder = load_decoder(args.model, threads=args.threads)
    llama = decoder._llama
    kb = load_kb()
    source = kb.get("wheel-assembly")
    prompt = phase_step_prompt(source, "Desktop assembly")
    tokens = list(decoder.tokenize(decoder.format_prompt(prompt)))
    grammar = build_gbnf(GrammarSpec.exact(2, (2, 3), max_step_words=6))

    _timed(type(llama), "eval", "eval", lambda self, toks: len(toks))
    _timed(GreedySampler, "_grammar_allows", "one-token grammar check")
    _timed(GreedySampler, "_masked_argmax", "full-vocabulary grammar pass")
    _timed(GreedySampler, "_next_allowed", "next-best tokens asked one at a time")
    _timed(GreedySampler, "choose", "choose")
    _timed(Rollback, "rewind", "rewind (KV drop, sampler restore)")

    decode(llama, tokens, grammar, None)  # warm-up: grammar parsed, pages mapped
    plain, s1, c1 = decode(llama, tokens, grammar, OneRefusal(set()))
    first = read_answer(plain)[0][0][0]
    refused, s2, c2 = decode(llama, tokens, grammar, OneRefusal({first}))
    print(
        f"model {args.model}, {args.threads} thread(s), prompt {len(tokens)} tokens; "
        f"refused step: {first!r}"
    )
    print(f"{'':38s} {'no refusal':>16s} {'one refusal':>16s}")
    print(f"{'':38s} {'calls':>6s} {'cpu ms':>9s} {'calls':>6s} {'cpu ms':>9s}")
    for key in (
        "total",
        "eval",
        "eval tokens",
        "choose",
        "one-token grammar check",
        "full-vocabulary grammar pass",
        "next-best tokens asked one at a time",
        "rewind (KV drop, sampler restore)",
    ):
        a, b = c1.get(key, (0, 0.0)), c2.get(key, (0, 0.0))
        print(f"{key:38s} {a[0]:6d} {a[1] * 1000:9.1f} {b[0]:6d} {b[1] * 1000:9.1f}")
    print(
        f"sampled tokens {s1['sampled']} -> {s2['sampled']}, prompt evaluated "
        f"{s1['prompt_evaluated']} -> {s2['prompt_evaluated']}, refused {s2['refused']}"
    )

    decoded = c1["eval tokens"][0] - s1["prompt_evaluated"]
    per_token = (c1["total"][1] - c1["prompt eval"][1]) / max(1, s1["sampled"])
    line = (s2["sampled"] - s2["kept"]) - (s1["sampled"] - s1["kept"])  # tokens thrown away
    # every sampled token but the last is evaluated once; anything beyond is a re-evaluation
    extra_evals = c2["eval tokens"][0] - s2["prompt_evaluated"] - (s2["sampled"] - 1)
    print(
        f"one decoded token (no refusal): {per_token * 1000:.1f} ms CPU "
        f"({decoded} forward-pass tokens after the prompt for {s1['sampled']} sampled)"
    )
    print(
        f"one refusal: {extra_evals} token(s) evaluated again besides the new line, "
        f"{c2.get('full-vocabulary grammar pass', (0, 0))[0] - c1.get('full-vocabulary grammar pass', (0, 0))[0]:+d}"
        f" full-vocabulary grammar pass(es), rewind "
        f"{c2.get('rewind (KV drop, sampler restore)', (0, 0.0))[1] * 1000:.2f} ms; "
        f"the refused line was ~{line} tokens = ~{line * per_token * 1000:.0f} ms to decode again"
    )
    if c1.get("full-vocabulary grammar pass", (0, 0))[0]:
        n, t = c1["full-vocabulary grammar pass"]
        print(f"one grammar rejection (full-vocabulary pass): {t / n * 1000:.2f} ms CPU")
    if c1.get("next-best tokens asked one at a time", (0, 0))[0]:
        n, t = c1["next-best tokens asked one at a time"]
        print(f"one grammar rejection (next-best tokens asked): {t / n * 1000:.2f} ms CPU")
    n, t = c1["one-token grammar check"]
    print(f"one one-token grammar check: {t / n * 1000:.3f} ms CPU")
    print(f"the refused answer differs from the plain one: {plain != refused}")

    calls = [0]
    enc = get_encoder()
    inner = enc.encode

    def counting(texts: Any, *a: Any, **kw: Any) -> Any:
        calls[0] += 1
        return inner(texts, *a, **kw)

    enc.encode = counting  # type: ignore[method-assign]
    judge = affinity_judge("Desktop assembly", source.task, lambda: enc)
    for label, step in (
        ("first judgement (anchors encoded)", "Place the monitor on the desk"),
        ("a new step", "Connect the keyboard cable"),
        ("another new step", "Plug the mouse into the tower"),
        ("a third new step", "Screw the legs onto the desk top"),
        ("the same step again", "Connect the keyboard cable"),
    ):
        calls[0] = 0
        c0 = time.process_time()
        judge(step)
        print(
            f"encoder judgement, {label}: {(time.process_time() - c0) * 1000:.1f} ms CPU, "
            f"{calls[0]} encode call(s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
