"""The sentence encoder at 1 and 2 torch threads: CPU and wall time per text, and whether the
vectors are bit-identical (issue 26, item 1: measured only; ``localbt.encoder`` is unchanged).

Each thread count runs in a fresh process that embeds the same step texts one at a time, as
grounding does (``batch_size=1``), after a warm-up; the vectors' sha256 are compared.

    .venv/bin/python scripts/bench_encoder_threads.py
    .venv/bin/python scripts/bench_encoder_threads.py --texts 200 --threads 1 2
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


def _texts(n: int) -> list[str]:
    """Step texts of the shipped KB, in id order: what grounding embeds."""
    from localbt.kb.store import load_kb
    from localbt.tree import actions

    out: list[str] = []
    for tree in load_kb(None).entries.values():
        for node in actions(tree.root):
            if node.name not in out:
                out.append(node.name)
            if len(out) >= n:
                return out
    return out


def _child(threads: int, n: int) -> dict[str, object]:
    import torch

    torch.set_num_threads(threads)
    from localbt.encoder import get_encoder

    encoder = get_encoder()
    texts = _texts(n + 5)
    encoder.encode(texts[:5])  # warm-up, not measured
    digest = hashlib.sha256()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for text in texts[5:]:
        digest.update(encoder.encode([text]).tobytes())
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    return {
        "threads": torch.get_num_threads(),
        "texts": len(texts) - 5,
        "cpu_ms": cpu / (len(texts) - 5) * 1e3,
        "wall_ms": wall / (len(texts) - 5) * 1e3,
        "sha256": digest.hexdigest(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--texts", type=int, default=100)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        print(json.dumps(_child(args.child, args.texts)))
        return
    runs = []
    for threads in args.threads:
        done = subprocess.run(
            [sys.executable, __file__, "--child", str(threads), "--texts", str(args.texts)],
            capture_output=True,
            text=True,
            cwd=REPO,
            check=True,
        )
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    for run in runs:
        print(
            f"torch threads {run['threads']}: {run['texts']} texts one at a time, "
            f"{run['cpu_ms']:.1f} ms CPU and {run['wall_ms']:.1f} ms wall a text"
        )
    same = len({run["sha256"] for run in runs}) == 1
    print(f"vectors bit-identical across thread counts: {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
