"""Scale: index N synthetic trees (default 100,000): exact (flat) against IVF-Flat and HNSW.

Trees are composed from a vocabulary of verbs, objects and places; their step and task texts are
embedded with the real encoder once per distinct text, and each tree's two vectors (task, body)
are built the way ``localbt.kb.embedding.embed_trees`` builds them, plus a little noise so that no
two trees coincide (clustered: ~330 trees share each task line, so there are many near-ties).
Per index setting: FAISS-level recall@10 against the exact nearest 10 vectors, p50/p99 of one
FAISS query (wall) and its process CPU time, p50/p99 of the full hybrid ranking (encoder
excluded), its recall@5 and top-1 agreement with the exact ranking, and the build time.
Positional arguments choose the settings; wall times are noisy on a shared machine, CPU ms less.

    .venv/bin/python scripts/bench_index.py [--n 100000] [--queries 200] \
        [flat ivf:1024,192 hnsw:32,80,128,512,1024 ...]
"""

from __future__ import annotations

import argparse
import contextlib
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
    ap.add_argument("configs", nargs="*", default=["flat", "hnsw", "ivf"],
                    help="index settings: flat | hnsw[:M,efConstruction[,efSearch,...]] | "
                         "ivf[:nlist[,nprobe,...]]; default: what the KB uses at --n")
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

    flat = kbindex.VectorIndex.build(rows, vecs, kind="flat")
    _, truth = flat.search(qvecs, 10)
    exact = [g for g, _ in _hybrid(Retriever.from_parts(ids, flat, bm25, enc), q_texts, qvecs)]
    print(f"{'index':34s} {'recall@10':>9s} {'faiss p50/p99 ms':>17s} {'cpu ms/q':>8s}"
          f" {'hybrid p50/p99 ms':>18s} {'recall@5':>8s} {'top-1':>6s} {'own@5':>6s} {'build s':>7s}")
    for spec in args.configs:
        name, kind, params = _parse(spec)
        t0 = time.perf_counter()
        if kind == "flat":
            index = flat
        else:
            with _constants(params):
                index = kbindex.VectorIndex.build(rows, vecs, kind=kind)
        build = time.perf_counter() - t0
        for setting in params.get("sweep", [None]):
            if setting is not None:
                _set_search(index, setting)
            found, wall, cpu = _faiss_latency(index, qvecs)
            recall = np.mean([len(set(a) & set(b)) / 10 for a, b in zip(found, truth)])
            got_lat = _hybrid(Retriever.from_parts(ids, index, bm25, enc), q_texts, qvecs)
            got = [g for g, _ in got_lat]
            lat = np.array([t for _, t in got_lat]) * 1000
            r5 = np.mean([len(set(a) & set(b)) / 5 for a, b in zip(got, exact)])
            top1 = np.mean([a[0] == b[0] for a, b in zip(got, exact)])
            own = np.mean([ids[i] in g for k, (i, g) in enumerate(zip(qi, got)) if k % 2 == 1])
            label = name + ("" if setting is None else f" {_SEARCH[kind]}={setting}")
            p50, p99 = np.percentile(wall, [50, 99])
            h50, h99 = np.percentile(lat, [50, 99])
            print(f"{label:34s} {recall:9.3f} {p50:8.2f}/{p99:<8.2f} {np.mean(cpu):8.2f}"
                  f" {h50:9.2f}/{h99:<8.2f} {r5:8.3f} {top1:6.3f} {own:6.3f} {build:7.1f}",
                  flush=True)
    return 0


_SEARCH = {"hnsw": "efSearch", "ivf": "nprobe", "flat": ""}


def _parse(spec: str) -> tuple[str, str, dict]:
    """``hnsw:32,80,128,256`` -> ("hnsw M=32 efC=80", "hnsw", {M, efC, sweep [128, 256]})."""
    kind, _, rest = spec.partition(":")
    nums = [int(x) for x in rest.split(",") if x]
    if kind == "flat":
        return "flat (exact)", kind, {}
    if kind == "hnsw":
        m, efc = (nums + [kbindex.HNSW_M, kbindex.HNSW_EF_CONSTRUCTION])[:2] if len(nums) < 2 \
            else nums[:2]
        return f"hnsw M={m} efC={efc}", kind, {"HNSW_M": m, "HNSW_EF_CONSTRUCTION": efc,
                                               "sweep": nums[2:] or [kbindex.HNSW_EF_SEARCH]}
    if kind == "ivf":
        nlist = nums[0] if nums else kbindex.IVF_NLIST
        return f"ivf nlist={nlist}", kind, {"IVF_NLIST": nlist,
                                           "sweep": nums[1:] or [kbindex.IVF_NPROBE]}
    raise SystemExit(f"bench_index: unknown index setting {spec!r}")


@contextlib.contextmanager
def _constants(params: dict):
    """Build with the given module constants of ``localbt.kb.index``, then restore them."""
    old = {k: getattr(kbindex, k) for k in params if k != "sweep"}
    for k in old:
        setattr(kbindex, k, params[k])
    try:
        yield
    finally:
        for k, v in old.items():
            setattr(kbindex, k, v)


def _set_search(index: kbindex.VectorIndex, value: int) -> None:
    if index.kind == "hnsw":
        index.faiss_index.hnsw.efSearch = value
    elif index.kind == "ivf":
        index.faiss_index.nprobe = value


def _faiss_latency(index: kbindex.VectorIndex, qvecs):
    """Nearest 10 rows per query, one query at a time: rows, wall ms and process CPU ms each."""
    found, wall, cpu = [], [], []
    for qv in qvecs:
        t0, c0 = time.perf_counter(), time.process_time()
        _, nn = index.search(qv[None, :], 10)
        wall.append((time.perf_counter() - t0) * 1000)
        cpu.append((time.process_time() - c0) * 1000)
        found.append(nn[0])
    return found, wall, cpu


def _hybrid(retr: Retriever, q_texts, qvecs):
    """(top-5 ids, seconds) of the full hybrid ranking per query, encoder excluded."""
    out = []
    for text, qv in zip(q_texts, qvecs):
        t0 = time.perf_counter()
        got = [i for i, _ in retr._rank(text, qv, 5)]
        out.append((got, time.perf_counter() - t0))
    return out


if __name__ == "__main__":
    sys.exit(main())
