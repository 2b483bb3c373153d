"""Quality measures of a generated tree: the paper's (R, N_total, N_mate) and ours beyond them.

All functions are pure: they read a ``Node`` (or a ``TaskTree``) and return a number, so the
evaluation runner, the best-of-k selector (``localbt.generation.selection``) and tests share one
definition.
The one measure that needs a model, target affinity, takes the sentence encoder as an argument;
the measures that need the grounding verbs or BehaviorTree.CPP are ``localbt.evaluation.checks``,
so this module imports neither construction nor formats.

Definitions (docs/evaluation.md has the full text):

* **Structure ratio R** (paper 4.3): for every second-layer node (child of the root), count its
  Action children with condition-related nodes omitted: an Action counts 1, a Condition 0, a
  composite child (a Fallback guarding an Action, or a Sequence an expanded step became) counts 1
  when it holds any Action. A second-layer leaf has no children, so a 2-layer tree (a plain list
  of steps) has N_min = 0. R = N_min / N_max (0 when N_max is 0).
* **N_total**: every Action node of the tree. **N_mate**: Actions that
  ``localbt.evaluation.mating`` counts.
* **Step similarity**: steps are normalized (lowercase, punctuation and articles dropped, simple
  plural ``s`` stripped) and compared as word sequences with ``difflib``'s ratio 2*M/T. Two steps
  are *near-identical* at >= ``COPY_THRESHOLD`` (0.8): "Insert screws" ~ "Insert the screws"
  (1.0), but "Connect the RAM to the motherboard" vs "Connect the fan to the motherboard" is 0.75:
  reusing the source's template with a new part is not a copy.
* **Duplicate-step rate**: share of Actions near-identical to an earlier Action of the same tree.
* **Source-copy rate**: share of Actions near-identical to some Action of the source tree.
* **Target affinity**: share of Actions whose embedding is closer (cosine) to the target task
  than to the source task.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from localbt.evaluation.mating import is_mating
from localbt.text import COPY_THRESHOLD, normalize_step, step_similarity
from localbt.tree import ACTION, CONDITION, Node, TaskTree, step_texts, walk


def _root(tree: Node | TaskTree) -> Node:
    return tree.root if isinstance(tree, TaskTree) else tree


# --- the paper's measures ------------------------------------------------------------------


def _phase_action_count(node: Node) -> int:
    count = 0
    for child in node.children:
        if child.type == ACTION:
            count += 1
        elif child.type == CONDITION:
            continue
        elif any(n.type == ACTION for _, n in walk(child)):
            count += 1
    return count


def phase_action_counts(tree: Node | TaskTree) -> list[int]:
    """Action children of each second-layer node, conditions omitted (see module docstring)."""
    root = _root(tree)
    counts: list[int] = []
    for child in root.children:
        if child.type == CONDITION:
            continue
        counts.append(0 if child.is_leaf else _phase_action_count(child))
    return counts


def structure_ratio(tree: Node | TaskTree) -> float:
    """R = N_min / N_max over the second-layer nodes; a 2-layer tree has N_min = 0."""
    counts = phase_action_counts(tree)
    if not counts or max(counts) == 0:
        return 0.0
    return min(counts) / max(counts)


def n_total(tree: Node | TaskTree) -> int:
    """Every Action node of the tree."""
    return len(step_texts(tree))


def n_mate(tree: Node | TaskTree) -> int:
    """Part-mating operations among the Actions (``localbt.evaluation.mating``)."""
    return sum(1 for s in step_texts(tree) if is_mating(s))


def duplicate_step_rate(tree: Node | TaskTree, *, threshold: float = COPY_THRESHOLD) -> float:
    """Share of Actions near-identical to an earlier Action of the same tree (0 if none)."""
    steps = step_texts(tree)
    if not steps:
        return 0.0
    dups = 0
    for i, s in enumerate(steps):
        if any(step_similarity(s, earlier) >= threshold for earlier in steps[:i]):
            dups += 1
    return dups / len(steps)


def source_copy_rate(
    tree: Node | TaskTree,
    source: Node | TaskTree | None,
    *,
    threshold: float = COPY_THRESHOLD,
) -> float:
    """Share of Actions near-identical to some Action of the source tree (0 with no source)."""
    steps = step_texts(tree)
    if not steps or source is None:
        return 0.0
    src = step_texts(source)
    copied = sum(1 for s in steps if any(step_similarity(s, t) >= threshold for t in src))
    return copied / len(steps)


def target_affinity(
    tree: Node | TaskTree, task: str, source_task: str | None, encoder: Any
) -> float | None:
    """Share of Actions closer (cosine) to ``task`` than to ``source_task``.

    ``None`` when there is no source task to compare with, or it is the target itself (the
    measure says nothing then). ``encoder`` is ``localbt.encoder.get_encoder()`` or anything with
    ``encode(list[str]) -> unit vectors``.
    """
    steps = step_texts(tree)
    if source_task is None or normalize_step(source_task) == normalize_step(task):
        return None
    if not steps:
        return 0.0
    vecs = encoder.encode([task, source_task, *steps])
    t, s, rest = vecs[0], vecs[1], vecs[2:]
    closer = sum(1 for v in rest if float(v @ t) > float(v @ s))
    return closer / len(steps)


# --- compliance ----------------------------------------------------------------------------


def mean(values: Sequence[float | int | bool | None]) -> float | None:
    """Average of the non-``None`` values (``None`` when there are none)."""
    vals = [float(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None
