"""The skill-palette figures of docs/construction.md over the evaluation targets, with the real
default pipeline in one process: what a robot programmer loading the trees would count.

    .venv/bin/python scripts/skill_figures.py [--tasks localbt/data/eval_tasks.txt] [--limit N]
        [--out DIR]

For every target it generates the complete tree (retrieval, best-of-k, construction with the
default palette) and then reports, over all trees: distinct leaf IDs, leaves with ports, leaves
bound to a palette skill, trees that load and tick in BehaviorTree.CPP with *only* the palette's
nodes registered, the share of expansion sub-steps whose object and target are the parent step's
own object, target or tool (split by the way the step was expanded), fragment steps with a
decomposable verb that still went to the decoder, and per-job seconds with the kept tokens per
second of the LLM calls. ``--out`` keeps every job's tree.json and tree.xml for reading.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter
from pathlib import Path

from localbt.config import REPO_DIR
from localbt.construction.grounding import ground_step
from localbt.construction.palette import default_palette
from localbt.construction.skills import step_args
from localbt.errors import LocalBTError
from localbt.evaluation.tasks import read_tasks
from localbt.formats.btcpp_nodes import assign_ids
from localbt.formats.dispatch import render_text
from localbt.formats.ticking import tick
from localbt.pipeline import Pipeline
from localbt.text import slug
from localbt.tree import ACTION, walk


def _words(text: str) -> set[str]:
    return {w for w in text.lower().split() if w}


def _speaks_of_parent(parent: str, child: str, implied: tuple[str, ...] = ()) -> bool:
    """Whether the sub-step's object and target are among the parent step's object, target
    and tool (word overlap, so "CPU fan" matches "the fan"), or the ``implied`` values (the
    tools a palette decomposition brings: "cloth" for wipe); a sub-step without an object
    ("Move to the table") is judged by its target alone."""
    values = [*step_args(ground_step(parent)).values(), *implied]
    allowed = set().union(*(_words(v) for v in values if v))
    args = step_args(ground_step(child))
    parts = [v for k, v in args.items() if k in ("object", "target") and v and v != "robot"]
    return all(_words(p) & allowed for p in parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default=str(REPO_DIR / "localbt" / "data" / "eval_tasks.txt"))
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    targets = read_tasks(args.tasks)[: args.limit]
    palette = default_palette()
    pipe = Pipeline()
    leaf_ids: Counter[str] = Counter()
    leaves = with_ports = bound = loads = successes = 0
    sub_total: Counter[str] = Counter()
    sub_own: Counter[str] = Counter()
    sub_own_or_tool: Counter[str] = Counter()
    decomposable_to_llm: list[str] = []
    seconds: list[float] = []
    tokens = call_seconds = 0.0
    failures: list[str] = []
    for target in targets:
        began = time.monotonic()
        try:
            result = pipe.generate(target.task)
        except LocalBTError as exc:
            failures.append(f"{target.task}: {exc}")
            continue
        seconds.append(time.monotonic() - began)
        tokens += sum(c.completion_tokens for c in result.calls)
        call_seconds += sum(c.seconds for c in result.calls)
        tree = result.tree
        derived = assign_ids(tree.root)
        for _, node in walk(tree.root):
            if node.type != ACTION or node.children:
                continue
            leaves += 1
            leaf_ids[node.id or derived[(node.type, node.name)]] += 1
            with_ports += bool(node.ports)
            bound += node.skill is not None
        try:
            status = tick(tree, engine="btcpp", palette=palette).status
        except LocalBTError as exc:  # a leaf no palette skill covers: the robot refuses it too
            status = f"refused ({exc})"
        # A tick ends in SUCCESS, or in FAILURE where a check step (a Condition, failing in
        # the dry run as a Fallback's guard does) stops the procedure: both loaded and ran.
        loads += status in ("SUCCESS", "FAILURE")
        successes += status == "SUCCESS"
        reports = {r.path: r for r in result.construction.steps}
        for r in result.construction.steps:
            if r.depth == 0 and r.way == "llm" and palette.decomposition(r.verb):
                decomposable_to_llm.append(f"{target.task}: {r.step}")
            parent = reports.get(r.path.rsplit("/", 1)[0]) if r.depth > 0 else None
            if parent is not None:
                sub_total[parent.way] += 1
                sub_own[parent.way] += _speaks_of_parent(parent.step, r.step)
                implied = tuple(
                    v for part in palette.decomposition(parent.verb) or () for v in part.literals
                )
                sub_own_or_tool[parent.way] += _speaks_of_parent(parent.step, r.step, implied)
        if args.out is not None:
            job = args.out / slug(target.task)
            job.mkdir(parents=True, exist_ok=True)
            (job / "tree.json").write_text(render_text(tree, "json"), encoding="utf-8")
            (job / "tree.xml").write_text(
                render_text(tree, "xml", palette=palette), encoding="utf-8"
            )
        print(
            f"{target.task}: {seconds[-1]:.1f} s, {len(result.calls)} LLM call(s), "
            f"tick with the palette only: {status}",
            flush=True,
        )
    n = len(seconds)
    print()
    print(
        f"trees: {n} of {len(targets)}"
        + (f" ({len(failures)} failed: {failures})" if failures else "")
    )
    print(
        f"leaves: {leaves}; distinct leaf IDs: {len(leaf_ids)} "
        f"({', '.join(i for i, _ in leaf_ids.most_common(12))}{', ...' if len(leaf_ids) > 12 else ''})"
    )
    print(
        f"leaves with ports: {with_ports / leaves:.1%}; bound to a palette skill: {bound / leaves:.1%}"
    )
    print(
        f"load and tick in BehaviorTree.CPP with only the palette registered: {loads}/{n} "
        f"({successes} end in SUCCESS with every Condition failing, the rest stop at a check)"
    )
    for way in sorted(sub_total):
        print(
            f"sub-steps of '{way}' steps naming only the parent's object/target/tool: "
            f"{sub_own[way]}/{sub_total[way]} ({sub_own[way] / sub_total[way]:.1%})"
        )
    total = sum(sub_total.values())
    if total:
        own, own_or_tool = sum(sub_own.values()), sum(sub_own_or_tool.values())
        print(
            f"all sub-steps: {own}/{total} ({own / total:.1%}); counting the tools the "
            f"palette's decompositions bring ('cloth' for wipe) as the step's own: "
            f"{own_or_tool}/{total} ({own_or_tool / total:.1%})"
        )
    print(
        f"fragment steps with a decomposable verb sent to the decoder: {len(decomposable_to_llm)}"
        + (f" {decomposable_to_llm}" if decomposable_to_llm else "")
    )
    if seconds:
        print(
            f"seconds per job: median {statistics.median(seconds):.1f}, max {max(seconds):.1f} "
            f"(model load not included); LLM calls: {tokens:.0f} kept tokens in "
            f"{call_seconds:.1f} s = {tokens / call_seconds if call_seconds else 0:.1f} tokens/s"
        )
    return 0 if not failures else 1


if __name__ == "__main__":
    raise SystemExit(main())
