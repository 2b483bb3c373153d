"""Scale: index N synthetic trees (default 100,000), exact (flat) vs approximate (HNSW).

Trees are composed from a vocabulary of verbs, objects and places; their step and task texts are
embedded with the real encoder once per distinct text, and each tree's two vectors (task, body)
are built the way ``localbt.kb.embedding.embed_trees`` builds them, plus a little noise so that no
two trees coincide. Prints build time, index size, p50/p99 latency of a full hybrid query
(encoder excluded, measured separately), and HNSW recall@5 against the exact ranking.

    .venv/bin/python scripts/bench_index.py [--n 100000] [--queries 200]
"""

from __future__ import annotations

import argparse
import sys
import time

from localbt.encoder import get_encoder
from localbt.kb import index as kbindex
from localbt.kb.embedding import BM25, VIEWS, tokenize
from localbt.kb.retrieve import Retriever

VERBS = ("Pick", "Place", "Insert", "Attach", "Tighten", "Align", "Lift", "Push", "Pull", "Rotate",
         "Move", "Press", "Screw", "Clamp", "Connect", "Slide", "Fill", "Pour", "Wipe", "Scan",
         "Stack", "Open", "Close", "Cut", "Fold", "Weigh", "Drop", "Seal", "Mount", "Remove")
OBJECTS = ("the bolt", "the panel", "the wheel", "the lid", "the box", "the cable", "the motor",
           "the bracket", "the shelf", "the cup", "the bottle", "the tray", "the board",
           "the frame",
           "the hinge", "the filter", "the pallet", "the sample tube", "the plant", "the door",
           "the drawer", "the battery", "the screw", "the gear", "the pipe", "the sponge",
           "the label", "the crate", "the spring", "the valve")
PLACES = ("", " into the housing", " onto the fixture", " on the table", " to the conveyor",
          " into the bin", " onto the rack", " with the gripper", " to the base", " on the shelf")
ACTIVITIES = ("assembly", "packing", "cleaning", "inspection", "repair", "loading", "sorting",
              "installation", "preparation", "handling")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="number of synthetic trees")
    ap.add_argument("--queries", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--vocab", type=int, default=1500, help="distinct step texts to embed")
    args = ap.parse_args()

    import numpy as np

    rng = np.random.default_rng(args.seed)
    enc = get_encoder()
    every_step = sorted({f"{v} {o}{p}" for v in VERBS for o in OBJECTS for p in PLACES})
    pick = rng.choice(len(every_step), size=min(args.vocab, len(every_step)), replace=False)
    steps = [every_step[i] for i in sorted(pick)]
    tasks = sorted({f"{o[4:].capitalize()} {a}" for o in OBJECTS for a in ACTIVITIES})
    t0 = time.perf_counter()
    step_vec, task_vec = enc.encode(steps, batch_size=64), enc.encode(tasks, batch_size=64)
    took = time.perf_counter() - t0
    print(f"encoded {len(steps)} step and {len(tasks)} task texts in {took:.1f} s")

    n, dim = args.n, enc.dim
    t0 = time.perf_counter()
    tree_steps = rng.integers(0, len(steps), size=(n, 9))
    tree_task = rng.integers(0, len(tasks), size=n)
    vecs = np.empty((VIEWS * n, dim), dtype=np.float32)
    noise = 0.05
    jitter = rng.standard_normal((n, dim)).astype(np.float32)
    body = step_vec[tree_steps].mean(axis=1) + noise * jitter
    task = task_vec[tree_task] + noise * rng.standard_normal((n, dim)).astype(np.float32)
    vecs[0::2] = task / np.linalg.norm(task, axis=1, keepdims=True)
    vecs[1::2] = body / np.linalg.norm(body, axis=1, keepdims=True)
    ids = [f"t{i:06d}" for i in range(n)]
    docs = (tokenize(tasks[tree_task[i]] + " " + " ".join(steps[j] for j in tree_steps[i]))
            for i in range(n))
    bm25 = BM25(docs)
    print(f"synthesized {n} trees ({VIEWS * n} vectors, dim {dim}) and their BM25 index in "
          f"{time.perf_counter() - t0:.1f} s")

    rows = [i for i in ids for _ in range(VIEWS)]
    qi = rng.integers(0, n, size=args.queries)
    # even queries: a task line (shared by ~n/300 trees: many near-ties); odd queries: the tree's
    # own task and three of its steps, whose answer is that tree (hit@5 below)
    q_texts = [tasks[tree_task[i]] if k % 2 == 0 else
               tasks[tree_task[i]] + ": " + "; ".join(steps[j] for j in tree_steps[i][:3])
               for k, i in enumerate(qi)]
    qvecs = enc.encode(q_texts)
    t0 = time.perf_counter()
    for _ in range(20):
        enc._cache.clear()  # measure the encoder, not its per-text cache
        enc.encode(["Assemble the shelf onto the rack"])
    print(f"encoder, one short query: {(time.perf_counter() - t0) / 20 * 1000:.1f} ms")

    results: dict[str, list[list[str]]] = {}
    raw = {}
    print(f"{'index':6s} {'build s':>8s} {'size MB':>8s} {'p50 ms':>8s} {'p99 ms':>8s}"
          "  (hybrid query, encoder excluded)")
    for kind in ("flat", "hnsw"):
        t0 = time.perf_counter()
        index = kbindex.VectorIndex.build(rows, vecs, kind=kind)
        build = time.perf_counter() - t0
        size = len(index.to_bytes()) / 1e6
        retr = Retriever.from_parts(ids, index, bm25, enc)
        lat, got = [], []
        for text, qv in zip(q_texts, qvecs):
            t1 = time.perf_counter()
            got.append([i for i, _ in retr._rank(text, qv, 5)])
            lat.append(time.perf_counter() - t1)
        results[kind] = got
        p50, p99 = np.percentile(np.array(lat) * 1000, [50, 99])
        own = [ids[i] in g for k, (i, g) in enumerate(zip(qi, got)) if k % 2 == 1]
        _, nn = index.search(qvecs, 10)
        raw[kind] = nn
        print(f"{kind:6s} {build:8.1f} {size:8.1f} {p50:8.2f} {p99:8.2f}"
              f"   own tree in top-5 (step queries): {np.mean(own):.3f}")
    faiss_recall = np.mean([len(set(a) & set(b)) / 10 for a, b in zip(raw["hnsw"], raw["flat"])])
    print(f"FAISS level, HNSW vs exact nearest 10 vectors: recall {faiss_recall:.3f}")
    overlap = np.mean([len(set(a) & set(b)) / 5 for a, b in zip(results["hnsw"], results["flat"])])
    top1 = np.mean([a[0] == b[0] for a, b in zip(results["hnsw"], results["flat"])])
    print(f"hybrid ranking, HNSW vs exact: recall@5 {overlap:.3f}, same top-1 {top1:.3f}"
          f" over {len(qi)} queries "
          f"(HNSW M={kbindex.HNSW_M}, efConstruction={kbindex.HNSW_EF_CONSTRUCTION}, "
          f"efSearch={kbindex.HNSW_EF_SEARCH})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
