"""Training pairs from a knowledge base: a neighbour's procedure in, the entry's own procedure out.

Each pair is what the pipeline does for a task the KB does not hold: retrieval (with the task's
own entry and its other phrasings left out, exactly as ``Pipeline(holdout=True)`` leaves them
out) gives another task's procedure as the source of the Phase-Step prompt, and the answer the
model should learn is the entry's own procedure. The prompt is built by the pipeline's own
``phase_step_prompt``, never a copy, so training sees the bytes inference sends.

The answer is written as the Phase-Step grammar would let the model write it (letters and
digits, a capitalized verb first, at most ``max_step_words`` words of at most ``max_word_chars``
characters): the model should learn text it is allowed to produce. A step the grammar cannot
express even after that rewriting leaves its pair out, and the count is reported.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass

from localbt.generation.grammar import MAX_PHASES, MAX_STEPS, writable_step
from localbt.generation.prompts import phase_step_prompt, render_phases, source_phases
from localbt.generation.request import target_text
from localbt.generation.settings import GenerationSettings
from localbt.pipeline import SCORE_DIGITS, ranked_sources
from localbt.taskspec import TaskKey, TaskSpec, parse_task, task_key_of
from localbt.tree import TaskTree

_DROP_RE = re.compile(r"[^A-Za-z0-9, ]")


@dataclass(frozen=True)
class TrainingPair:
    """One example: ``prompt`` is continued by ``answer``; the loss is on ``answer`` only."""

    target: str  # KB id of the entry whose procedure is the answer
    source: str  # KB id of the neighbour whose procedure is in the prompt
    rank: int  # the neighbour's place among the retrieved sources (0: first)
    prompt: str
    answer: str


@dataclass(frozen=True)
class PairSet:
    """The pairs of one KB, and what was left out and why (for the run's manifest)."""

    pairs: tuple[TrainingPair, ...]
    held_out: dict[str, str]  # KB id -> evaluation task (never a target, never a source)
    unreadable: tuple[str, ...]  # KB ids whose task is no task line
    inexpressible: tuple[str, ...]  # KB ids with a step the grammar cannot write

    def digest(self) -> str:
        """sha256 over every pair's fields, in order: the training data's identity."""
        h = hashlib.sha256()
        for pair in self.pairs:
            h.update(json.dumps(asdict(pair), sort_keys=True).encode("utf-8") + b"\n")
        return h.hexdigest()


def grammar_step(step: str, settings: GenerationSettings) -> str | None:
    """``step`` rewritten into what the Phase-Step grammar can write, or None when it cannot.

    Hyphens and slashes become spaces ("T-shirt" -> "T shirt"), other signs go ("dog's" ->
    "dogs"), a comma stays only right after a word; the grammar's own rule decides the rest
    (``localbt.generation.grammar.writable_step``).
    """
    text = step.strip().rstrip(" ;.").replace("-", " ").replace("/", " ")
    text = _DROP_RE.sub("", text)
    words = [w for w in text.replace(",", ", ").split() if w.rstrip(",")]
    if not words:
        return None
    words[-1] = words[-1].rstrip(",")
    words = [w[: len(w.rstrip(",")) + 1] if w.endswith(",") else w for w in words]
    return writable_step(" ".join(words), settings.max_step_words, settings.max_word_chars)


def grammar_answer(tree: TaskTree, settings: GenerationSettings) -> str | None:
    """The tree's procedure as Phase-Step answer text, or None when a step cannot be written
    or the shape exceeds the grammar's limits."""
    phases = source_phases(tree.root)
    if not phases or len(phases) > MAX_PHASES or any(len(p) > MAX_STEPS for p in phases):
        return None
    out: list[list[str]] = []
    for steps in phases:
        written = [grammar_step(s, settings) for s in steps]
        if any(w is None for w in written):
            return None
        out.append([w for w in written if w is not None])
    return render_phases(out)


def _spec(task: str) -> TaskSpec | None:
    try:
        return parse_task(task)
    except Exception:  # noqa: BLE001 - an imported summary that is no task line
        return None


def _prompt(spec: TaskSpec, source: TaskTree) -> str:
    """The Phase-Step prompt the pipeline sends for ``spec`` adapted from ``source``."""
    return phase_step_prompt(source, target_text(spec, None))


def training_pair(
    target: TaskTree, source: TaskTree, settings: GenerationSettings | None = None
) -> TrainingPair | None:
    """The pair ``build_pairs`` makes of ``target`` with ``source`` as its first neighbour, or
    None when the target's task is no task line or a step cannot be written."""
    spec = _spec(target.task)
    answer = grammar_answer(target, settings or GenerationSettings())
    if spec is None or answer is None or target.id is None or source.id is None:
        return None
    return TrainingPair(target.id, source.id, 0, _prompt(spec, source), answer)


class _Catalogue:
    """The entries by id and their task keys (computed once), and which neighbours of an entry
    may prompt its pairs: in the KB, not held out, of another task (the pipeline's holdout
    never offers the rest)."""

    def __init__(self, entries: Sequence[TaskTree], held_out: dict[str, str]) -> None:
        self.by_id = {e.id: e for e in entries if e.id is not None}
        self.keys = {entry_id: task_key_of(e.task) for entry_id, e in self.by_id.items()}
        self.held_out = held_out

    def offered(
        self, neighbours: Iterable[tuple[str, float]], key: TaskKey
    ) -> Iterator[tuple[TaskTree, float]]:
        """The ``neighbours`` (id, similarity) that may prompt a pair of a task with ``key``."""
        for i, similarity in neighbours:
            if i in self.by_id and i not in self.held_out and self.keys[i] != key:
                yield self.by_id[i], similarity


def build_pairs(
    entries: Sequence[TaskTree],
    ranked: dict[str, Sequence[tuple[str, float]]],
    *,
    held_out: dict[str, str],
    sources_per_entry: int = 1,
    source_below: float | None = None,
    settings: GenerationSettings | None = None,
) -> PairSet:
    """The pairs of ``entries``. ``ranked`` maps each entry id to the (KB id, similarity) pairs
    retrieval returns for its task, best first (``rank_neighbours``); same-task entries and
    ``held_out`` ones are skipped there, as the pipeline's holdout skips them, and so are
    neighbours at or above ``source_below`` when it is given."""
    settings = settings or GenerationSettings()
    catalogue = _Catalogue(entries, held_out)
    pairs: list[TrainingPair] = []
    unreadable: list[str] = []
    inexpressible: list[str] = []
    for entry in entries:
        assert entry.id is not None
        if entry.id in held_out:
            continue
        spec = _spec(entry.task)
        if spec is None:
            unreadable.append(entry.id)
            continue
        answer = grammar_answer(entry, settings)
        if answer is None:
            inexpressible.append(entry.id)
            continue
        sources: list[TaskTree] = []
        for source, similarity in catalogue.offered(ranked.get(entry.id, ()), spec.key):
            if len(sources) == sources_per_entry:
                break
            if source_below is None or similarity < source_below:
                sources.append(source)
        for rank, source in enumerate(sources):
            assert source.id is not None
            pairs.append(TrainingPair(entry.id, source.id, rank, _prompt(spec, source), answer))
    return PairSet(tuple(pairs), dict(held_out), tuple(unreadable), tuple(inexpressible))


def learned_order(
    entries: Sequence[TaskTree],
    ranked: dict[str, Sequence[tuple[str, float]]],
    retriever: object,
    *,
    held_out: dict[str, str],
    ranker: object = None,
) -> dict[str, list[tuple[str, float]]]:
    """``ranked`` with each entry's neighbours in the learned source ranker's order, as the
    pipeline orders the sources of a task the KB does not hold: the entry's own task's entries
    and the ``held_out`` ones are left out first (they never prompt a pair), then the ranker
    re-orders the first ``source_ranker.DEPTH`` of the rest (default ranker: the shipped one)."""
    catalogue = _Catalogue(entries, held_out)
    out: dict[str, list[tuple[str, float]]] = {}
    for entry in entries:
        if entry.id is None or entry.id in held_out or (spec := _spec(entry.task)) is None:
            continue
        found: list[tuple[TaskTree, float | None]] = list(
            catalogue.offered(ranked.get(entry.id, ()), spec.key)
        )
        if found:
            order = ranked_sources(retriever, spec, found, ranker)
            out[entry.id] = [(tree.id, score) for tree, score in order if tree.id is not None]
    return out


def rank_neighbours(
    entries: Iterable[TaskTree], retriever: object, depth: int
) -> dict[str, list[tuple[str, float]]]:
    """Entry id -> the (id, similarity) pairs retrieval ranks for the entry's task (the
    pipeline's query text, ``TaskSpec.core``, and its rounding of the score), best first,
    ``depth`` deep, in one batched encoder call."""
    items = [(e.id, spec.core) for e in entries if e.id and (spec := _spec(e.task)) is not None]
    results = retriever.search_many([q for _, q in items], depth, normalize=False)  # type: ignore[attr-defined]
    return {
        entry_id: [(i, round(score, SCORE_DIGITS)) for i, score in found]
        for (entry_id, _), found in zip(items, results)
    }
