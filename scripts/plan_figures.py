"""The physical-check figures of docs/construction.md over every knowledge-base procedure.

    PYTHONPATH=$PWD nice -n 19 .venv/bin/python scripts/plan_figures.py [--limit N] [--kb DIR]

Every KB procedure is grounded with the default palette and no LLM: its steps are bound to
skills and composite verbs decomposed by the palette (``construct`` with the ``verbs`` strategy
and a decoder that refuses every call, so a step the palette cannot ground stays a neutral
leaf). Each tree is then checked (``plan_check.check``), repaired, checked again, and ticked in
the stateful stub world (``formats.world``) in BehaviorTree.CPP and in py_trees, raw and
repaired. Prints violations per tree before and after repair, the changes, the share of trees
ticking to SUCCESS (naming every repaired tree that does not), and asserts that a tree without
violations comes back as the same object and that a re-check of a repaired tree finds exactly
the violations repair reported as left.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter
from pathlib import Path

from localbt.construction.construct import construct
from localbt.construction.palette import default_palette
from localbt.construction.plan_check import check, repair
from localbt.errors import DecodeError, LocalBTError
from localbt.formats.world import world_tick
from localbt.kb.store import load_kb
from localbt.llm.fake import FakeDecoder
from localbt.tree import walk


def _refuse(prompt: str) -> str:
    raise DecodeError("no LLM in this measure")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--kb", type=Path, default=None)
    args = ap.parse_args(argv)
    palette = default_palette()
    entries = list(load_kb(args.kb))[: args.limit]
    decoder = FakeDecoder(_refuse)
    before: list[int] = []
    after: list[int] = []
    changes: Counter[str] = Counter()
    missing: Counter[str] = Counter()
    success: Counter[str] = Counter()
    nodes: list[int] = []
    untouched_same = 0
    failures: list[str] = []
    began = time.monotonic()
    for entry in entries:
        try:
            tree = construct(entry, source=entry, decoder=decoder, strategy="verbs").tree
        except LocalBTError as exc:
            failures.append(f"{entry.id}: {exc}")
            continue
        nodes.append(sum(1 for _ in walk(tree.root)))
        found = check(tree.root, palette)
        fixed = repair(tree.root, palette)
        assert len(check(fixed.root, palette)) == len(fixed.remaining), entry.id
        before.append(len(found))
        after.append(len(fixed.remaining))
        for v in found:
            missing[v.missing.split("(")[0].strip()] += 1
        for c in fixed.changes:
            changes[f"{c.change} {c.node.split('(')[0]}"] += 1
        if not found:
            assert fixed.root is tree.root, entry.id  # no violation: the very same tree
            untouched_same += 1
        repaired_tree = type(tree)(tree.task, fixed.root)
        for engine in ("btcpp", "pytrees"):
            raw = world_tick(tree, engine=engine, palette=palette).result.status
            rep = world_tick(repaired_tree, engine=engine, palette=palette).result.status
            success[f"{engine} raw"] += raw == "SUCCESS"
            success[f"{engine} repaired"] += rep == "SUCCESS"
            if rep != "SUCCESS":
                failures.append(f"{entry.id}: repaired tree ends {rep} in {engine}")
        if args.limit is None and len(before) % 200 == 0:
            print(f"  {len(before)} trees, {time.monotonic() - began:.0f} s", flush=True)
    n = len(before)
    with_v = sum(b > 0 for b in before)
    print(
        f"trees: {n} of {len(entries)} KB procedures grounded with palette {palette.name!r}"
        + (f" ({len(failures)} failed: {failures[:3]})" if failures else "")
    )
    print(f"nodes per tree: median {statistics.median(nodes):.0f}, max {max(nodes)}")
    print(
        f"violations per tree before repair: mean {sum(before) / n:.3f}, "
        f"{sum(before)} in {with_v} trees ({with_v / n:.1%}); max {max(before)}"
    )
    print(
        f"violations per tree after repair: mean {sum(after) / n:.3f}, "
        f"{sum(a > 0 for a in after)} trees with any"
    )
    print("missing facts: " + ", ".join(f"{k} {v}" for k, v in missing.most_common()))
    print("repairs: " + ", ".join(f"{k} {v}" for k, v in sorted(changes.items())))
    print(
        f"trees without violations returned unchanged (same object): {untouched_same}/{n - with_v}"
    )
    for engine in ("btcpp", "pytrees"):
        raw, rep = success[f"{engine} raw"], success[f"{engine} repaired"]
        print(
            f"stateful world, {engine}: SUCCESS raw {raw}/{n} ({raw / n:.1%}), "
            f"repaired {rep}/{n} ({rep / n:.1%})"
        )
    print(f"seconds: {time.monotonic() - began:.0f}")
    return 0 if not failures else 1


if __name__ == "__main__":
    raise SystemExit(main())
