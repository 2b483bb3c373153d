"""Retrieval on real data nobody here wrote: BTGenBot's summaries as queries, its trees as the KB.

Every well-formed tree of ``bt_dataset.json`` is imported with ``localbt.kb.importer`` (which uses
``localbt.formats.btcpp_read.from_xml``); identical outputs are one KB entry (the data set repeats
trees under several summaries). Each entry's ``input`` summary is a query; a hit is the query's
own tree. Prints recall@1 and recall@5 for each alternative and the shipped configuration
(docs/retrieval.md quotes them). The data set is not shipped with the repository.

    .venv/bin/python scripts/eval_retrieval.py --data PATH/bt_dataset.json [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from localbt.encoder import get_encoder
from localbt.errors import LocalBTError
from localbt.kb.embedding import SHORT, Weights, full_root, humanize
from localbt.kb.importer import import_xml
from localbt.kb.retrieve import Retriever
from localbt.kb.store import kb_from_entries
from localbt.tree import walk


def load(data: Path):  # type: ignore[no-untyped-def]
    rows = json.loads(data.read_text(encoding="utf-8"))
    entries, by_xml, queries, gold, bad = [], {}, [], [], 0
    for i, row in enumerate(rows):
        xml = row["output"]
        if xml not in by_xml:
            try:
                entry = import_xml(xml, entry_id=f"bt-{len(by_xml):04d}", domain="btgenbot",
                                   source=f"{data.name}[{i}]")
            except LocalBTError:
                bad += 1
                continue
            by_xml[xml] = entry.id
            entries.append(entry)
        queries.append(row["input"])
        gold.append(by_xml[xml])
    return entries, queries, gold, bad, len(rows)


def recall(ranked, gold):  # type: ignore[no-untyped-def]
    r1 = sum(r[0] == g for r, g in zip(ranked, gold)) / len(gold)
    r5 = sum(g in r[:5] for r, g in zip(ranked, gold)) / len(gold)
    return r1, r5


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="BTGenBot's bt_dataset.json")
    ap.add_argument("--quick", action="store_true", help="only the shipped configuration")
    args = ap.parse_args()

    t0 = time.perf_counter()
    entries, queries, gold, bad, total = load(args.data)
    print(f"data: {total} rows, {len(queries)} queries with a well-formed tree "
          f"({bad} rows malformed), {len(entries)} distinct trees")
    enc = get_encoder()
    kb = kb_from_entries(entries, "btgenbot")
    retr = Retriever(kb, encoder=enc, persist=False)
    t1 = time.perf_counter()
    ranked = [[i for i, _ in r] for r in retr.search_many(queries, 5, normalize=False)]
    t2 = time.perf_counter()
    rows = []
    r1, r5 = recall(ranked, gold)
    rows.append(("shipped: adaptive weights (summaries: body + BM25, alpha 0.5)", r1, r5))
    print(f"index build {t1 - t0:.1f} s, {len(queries)} queries {t2 - t1:.1f} s")
    if not args.quick:
        import numpy as np

        ids = retr.ids
        col = {i: j for j, i in enumerate(ids)}
        g = np.array([col[x] for x in gold])
        roots = [full_root(kb.entries[i])[0] for i in ids]
        names = [", ".join(dict.fromkeys(_leaf_and_type(r))) for r in roots]
        S = enc.encode(queries) @ enc.encode(names).T
        order = np.argsort(-S, axis=1, kind="stable")[:, :5]
        base1 = float(np.mean(order[:, 0] == g))
        base5 = float(np.mean((order == g[:, None]).any(1)))
        rows.append(("baseline: dense, humanized node names", base1, base5))
        variants = [
            ("dense: body (names + name attrs + port values)", Weights(task=0.0, alpha=1.0)),
            ("dense: task line (humanized main-tree name)", Weights(task=1.0, alpha=1.0)),
            ("dense: task/body mix 0.5/0.5", Weights(task=0.5, alpha=1.0)),
            ("BM25 alone (identifier-aware tokens)", Weights(task=0.0, alpha=0.0)),
            ("hybrid: body + BM25, alpha 0.3", Weights(task=0.0, alpha=0.3)),
            ("hybrid: body + BM25, alpha 0.7", Weights(task=0.0, alpha=0.7)),
            ("hybrid: 0.2 task/0.8 body + BM25, alpha 0.5", Weights(task=0.2, alpha=0.5)),
            ("short-query weights applied to summaries", SHORT),
        ]
        for label, w in variants:
            retr.weights = w
            got = [[i for i, _ in r] for r in retr.search_many(queries, 5, normalize=False)]
            rows.append((label, *recall(got, gold)))
        retr.weights = None
    print(f"{'alternative':58s} {'R@1':>6s} {'R@5':>6s}")
    for label, a, b in rows:
        print(f"{label:58s} {a:6.3f} {b:6.3f}")
    return 0


def _leaf_and_type(root):  # type: ignore[no-untyped-def]
    """Humanized node type/ID names only (the naive baseline)."""
    return [humanize(n.id or n.name if n.is_leaf else n.type) for _, n in walk(root)]


if __name__ == "__main__":
    sys.exit(main())
