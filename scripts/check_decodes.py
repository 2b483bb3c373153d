#!/usr/bin/env python3
"""Real decodes with each packaged model: parse rate, determinism, repetition and source copying.

For every task (default: the 30 evaluation targets, localbt/data/eval_tasks.txt) and model, the
Phase-Step fragment is generated twice through ``generate_fragment`` (the program's own path:
prompt, grammar, decode, read-back) and checked: the answer must read back into a valid 3-layer
tree with no truncation (parse rate, must be 100%), and the second decode must give identical
bytes (determinism). Quality figures use ``localbt.metrics``: duplicate-step rate and
source-copy rate (near-identical steps, threshold 0.8).

``--penalties 0,0.2,0.5,0.2+ban`` decodes every task once per frequency penalty instead and
prints the effect on repetition and copying (``+ban``: the grammar also refuses the source's
steps word for word and the source's own nouns, ``GenerationSettings.ban_source_*``).

    .venv/bin/python scripts/check_decodes.py                      # both models, 30 tasks, x2
    .venv/bin/python scripts/check_decodes.py --models smollm2-135m --limit 10
    .venv/bin/python scripts/check_decodes.py --penalties 0,0.2,0.5,1.0 --limit 10
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from localbt.errors import LocalBTError  # noqa: E402
from localbt.generate import GenerationSettings, generate_fragment  # noqa: E402
from localbt.tree import validate  # noqa: E402


def read_tasks(path: Path) -> list[str]:
    tasks = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        tasks.append(line.split("\t")[-1].strip())
    return tasks


def one(decoder, task, source, settings):  # type: ignore[no-untyped-def]
    from localbt import metrics

    began = time.perf_counter()
    try:
        tree = generate_fragment(task, source, decoder, settings=settings)
        validate(tree.root)
        ok = not tree.extra.get("generation", {}).get("truncated", False)
    except LocalBTError as exc:
        return {"task": task, "ok": False, "error": str(exc), "seconds": time.perf_counter() - began}
    call = decoder.calls[-1]
    return {
        "task": task,
        "ok": ok,
        "output": call.output,
        "seconds": time.perf_counter() - began,
        "completion_tokens": call.completion_tokens,
        "steps": metrics.n_total(tree),
        "dup": metrics.duplicate_step_rate(tree),
        "copy": metrics.source_copy_rate(tree, source),
    }


def summarize(rows: list[dict]) -> dict:
    good = [r for r in rows if r["ok"]]
    tokens = sum(r.get("completion_tokens", 0) for r in good)
    secs = sum(r["seconds"] for r in good)
    return {
        "decodes": len(rows),
        "parse_rate": len(good) / len(rows) if rows else 0.0,
        "mean_steps": statistics.mean(r["steps"] for r in good) if good else 0.0,
        "duplicate_rate": statistics.mean(r["dup"] for r in good) if good else 0.0,
        "source_copy_rate": statistics.mean(r["copy"] for r in good) if good else 0.0,
        "mean_seconds": secs / len(good) if good else 0.0,
        "tokens_per_second": tokens / secs if secs else 0.0,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", default="gemma-3-270m,smollm2-135m")
    ap.add_argument("--tasks", type=Path, default=REPO / "localbt" / "data" / "eval_tasks.txt")
    ap.add_argument("--limit", type=int, default=None, help="first N tasks only")
    ap.add_argument("--source", default="wheel-assembly", help="KB id of the source tree")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--penalties", default=None, help="comma list of frequency penalties to compare")
    ap.add_argument("--json", type=Path, default=None, help="write every row here")
    args = ap.parse_args()

    from localbt.kb.store import load_kb
    from localbt.models import load_decoder

    tasks = read_tasks(args.tasks)[: args.limit]
    source = load_kb().get(args.source)
    report: dict = {}
    status = 0
    for name in args.models.split(","):
        decoder = load_decoder(name, threads=args.threads)
        base = GenerationSettings()
        if args.penalties:
            for variant in args.penalties.split(","):
                fp_text, _, flag = variant.partition("+")
                fp = float(fp_text)
                ban = flag == "ban"
                settings = replace(base, frequency_penalty=fp, ban_source_steps=ban, ban_source_words=ban)
                rows = [one(decoder, t, source, settings) for t in tasks]
                s = summarize(rows)
                report[f"{name}@{variant}"] = {"summary": s, "rows": rows}
                print(f"{name} frequency_penalty={fp}{' +ban' if ban else ''}: parse {s['parse_rate']:.0%}  "
                      f"dup {s['duplicate_rate']:.3f}  copy {s['source_copy_rate']:.3f}  "
                      f"steps {s['mean_steps']:.1f}  {s['mean_seconds']:.1f} s/decode", flush=True)
            continue
        rows, same = [], 0
        for i, task in enumerate(tasks, 1):
            a = one(decoder, task, source, base)
            b = one(decoder, task, source, base)
            a["deterministic"] = a.get("output") == b.get("output") and a["ok"] == b["ok"]
            same += a["deterministic"]
            rows += [a, b]
            print(f"  [{name} {i}/{len(tasks)}] ok={a['ok'] and b['ok']} same={a['deterministic']} "
                  f"{a['seconds']:.1f}s {task}", flush=True)
        s = summarize(rows)
        s["determinism"] = same / len(tasks) if tasks else 0.0
        report[name] = {"summary": s, "rows": rows}
        print(f"{name}: {s['decodes']} decodes, parse rate {s['parse_rate']:.0%}, same task twice "
              f"identical {s['determinism']:.0%}, dup {s['duplicate_rate']:.3f}, copy "
              f"{s['source_copy_rate']:.3f}, {s['mean_seconds']:.1f} s/decode, "
              f"{s['tokens_per_second']:.1f} tok/s", flush=True)
        if s["parse_rate"] < 1.0 or s["determinism"] < 1.0:
            status = 1
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return status


if __name__ == "__main__":
    sys.exit(main())
