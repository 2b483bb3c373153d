"""Concept coverage: does a tree contain the task's key actions and parts?

Form measures (R, copy rate, duplicates) can all be met by trees nobody could use; coverage asks
what a reader asks first: is this the task's procedure? A reference file lists, per task, the
concepts a sensible procedure contains (``localbt/data/concepts.tsv``):

    Make a cup of tea<TAB>boil|heat + water|kettle; cup|mug; tea|bag|leaves; ...

A concept is groups joined by ``+``; a group is alternatives joined by ``|``. An alternative is a
word prefix ("strawberr" matches "strawberries"); one of three letters or fewer matches a whole
word or its plural in -s/-es only ("cup" matches "cups" but not "cupboard"); an alternative of
several words matches consecutive words ("turn on"). A concept is covered when ONE step of the
tree (any node below the root; Conditions are checks, not steps, and are left out) has a word
matching every group. Coverage of a tree = covered concepts / concepts.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from localbt.errors import FormatError
from localbt.evaluation.tasks import EvalTask
from localbt.files import read_text_file
from localbt.text import slug
from localbt.tree import CONDITION, Node, TaskTree, walk

_WORD = re.compile(r"[a-z0-9]+")
#: Alternatives this short must match a whole word (or its plural), not a prefix.
SHORT_ALTERNATIVE = 3


@dataclass(frozen=True)
class Concept:
    """One key action or part: every group must match a word of the same step."""

    text: str
    groups: tuple[tuple[tuple[str, ...], ...], ...]

    def matches(self, words: Sequence[str]) -> bool:
        return all(
            any(_matches_at_some_position(alt, words) for alt in group) for group in self.groups
        )


@dataclass(frozen=True)
class ConceptTask:
    """A reference task and its concepts, with the line it came from (for error messages)."""

    task: str
    concepts: tuple[Concept, ...]
    line: int = 0


def _word_matches(pattern: str, word: str) -> bool:
    if len(pattern) <= SHORT_ALTERNATIVE:
        return word in (pattern, pattern + "s", pattern + "es")
    return word.startswith(pattern)


def _matches_at_some_position(alternative: tuple[str, ...], words: Sequence[str]) -> bool:
    n = len(alternative)
    for start in range(len(words) - n + 1):
        if all(_word_matches(p, words[start + k]) for k, p in enumerate(alternative)):
            return True
    return False


def parse_concept(text: str, *, where: str = "<concept>") -> Concept:
    """``"boil|heat + water|kettle"`` -> a Concept; empty groups or alternatives are refused."""
    groups = []
    for group_text in text.split("+"):
        alternatives = []
        for alt in group_text.split("|"):
            words = tuple(_WORD.findall(alt.lower()))
            if not words:
                raise FormatError(f"{where}: empty alternative in concept {text.strip()[:80]!r}")
            alternatives.append(words)
        groups.append(tuple(alternatives))
    return Concept(text.strip(), tuple(groups))


def parse_concepts(text: str, *, source: str = "<concepts>") -> list[ConceptTask]:
    """Read ``task<TAB>concept; concept; ...`` lines; ``#`` comments and blank lines skipped."""
    tasks: list[ConceptTask] = []
    seen: set[str] = set()
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        where = f"{source}:{number}"
        task, tab, rest = raw.partition("\t")
        if not tab or not task.strip() or not rest.strip():
            raise FormatError(f"{where}: expected 'task<TAB>concept; concept; ...'")
        task = task.strip()
        if task.lower() in seen:
            raise FormatError(f"{where}: task {task[:80]!r} is listed twice")
        seen.add(task.lower())
        concepts = tuple(parse_concept(c, where=where) for c in rest.split(";") if c.strip())
        tasks.append(ConceptTask(task, concepts, number))
    return tasks


def default_concepts_text() -> str:
    """The shipped reference set (``localbt/data/concepts.tsv``)."""
    return resources.files("localbt").joinpath("data/concepts.tsv").read_text("utf-8")


def read_concepts(path: str | Path | None = None) -> list[ConceptTask]:
    """The reference tasks of ``path`` (default: the shipped set)."""
    if path is None:
        return parse_concepts(default_concepts_text(), source="concepts.tsv")
    return parse_concepts(read_text_file(Path(path)), source=str(path))


def step_words(tree: Node | TaskTree) -> list[list[str]]:
    """The words of every node below the root, Conditions left out (the 'steps' matched)."""
    root = tree.root if isinstance(tree, TaskTree) else tree
    return [
        _WORD.findall(node.name.lower())
        for _, node in walk(root)
        if node is not root and node.type != CONDITION
    ]


def covered(tree: Node | TaskTree, concepts: Iterable[Concept]) -> list[bool]:
    """For each concept, whether some step of ``tree`` covers it."""
    steps = step_words(tree)
    return [any(c.matches(words) for words in steps) for c in concepts]


def coverage(tree: Node | TaskTree, concepts: Sequence[Concept]) -> float:
    """Covered concepts / concepts (1.0 for an empty list: nothing was asked)."""
    if not concepts:
        return 1.0
    hits = covered(tree, concepts)
    return sum(hits) / len(hits)


def find_task(tasks: Sequence[ConceptTask], task: str) -> ConceptTask | None:
    """The reference entry for ``task`` (case and surrounding space ignored), if any."""
    key = task.strip().lower()
    return next((t for t in tasks if t.task.lower() == key), None)


def concept_targets(tasks: Sequence[ConceptTask]) -> list[EvalTask]:
    """The reference tasks as evaluation targets (domain unknown: no N_mate for them)."""
    return [
        EvalTask(
            id=f"{i:02d}-{slug(t.task, 40, empty='task')}",
            domain="concepts",
            task=t.task,
            line=t.line,
        )
        for i, t in enumerate(tasks, start=1)
    ]
