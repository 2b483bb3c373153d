"""Do llama.cpp's answers depend on its thread count? Same prompts, 1 and 2 threads, compared.

For each thread count, in a fresh process: load the default model, run the Phase-Step decode of
a few tasks with a KB source (the real prompt, grammar and step guard), and record each answer
and a sha256 of the logits after the prompt. Prints whether answers and logits are identical
and the seconds per decode. ``--workers N`` (issue 26) gives each worker ``threads // N``
threads, so its output identity with a plain run rests on this measurement.

    .venv/bin/python scripts/bench_threads.py               # 5 tasks, threads 1 and 2
    .venv/bin/python scripts/bench_threads.py --tasks 10 --threads 1 2 4
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TASKS = [
    "Desktop assembly",
    "Make tea with a kettle",
    "Pack shoes into boxes",
    "Load the dishwasher",
    "Change a car tyre",
    "Sort screws into bins",
    "Water the plants",
    "Assemble a bookshelf",
    "Serve a glass of water",
    "Clear the table",
]


def _child(threads: int, tasks: int) -> dict[str, object]:
    from localbt.generation.fragment import decode_answer
    from localbt.generation.request import spec_for
    from localbt.kb.store import load_kb
    from localbt.llm.llama_internals import LlamaInternals
    from localbt.llm.presets import load_decoder
    from localbt.taskspec import parse_task

    decoder = load_decoder(None, threads=threads)
    kb = load_kb(None)
    source = kb.get("wheel-assembly")
    rows = []
    for task in TASKS[:tasks]:
        began = time.monotonic()
        spec = spec_for(parse_task(task), source)
        answer = decode_answer(decoder, source, task, spec)
        seconds = time.monotonic() - began
        logits = LlamaInternals(decoder._llama).logits()  # noqa: SLF001 - measurement only
        rows.append(
            {
                "task": task,
                "answer": "\n".join("; ".join(p) for p in answer.phases),
                "output": decoder.calls[-1].output,
                "last_logits_sha256": hashlib.sha256(logits.tobytes()).hexdigest(),
                "seconds": round(seconds, 2),
            }
        )
    return {"threads": threads, "rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=5)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        print(json.dumps(_child(args.child, args.tasks)))
        return
    runs = []
    for threads in args.threads:
        done = subprocess.run(
            [sys.executable, __file__, "--child", str(threads), "--tasks", str(args.tasks)],
            capture_output=True,
            text=True,
            cwd=REPO,
            check=True,
        )
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    base = runs[0]
    for run in runs:
        seconds = [r["seconds"] for r in run["rows"]]
        print(
            f"threads {run['threads']}: {sum(seconds) / len(seconds):.2f} s per decode "
            f"(max {max(seconds):.2f})"
        )
    for run in runs[1:]:
        same_out = sum(a["output"] == b["output"] for a, b in zip(base["rows"], run["rows"]))
        same_logits = sum(
            a["last_logits_sha256"] == b["last_logits_sha256"]
            for a, b in zip(base["rows"], run["rows"])
        )
        n = len(base["rows"])
        print(
            f"threads {base['threads']} vs {run['threads']}: identical outputs {same_out}/{n}, "
            f"bit-identical last logits {same_logits}/{n}"
        )
        for a, b in zip(base["rows"], run["rows"]):
            if a["output"] != b["output"]:
                print(f"  differs: {a['task']!r}: {a['answer']!r} vs {b['answer']!r}")


if __name__ == "__main__":
    main()
