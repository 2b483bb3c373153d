"""Time the physical check and its repair on a 100-node tree (the issue's bound: under 10 ms).

    PYTHONPATH=$PWD nice -n 19 .venv/bin/python scripts/bench_plan.py [--nodes 100] [--repeat 200]

The tree is a Phase-Step tree of bound pick-and-place steps with the defects repair fixes (a
Place with nothing held, a Drop of nothing, a Pick into a full gripper) in every phase, so both
the check and the repair have work to do. Prints the median and the 95th percentile of each.
"""

from __future__ import annotations

import argparse
import statistics
import time

from localbt.construction.palette import default_palette
from localbt.construction.plan_check import check, repair
from localbt.tree import ACTION, Node, sequence, walk


def _leaf(skill: str, **ports: str) -> Node:
    return Node(
        ACTION,
        f"{skill} {' '.join(ports.values())}",
        id=skill,
        skill=skill,
        ports=tuple(ports.items()),
    )


def bench_tree(nodes: int) -> Node:
    """A Sequence of phases of 8 steps each, 1 + phases * 9 nodes, about ``nodes``."""
    phases = []
    for i in range(max(1, (nodes - 1) // 9)):
        obj, other = f"part {i}", f"tool {i}"
        phases.append(
            sequence(
                f"Phase {i + 1}",
                [
                    _leaf("Pick", object=obj),
                    _leaf("Move", object=obj, target="table"),
                    _leaf("Place", object=obj, target="table"),
                    _leaf("Drop", object=obj),  # nothing held
                    _leaf("Place", object=other, target="rack"),  # never picked
                    _leaf("Pick", object=obj),
                    _leaf("Pick", object=other),  # full gripper
                    _leaf("Place", object=other, target="rack"),
                ],
            )
        )
    return sequence("Bench", phases)


def _times(fn, repeat: int) -> tuple[list[float], list[float]]:  # type: ignore[no-untyped-def]
    """Wall-clock and CPU milliseconds of each run (on a shared machine the CPU time is what
    the code costs, the wall time what a user waits)."""
    wall, cpu = [], []
    for _ in range(repeat):
        began, began_cpu = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - began) * 1000)
        cpu.append((time.process_time() - began_cpu) * 1000)
    return sorted(wall), sorted(cpu)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=200)
    args = ap.parse_args(argv)
    palette = default_palette()
    root = bench_tree(args.nodes)
    count = sum(1 for _ in walk(root))
    found = check(root, palette)
    fixed = repair(root, palette)
    print(
        f"tree: {count} nodes, {len(found)} violations; repair: {len(fixed.changes)} changes, "
        f"{len(fixed.remaining)} left, {sum(1 for _ in walk(fixed.root))} nodes after"
    )
    for label, fn in (
        ("check", lambda: check(root, palette)),
        ("repair", lambda: repair(root, palette)),
    ):
        wall, cpu = _times(fn, args.repeat)
        p95 = wall[int(0.95 * (len(wall) - 1))]
        print(
            f"{label}: median {statistics.median(wall):.2f} ms, p95 {p95:.2f} ms wall; "
            f"median {statistics.median(cpu):.2f} ms CPU; over {args.repeat} runs"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
