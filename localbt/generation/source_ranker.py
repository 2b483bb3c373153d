"""Source choice by what a procedure covers: a learned re-ranking of retrieval's first candidates.

Retrieval ranks KB entries by how alike the task lines read, so for a task the KB does not hold
it often returns the same object under another activity ("Fold the laundry" <- "Do the
laundry", "Paint a wall" <- "Wash a painted wall") while a procedure of the same activity sits a
few places lower. The ranker re-orders retrieval's first ``DEPTH`` candidates with a linear score
over signals a task line and a candidate give without any model call (``FEATURES``): the parts
of the hybrid retrieval score, whether the candidate's task has the target's verb and its steps
name the target's verb and subject, how much of its steps the other candidates share, how
long it is, and a few products of the verb signals with the closeness signals (a linear score
alone cannot say "the same verb counts most when the object is close too").

The weights are learned from the knowledge base itself (``localbt.training.ranker``): every entry
is a target, its retrieved neighbours (same-task entries left out, as ``--holdout`` leaves them)
are the candidates, and the better candidate is the one whose steps do more of the entry's own
actions (its step verbs). The shipped file (``localbt/data/source-ranker.json``) was trained
with every evaluation task's entries left out, so the held-out measure stays honest.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

from localbt.errors import UsageError
from localbt.generation.prompts import source_phases
from localbt.taskspec import TaskKey, TaskSpec, retrieval_text, task_key_of
from localbt.text import step_words, subject_words
from localbt.tree import TaskTree

#: Bumped whenever a feature's definition changes: a ranker file of another version is refused.
FEATURE_VERSION = "source-rank/2"
FORMAT = "localbt.source-ranker/1"
#: How many of retrieval's candidates the ranker re-orders (and the scale of the rank feature).
DEPTH = 10
SHIPPED_FILE = "source-ranker.json"

FEATURES: tuple[str, ...] = (
    "retrieval",  # the hybrid retrieval score
    "task_cosine",  # cosine of the target with the candidate's task line
    "body_cosine",  # cosine of the target with the candidate's node names
    "lexical",  # BM25 of the target over the candidate, normalized by the best
    "same_verb",  # the candidate's task has the target's verb ("Fold" / "Fold")
    "verb_in_steps",  # the candidate's steps use the target's verb
    "subject_overlap",  # Jaccard of the two tasks' subject words
    "subject_in_steps",  # share of the target's subject words the candidate's steps name
    "agreement",  # mean share of the candidate's step words that each other candidate uses
    "log_steps",  # log(1 + number of steps)
    "rank",  # -(retrieval rank) / DEPTH
    # Products: the same activity weighs more when the candidate is also close in words.
    "same_verb_x_task_cosine",
    "same_verb_x_body_cosine",
    "same_verb_x_lexical",
    "same_verb_x_subject_in_steps",
    "same_verb_x_retrieval",
    "verb_in_steps_x_subject_in_steps",
)
#: The products above, as (left, right) feature names.
_PRODUCTS = tuple(tuple(name.split("_x_")) for name in FEATURES if "_x_" in name)

#: Words too common in steps to say anything about what a procedure covers.
_FILLER = frozenset("a an the of to and in on with for into from at by onto it its is be".split())


def procedure_steps(tree: TaskTree) -> list[str]:
    """The step texts of a KB procedure, phase by phase, as the prompt shows them."""
    return [step for phase in source_phases(tree.root) for step in phase]


def procedure_words(tree: TaskTree) -> frozenset[str]:
    """The words a procedure's steps use (plural ``s`` dropped, filler words left out)."""
    steps = procedure_steps(tree)
    return frozenset().union(*(step_words(s) for s in steps)) - _FILLER if steps else frozenset()


@dataclass(frozen=True)
class Retrieved:
    """One retrieved entry, with what retrieval said about it (a ranker's candidate; not
    ``selection.Candidate``, which is a decoded fragment)."""

    tree: TaskTree
    score: float
    views: tuple[float, float, float]  # task cosine, body cosine, normalized BM25


def features(target: TaskSpec, candidates: Sequence[Retrieved]) -> list[list[float]]:
    """One row of ``FEATURES`` per candidate, in the candidates' (retrieval) order."""
    verb = target.key[0] if target.key else ""
    subject = subject_words(target.core)
    words = [procedure_words(c.tree) for c in candidates]
    rows: list[list[float]] = []
    for j, (candidate, own_words) in enumerate(zip(candidates, words)):
        key: TaskKey = task_key_of(candidate.tree.task) or ()
        their_subject = subject_words(retrieval_text(candidate.tree.task))
        others = [w for k, w in enumerate(words) if k != j]
        agreement = (
            sum(len(own_words & w) for w in others) / (len(others) * max(1, len(own_words)))
            if others
            else 0.0
        )
        row = [
            candidate.score,
            *candidate.views,
            1.0 if verb and key and key[0] == verb else 0.0,
            1.0 if verb and verb in own_words else 0.0,
            len(subject & their_subject) / max(1, len(subject | their_subject)),
            len(subject & own_words) / max(1, len(subject)),
            agreement,
            math.log1p(len(procedure_steps(candidate.tree))),
            -j / DEPTH,
        ]
        named = dict(zip(FEATURES, row))
        rows.append(row + [named[left] * named[right] for left, right in _PRODUCTS])
    return rows


@dataclass(frozen=True)
class SourceRanker:
    """A linear score over standardized ``FEATURES``; ``about`` says how it was trained.

    ``sure``: when retrieval's first candidate scores at least this (hybrid score), it stays
    first. So close a match is the task in other words ("Desktop computer assembly" ->
    "Desktop assembly", 0.91), and there the linear score, which never saw such pairs in
    training (same-task entries are left out there), can only be wrong; the cross-validated
    figure is the same with it (docs/retrieval.md)."""

    weights: tuple[float, ...]
    mean: tuple[float, ...]
    scale: tuple[float, ...]
    about: dict[str, Any]
    sure: float = 1.0

    def scores(self, rows: Sequence[Sequence[float]]) -> list[float]:
        """The ranker's score of each feature row (higher: the better source)."""
        return [
            round(
                sum(
                    w * (x - m) / s for w, x, m, s in zip(self.weights, row, self.mean, self.scale)
                ),
                9,
            )
            for row in rows
        ]

    def order(self, target: TaskSpec, candidates: Sequence[Retrieved]) -> list[int]:
        """Candidate positions, best source first; ties keep retrieval's order."""
        ranked = self.order_rows(features(target, candidates[:DEPTH]))
        return ranked + list(range(len(ranked), len(candidates)))

    def order_rows(self, rows: Sequence[Sequence[float]]) -> list[int]:
        """``order`` for ready feature rows (retrieval's order in, positions out)."""
        scores = self.scores(rows)
        ranked = sorted(range(len(scores)), key=lambda i: (-scores[i], i))
        if ranked and ranked[0] != 0 and rows[0][0] >= self.sure:
            ranked.remove(0)
            ranked.insert(0, 0)
        return ranked

    def to_json(self) -> str:
        """The ranker file's text (sorted keys, so the same ranker is the same bytes)."""
        data = {
            "format": FORMAT,
            "feature_version": FEATURE_VERSION,
            "features": list(FEATURES),
            "weights": list(self.weights),
            "mean": list(self.mean),
            "scale": list(self.scale),
            "sure": self.sure,
            "about": self.about,
        }
        return json.dumps(data, indent=2, sort_keys=True) + "\n"


def parse_ranker(text: str, source: str) -> SourceRanker:
    """A ranker from its file's text; a file of another format or feature set is an error
    that names ``source``."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(
            f"source ranker {source}: not JSON ({exc.msg}, line {exc.lineno})"
        ) from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UsageError(f"source ranker {source}: not a {FORMAT} file")
    if data.get("feature_version") != FEATURE_VERSION or data.get("features") != list(FEATURES):
        raise UsageError(
            f"source ranker {source}: made for other features ({data.get('feature_version')!r}) "
            f"than this localbt computes ({FEATURE_VERSION!r}, {len(FEATURES)} features); "
            "train it again (localbt train-ranker)"
        )
    vectors = []
    for name in ("weights", "mean", "scale"):
        values = data.get(name)
        if (
            not isinstance(values, list)
            or len(values) != len(FEATURES)
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)
        ):
            raise UsageError(
                f"source ranker {source}: {name!r} must be {len(FEATURES)} finite numbers"
            )
        vectors.append(tuple(float(v) for v in values))
    if any(s <= 0 for s in vectors[2]):
        raise UsageError(f"source ranker {source}: every 'scale' must be positive")
    sure = data.get("sure", 1.0)
    if isinstance(sure, bool) or not isinstance(sure, (int, float)) or not math.isfinite(sure):
        raise UsageError(f"source ranker {source}: 'sure' must be a number")
    about = data.get("about") if isinstance(data.get("about"), dict) else {}
    return SourceRanker(vectors[0], vectors[1], vectors[2], about, float(sure))


def load_ranker(path: str | Path) -> SourceRanker:
    """The ranker in ``path``."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"source ranker {path}: cannot read it ({exc})") from None
    return parse_ranker(text, str(path))


@lru_cache(maxsize=1)
def shipped_ranker() -> SourceRanker:
    """The ranker packaged with localbt (``localbt/data/source-ranker.json``)."""
    text = (resources.files("localbt.data") / SHIPPED_FILE).read_text(encoding="utf-8")
    return parse_ranker(text, f"localbt/data/{SHIPPED_FILE}")


def shipped_ranker_sha256() -> str:
    """The shipped ranker file's sha256 (for manifests)."""
    import hashlib

    data = (resources.files("localbt.data") / SHIPPED_FILE).read_bytes()
    return hashlib.sha256(data).hexdigest()
