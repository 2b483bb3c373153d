"""Scale: "does the KB hold this task?" on N synthetic entries (default 100,000).

The pipeline asks it for every task (reuse, best-of-k's same-task source, holdout). A loaded
knowledge base computes each entry's task key once, on the first question
(``KnowledgeBase.task_keys``), so every question is a dict look-up
(``KnowledgeBase.entries_of``). Printed: the one-off key computation (per entry and in all),
the look-up (median and p99 over the queries), and,
for scale, the scan the look-up replaces: ``same_task`` of the target against every entry's
task text, which parses each one again (timed on ``--scan`` entries, then scaled to N).

Entry tasks are composed from verbs, objects and activities, half as "<Object> <activity>" and
half as "<Verb> <object>", each with a serial number so that every task is its own (objects that
read as nouns: "Filter 9 assembly" starts with a verb, so `task_key` keeps its order); a third
of the queries phrase an entry's task the other way round ("Bracket 17 assembly" is "Assemble
bracket 17"), a third name a held task as written, a third no task of the KB.

    .venv/bin/python scripts/bench_task_lookup.py [--n 100000] [--queries 2000] [--scan 5000]
"""

from __future__ import annotations

import argparse
import random
import statistics
import time
from pathlib import Path

from localbt.kb.store import KnowledgeBase
from localbt.taskspec import parse_task, same_task
from localbt.tree import TaskTree, three_layer

OBJECTS = (
    "bracket",
    "panel",
    "wheel",
    "shelf",
    "drawer",
    "motor",
    "cable",
    "hinge",
    "valve",
    "pallet",
    "battery",
    "gear",
    "crate",
    "spring",
    "board",
    "lamp",
    "tray",
)
ACTIVITIES = {
    "assembly": "Assemble",
    "inspection": "Inspect",
    "installation": "Install",
    "cleaning": "Clean",
    "repair": "Repair",
    "packing": "Pack",
}  # noun -> its verb
STEPS = [["Pick the part", "Place the part"], ["Fasten the part", "Check the part"]]


def task_of(i: int) -> tuple[str, str]:
    """Entry ``i``'s task as the KB writes it, and the same task phrased the other way."""
    obj = OBJECTS[i % len(OBJECTS)]
    noun = list(ACTIVITIES)[(i // len(OBJECTS)) % len(ACTIVITIES)]
    verb = ACTIVITIES[noun]
    noun_form, verb_form = f"{obj.capitalize()} {i} {noun}", f"{verb} {obj} {i}"
    return (noun_form, verb_form) if i % 2 == 0 else (verb_form, noun_form)


def synthetic_kb(n: int) -> tuple[KnowledgeBase, float]:
    """A KB of ``n`` entries, and the seconds the computation of its task keys took."""
    entries = {}
    for i in range(n):
        task = task_of(i)[0]
        entries[f"entry-{i:06d}"] = TaskTree(task, three_layer(task, STEPS), id=f"entry-{i:06d}")
    kb = KnowledgeBase(path=Path("<synthetic>"), entries=entries, files={}, content_hash="-")
    began = time.perf_counter()
    kb.entries_of(parse_task("Polish spoon 0"))  # the first question computes every key
    return kb, time.perf_counter() - began


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--queries", type=int, default=2000)
    parser.add_argument("--scan", type=int, default=5000, help="entries the scan is timed on")
    args = parser.parse_args()
    rng = random.Random(0)
    kb, load_s = synthetic_kb(args.n)
    texts = []
    for q in range(args.queries):
        i = rng.randrange(args.n)
        written, other = task_of(i)
        texts.append((other, written, f"Polish spoon {args.n + q}")[q % 3])
    specs = [parse_task(t) for t in texts]
    times, hits = [], 0
    for spec in specs:
        began = time.perf_counter()
        found = kb.entries_of(spec)
        times.append(time.perf_counter() - began)
        hits += bool(found)
    expected = sum(1 for q in range(args.queries) if q % 3 != 2)
    scan_entries = list(kb)[: args.scan]
    began = time.perf_counter()
    for tree in scan_entries:
        same_task(tree.task, specs[0].text)
    scan_s = (time.perf_counter() - began) / len(scan_entries) * args.n

    print(f"entries: {args.n}, queries: {args.queries} ({hits} held, expected {expected})")
    print(
        f"task keys, once (first question): {load_s:.2f} s in all, "
        f"{load_s / args.n * 1e6:.1f} us per entry"
    )
    print(
        f"entries_of (dict look-up): median {statistics.median(times) * 1e6:.2f} us, "
        f"p99 {percentile(times, 0.99) * 1e6:.2f} us"
    )
    print(
        f"the scan it replaces (same_task against every entry, timed on {len(scan_entries)}): "
        f"{scan_s:.2f} s per query"
    )
    if hits != expected:
        raise SystemExit(f"look-up found {hits} held tasks, expected {expected}")


if __name__ == "__main__":
    main()
