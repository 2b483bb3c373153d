"""What the other retrieved procedures say about the target: which of the source's words it shares.

The step guard refuses a step that names the source task's own subject when the target lacks
it ("Pick the wheel" in a desktop assembly adapted from a wheel assembly). Told only the two
task lines, it cannot tell a word that belongs to the source alone from one that belongs to the
target too: emptying the trash bins from "Replace the trash bag in the kitchen bin" refused every
step about the bag, and a skateboard assembly from "Wheel assembly" every step about a wheel.
The knowledge base knows better: when several other procedures retrieved for the target use the
word in their steps, without the word being what those procedures are about, the word is part of
the kind of work the target is ("Wash the trash can: insert a new trash bag", "Bicycle assembly:
mount the front wheel"). "Dishwasher" for washing the dishes stays foreign: the procedures that
use it are about the dishwasher itself.

Measured, it is not the default (``GenerationSettings.subject_votes`` None; ``--set
subject_votes=2`` turns it on): with each task's own entry held out it refused 15 % fewer lines
and took 11 % less time, but coverage fell (35 dev tasks 0.515 -> 0.490). A refused subject
word is also what pushes the model to the target's own words: allowed to write "floor", the
living room adapted from "Vacuum the floor" began "Vacuum the floor; Vacuum the sofa; Vacuum the
bed" instead of "Pick up objects from the living room; Move the chairs aside"
(docs/evaluation.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from localbt.generation.prompts import source_phases
from localbt.taskspec import retrieval_text
from localbt.text import step_words, subject_words
from localbt.tree import TaskTree

#: Default number of other procedures that must use a word for it to count as the target's.
DEFAULT_VOTES = 2
#: How many retrieved procedures are asked (retrieval's order).
NEIGHBOURS = 10


def _task_subject(tree: TaskTree) -> frozenset[str]:
    """What the tree's task works on; an imported tree whose task is a long summary rather
    than a one-line task is read as it is (``retrieval_text``)."""
    return subject_words(retrieval_text(tree.task))


def _procedure_words(tree: TaskTree) -> frozenset[str]:
    steps = [s for phase in source_phases(tree.root) for s in phase]
    return frozenset().union(*(step_words(s) for s in steps)) if steps else frozenset()


def vouched_words(
    words: Iterable[str], source: TaskTree, neighbours: Sequence[TaskTree], *, votes: int
) -> frozenset[str]:
    """The ``words`` that at least ``votes`` of ``neighbours`` (other than ``source``) use in
    their steps while the word is not in their own task's subject."""
    wanted = frozenset(words)
    if not wanted or votes < 1:
        return frozenset()
    counts = dict.fromkeys(wanted, 0)
    for tree in neighbours:
        if tree is source or (tree.id is not None and tree.id == source.id):
            continue
        used = (wanted & _procedure_words(tree)) - _task_subject(tree)
        for word in used:
            counts[word] += 1
    return frozenset(w for w, n in counts.items() if n >= votes)


def foreign_subject_words(
    source: TaskTree,
    target: str,
    neighbours: Sequence[TaskTree] = (),
    *,
    votes: int | None = DEFAULT_VOTES,
) -> frozenset[str]:
    """The words of the source task's subject that the target lacks and that the other
    retrieved procedures do not vouch for (``votes`` None: none are vouched for)."""
    foreign = _task_subject(source) - subject_words(target)
    if votes is None or not neighbours:
        return foreign
    return foreign - vouched_words(foreign, source, neighbours, votes=votes)
