#!/usr/bin/env python3
"""Trees per minute for a 30-job batch: localbt's decode path against a naive loop that calls
``create_completion(grammar=...)`` once per prompt. The outputs must be the same, or it fails.

Two modes:

* ``--mode calls`` (default): the LLM calls of a batch, driven here. Per job, a Phase-Step
  fragment prompt (source tree by the job's domain) and then ``--expand`` expansion prompts
  ("<step> in 1 phase", same source part) for the first steps of the decoded fragment, as the
  recursive construction issues them. The naive loop runs create_completion on one ``Llama``
  (with llama-cpp-python's own prompt-prefix reuse); the fast loop runs
  ``localbt.llm.fastdecode.greedy_decode`` on the same ``Llama`` (check-first grammar sampling
  and the same prefix reuse). Every answer text is compared.
* ``--mode run``: the whole program, ``localbt run JOBS --out DIR`` twice, with
  ``LOCALBT_DECODE=llama`` (create_completion) and without (the fast path); every ``tree.json``
  is compared byte for byte.

    .venv/bin/python scripts/bench_batch.py                       # calls mode, gemma-3-270m
    .venv/bin/python scripts/bench_batch.py --model smollm2-135m --jobs 10
    .venv/bin/python scripts/bench_batch.py --mode run
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from localbt.config import REPO_DIR
from localbt.formats.phasestep import parse
from localbt.generation.grammar import GrammarSpec, build_gbnf, max_tokens
from localbt.generation.prompts import CHAT_INSTRUCTION, expansion_target, phase_step_prompt
from localbt.kb.store import load_kb
from localbt.llm.base import Sampling
from localbt.llm.fastdecode import greedy_decode
from localbt.llm.presets import load_decoder

#: 30 targets shaped like the paper's evaluation set: 15 assembly, 5 logistics packaging,
#: 5 kitchen cooking, 5 household cleaning; each with the KB source its domain suggests.
JOBS: tuple[tuple[str, str], ...] = tuple(
    [(t, "wheel-assembly") for t in (
        "Desktop assembly", "Bicycle assembly", "Chair assembly", "Table assembly",
        "Laptop assembly", "Drone assembly", "Bookshelf assembly", "Lamp assembly",
        "Gearbox assembly", "Engine assembly", "Toy car assembly", "Smartphone assembly",
        "Keyboard assembly", "Speaker assembly", "Robot arm assembly")]
    + [(t, "shipping-box-packing") for t in (
        "Pack online orders into shipping boxes", "Palletize cartons", "Pack fruit into crates",
        "Pack books into boxes", "Wrap a gift")]
    + [(t, "coffee-making") for t in (
        "Make coffee with coffee machine", "Make tea", "Fry an egg", "Cook pasta",
        "Make a sandwich")]
    + [(t, "table-cleaning") for t in (
        "Clean the kitchen table", "Mop the floor", "Clean the windows", "Wash the dishes",
        "Vacuum the living room")]
)

#: The decoder's own repetition settings (the paper's frequency penalty 0.2).
PENALTIES = Sampling().to_json()


def _naive(llama: Any, tokens: list[int], grammar: str, max_tokens: int) -> str:
    from llama_cpp import LlamaGrammar

    out = llama.create_completion(prompt=tokens, max_tokens=max_tokens, temperature=0.0,
                                  top_p=1.0, min_p=0.0, typical_p=1.0, top_k=0, seed=0,
                                  grammar=LlamaGrammar.from_string(grammar, verbose=False),
                                  **PENALTIES)
    return str(out["choices"][0]["text"])


def _fast(llama: Any, tokens: list[int], grammar: str, max_tokens: int) -> str:
    return greedy_decode(llama, tokens, grammar, max_tokens, [], **PENALTIES)[1]


def run_calls(model: str, threads: int, n_jobs: int, expand: int) -> int:
    decoder = load_decoder(model, threads=threads)
    llama = decoder._llama  # the raw llama_cpp.Llama: both loops decode on the same one

    def prompt_tokens(text: str) -> list[int]:
        """The tokens localbt's decoder sends (chat models get their template around it)."""
        return list(decoder.tokenize(decoder.format_prompt(text)))

    kb = load_kb()
    instruction = CHAT_INSTRUCTION if decoder.prompt_style == "chat" else None
    frag_spec = GrammarSpec(phases=(2, 4), steps=(2, 4), max_step_words=10)
    exp_spec = GrammarSpec.exact(1, (2, 4), max_step_words=10)
    grammars = {"fragment": build_gbnf(frag_spec), "expansion": build_gbnf(exp_spec)}
    budgets = {"fragment": max_tokens(frag_spec), "expansion": max_tokens(exp_spec)}
    jobs = JOBS[:n_jobs]

    def batch(decode: Any) -> tuple[list[str], float, int]:
        texts: list[str] = []
        n_calls = 0
        llama.reset()
        start = time.perf_counter()
        for target, source_id in jobs:
            source = kb.get(source_id)
            prompt = phase_step_prompt(source, target, instruction=instruction)
            tokens = prompt_tokens(prompt)
            text = decode(llama, tokens, grammars["fragment"], budgets["fragment"])
            texts.append(text)
            n_calls += 1
            try:
                steps = [s for phase in parse(text) for s in phase][:expand]
            except Exception:  # noqa: BLE001 - a cut answer: no expansion for this job
                steps = []
            for step in steps:
                prompt = phase_step_prompt(source, expansion_target(step), instruction=instruction)
                tokens = prompt_tokens(prompt)
                texts.append(decode(llama, tokens, grammars["expansion"], budgets["expansion"]))
                n_calls += 1
        return texts, time.perf_counter() - start, n_calls

    # Warm-up: page the weights in.
    _fast(llama, prompt_tokens("Phase 1."), grammars["expansion"], 4)
    naive_texts, naive_s, calls = batch(_naive)
    fast_texts, fast_s, _ = batch(_fast)
    same = naive_texts == fast_texts
    print(f"{decoder.model_id}, {threads} threads, {len(jobs)} jobs, {calls} calls "
          f"(fragment + up to {expand} expansions each)")
    print(f"  naive create_completion(grammar=...): {naive_s:8.1f} s  "
          f"{len(jobs) / naive_s * 60:6.2f} trees/min")
    print(f"  localbt fast path                   : {fast_s:8.1f} s  "
          f"{len(jobs) / fast_s * 60:6.2f} trees/min")
    print(f"  speed-up {naive_s / fast_s:.2f}x; outputs identical: {'yes' if same else 'NO'}")
    if not same:
        for i, (a, b) in enumerate(zip(naive_texts, fast_texts)):
            if a != b:
                print(f"  first difference at call {i}: {a!r} != {b!r}")
                break
    return 0 if same else 1


def run_program(
    model: str, threads: int, n_jobs: int, jobs_file: Path | None, decoders: tuple[str, ...] = ("naive", "fast")
) -> int:
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp:
        root = Path(tmp)
        if jobs_file is None:
            jobs_file = root / "jobs.txt"
            jobs_file.write_text("".join(t + "\n" for t, _ in JOBS[:n_jobs]), encoding="utf-8")
        n = sum(1 for line in jobs_file.read_text(encoding="utf-8").splitlines()
                if line.strip() and not line.lstrip().startswith("#"))
        times: dict[str, float] = {}
        for label, env_value in (("naive", "llama"), ("fast", "auto")):
            if label not in decoders:
                continue
            env = dict(os.environ, LOCALBT_DECODE=env_value, HF_HUB_OFFLINE="1")
            out = root / label
            cmd = [sys.executable, "-m", "localbt", "run", str(jobs_file), "--out", str(out),
                   "--model", model, "--threads", str(threads)]
            start = time.perf_counter()
            proc = subprocess.run(cmd, cwd=REPO_DIR, env=env, capture_output=True, text=True)
            times[label] = time.perf_counter() - start
            if proc.returncode not in (0, 1):
                print(proc.stderr[-2000:], file=sys.stderr)
                return 2
        if len(times) == 1:
            (label, seconds), = times.items()
            print(f"localbt run, {model}, {threads} threads, {n} jobs (process start and model load included)")
            print(f"  {label:<5}: {seconds:8.1f} s  {n / seconds * 60:6.2f} trees/min")
            return 0
        a = {p.relative_to(root / "naive"): p.read_bytes() for p in (root / "naive").rglob("tree.json")}
        b = {p.relative_to(root / "fast"): p.read_bytes() for p in (root / "fast").rglob("tree.json")}
        same = bool(a) and a == b
        print(f"localbt run, {model}, {threads} threads, {n} jobs (process start and model load included)")
        for label in ("naive", "fast"):
            print(f"  {label:<5}: {times[label]:8.1f} s  {n / times[label] * 60:6.2f} trees/min")
        print(f"  speed-up {times['naive'] / times['fast']:.2f}x; {len(a)} tree.json files "
              f"identical: {'yes' if same else 'NO'}")
        return 0 if same else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mode", choices=("calls", "run"), default="calls")
    parser.add_argument("--model", default="gemma-3-270m")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--jobs", type=int, default=30, help="how many of the 30 jobs (1..30)")
    parser.add_argument("--expand", type=int, default=2, help="expansion calls per job (calls mode)")
    parser.add_argument("--jobs-file", type=Path, default=None, help="jobs file (run mode)")
    parser.add_argument("--decoders", default="naive,fast",
                        help="run mode: which decode paths to time (naive, fast or both)")
    args = parser.parse_args(argv)
    if not 1 <= args.jobs <= len(JOBS):
        parser.error(f"--jobs must be 1..{len(JOBS)}")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    if args.mode == "run":
        return run_program(args.model, args.threads, args.jobs, args.jobs_file,
                           tuple(d.strip() for d in args.decoders.split(",")))
    return run_calls(args.model, args.threads, args.jobs, args.expand)


if __name__ == "__main__":
    sys.exit(main())
