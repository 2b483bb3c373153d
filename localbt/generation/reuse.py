"""Reuse: the knowledge base's own procedure of the task as its fragment, with no decode."""

from __future__ import annotations

from localbt.taskspec import TaskSpec
from localbt.tree import ACTION, SourceRef, TaskTree, three_layer


def source_ref(source: TaskTree, score: float | None = None) -> SourceRef:
    return SourceRef(id=source.id or source.task, task=source.task, score=score)


def reused_fragment(
    task: TaskSpec, source: TaskTree, *, phases: int | None = None, score: float | None = None
) -> TaskTree | None:
    """The source's own phases as the fragment of ``task``, when the source *is* the task.

    A knowledge-base procedure written for exactly this task is better than anything the small
    model writes from it: given its own tree, the model shifts steps between phases and drops
    some (docs/evaluation.md, "Content first"). None when the source is not a plain three-layer
    tree (root, phases, Actions) or the task asks for another number of phases than it has.
    """
    wanted = phases if phases is not None else task.phases
    kids = source.root.children
    if not kids or any(p.is_leaf or not p.children for p in kids):
        return None
    if any(s.type != ACTION or s.children for p in kids for s in p.children):
        return None
    if wanted is not None and wanted != len(kids):
        return None
    steps = [[s.name for s in p.children] for p in kids]
    return TaskTree(
        task=task.text,
        root=three_layer(task.text, steps),
        source=source_ref(source, score),
        extra={"generation": {"reused": source.id or source.task}},
    )
