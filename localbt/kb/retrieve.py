"""Automatic source-task selection (paper 3.3): the KB tree most similar to the target.

The target is first reduced to its core verb-object phrase (``localbt.taskspec.parse_task``:
"Make coffee with coffee machine in 5 phases" -> "Make coffee"); the tool and the phase count go
on to the prompt, not into retrieval. Entries are ranked by the hybrid score of
``localbt.kb.embedding`` (dense cosine over the FAISS index + normalized BM25); ties are broken
by id so the same query always gives the same ranking.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from localbt.encoder import Encoder, get_encoder
from localbt.errors import KBError
from localbt.kb import index as kbindex
from localbt.kb.embedding import (
    BM25,
    EMBEDDING_VERSION,
    VIEWS,
    Weights,
    embed_trees,
    tokenize,
    tree_text,
    weights_for,
)
from localbt.kb.store import KnowledgeBase, load_kb
from localbt.taskspec import TaskSpec, retrieval_text
from localbt.tree import TaskTree

if TYPE_CHECKING:
    import numpy as np

#: Scores are rounded so that printed rankings are the same bytes on every run.
SCORE_DIGITS = 6

#: With an approximate index, the dense and lexical top lists are merged from this many each.
CANDIDATES = 64


def _id_ranks(ids: Sequence[str]) -> np.ndarray:
    """Position of each id in sorted order: the tie-breaker of equal scores."""
    import numpy as np

    ranks = np.empty(len(ids), dtype=np.int64)
    ranks[np.argsort(np.array(ids, dtype=object), kind="stable")] = np.arange(len(ids))
    return ranks


class Retriever:
    """Ranks KB entries for a query; builds or loads the persisted index on construction."""

    def __init__(
        self,
        kb: KnowledgeBase,
        *,
        encoder: Encoder | None = None,
        weights: Weights | None = None,
        persist: bool = True,
        kind: str = "auto",
    ) -> None:
        if not kb.entries:
            raise KBError(f"knowledge base {kb.path} is empty")
        if encoder is None:
            encoder = get_encoder()
        self.kb = kb
        self.encoder = encoder
        self.weights = weights
        self.ids = list(kb.entries)
        texts = [tree_text(t) for t in kb.entries.values()]
        rows = [i for i in self.ids for _ in range(VIEWS)]
        expected = kbindex.expected_manifest(kb.content_hash, encoder.id, EMBEDDING_VERSION, rows)
        folder = kbindex.index_dir(kb.path)
        loaded = kbindex.load(folder, expected) if persist else None
        self.rebuilt = loaded is None
        if loaded is None:
            loaded = kbindex.VectorIndex.build(rows, embed_trees(texts, encoder), kind=kind)
            if persist:
                try:
                    kbindex.save(folder, loaded, expected)
                except OSError:
                    pass  # an unwritable cache only costs a rebuild next time
        self.index = loaded
        self.index_path = folder
        self.bm25 = BM25(tokenize(t.lexical) for t in texts)
        self._id_rank = _id_ranks(self.ids)

    @classmethod
    def from_parts(
        cls, ids: list[str], index: kbindex.VectorIndex, bm25: BM25, encoder: Encoder
    ) -> Retriever:
        """A retriever over ready parts, with no KB behind it (benchmarks of large indexes)."""
        self = cls.__new__(cls)
        self.kb = None  # type: ignore[assignment]
        self.encoder, self.weights, self.ids = encoder, None, list(ids)
        self.index, self.bm25, self.rebuilt = index, bm25, False
        self.index_path = Path()
        self._id_rank = _id_ranks(self.ids)
        return self

    # -- ranking -------------------------------------------------------------------------------

    def _rank(self, text: str, qvec: np.ndarray, k: int) -> list[tuple[str, float]]:
        import numpy as np

        tokens = tokenize(text)
        w = self.weights or weights_for(tokens)
        lex = self.bm25.scores(tokens)
        top = float(lex.max()) if lex.size else 0.0
        lexn = lex / top if top > 0 else lex
        n = len(self.ids)
        if self.index.kind == "flat":
            entries = np.arange(n)
            cos = (self.index.vectors @ qvec).reshape(n, VIEWS)  # columns: task, body
        else:  # approximate: re-score the union of the dense and lexical candidate lists
            _, ann = self.index.search(qvec[None, :], VIEWS * max(CANDIDATES, 4 * k))
            m = min(CANDIDATES, n)
            lex_top = np.argpartition(-lex, m - 1)[:m] if m < n else np.arange(n)
            entries = np.union1d(ann[0][ann[0] >= 0] // VIEWS, lex_top)
            cos = self.index.vectors.reshape(n, VIEWS, -1)[entries] @ qvec
        dense = w.task * cos[:, 0] + (1.0 - w.task) * cos[:, 1]
        score = np.round(w.alpha * dense + (1.0 - w.alpha) * lexn[entries], SCORE_DIGITS)
        if k < len(score):  # keep every entry tied with the k-th best, then order exactly
            kth = np.partition(score, len(score) - k)[len(score) - k]
            keep = np.flatnonzero(score >= kth)
            entries, score = entries[keep], score[keep]
        order = np.lexsort((self._id_rank[entries], -score))[:k]
        return [(self.ids[int(entries[i])], float(score[i])) for i in order]

    def search(self, query: str, k: int = 5, *, normalize: bool = True) -> list[tuple[str, float]]:
        """The ``k`` best (entry id, score) pairs, best first."""
        return self.search_many([query], k, normalize=normalize)[0]

    def search_many(
        self, queries: Sequence[str], k: int = 5, *, normalize: bool = True
    ) -> list[list[tuple[str, float]]]:
        """``search`` for many queries with one batched encoder call."""
        if k < 1:
            raise KBError(f"k must be at least 1, got {k}")
        texts = [retrieval_text(q) if normalize else q.strip() for q in queries]
        for q, t in zip(queries, texts):
            if not t:
                raise KBError(f"empty query {q!r}")
        qvecs = self.encoder.encode(texts)
        return [self._rank(t, v, k) for t, v in zip(texts, qvecs)]

    @functools.cached_property
    def _position(self) -> dict[str, int]:
        """Entry id -> its row, made on first use."""
        return {entry_id: i for i, entry_id in enumerate(self.ids)}

    def view_scores(self, query: str, entry_ids: Sequence[str]) -> list[tuple[float, float, float]]:
        """(cosine with the task line, cosine with the body, normalized BM25) of each entry for
        ``query`` (a core phrase, as ``search(..., normalize=False)`` takes it): the parts the
        hybrid score mixes, which the learned source ranker weighs for itself. The query's
        vector comes from the encoder's cache when ``search`` has just embedded it."""
        text = query.strip()
        if not text:
            raise KBError(f"empty query {query!r}")
        qvec = self.encoder.encode([text])[0]
        lex = self.bm25.scores(tokenize(text))
        top = float(lex.max()) if lex.size else 0.0
        vectors = self.index.vectors.reshape(len(self.ids), VIEWS, -1)
        out = []
        for entry_id in entry_ids:
            i = self._position[entry_id]
            views = vectors[i] @ qvec
            lexical = float(lex[i]) / top if top > 0 else 0.0
            out.append(
                (
                    round(float(views[0]), SCORE_DIGITS),
                    round(float(views[1]), SCORE_DIGITS),
                    round(lexical, SCORE_DIGITS),
                )
            )
        return out

    def select(self, spec: TaskSpec) -> tuple[TaskTree, float]:
        """The source tree for a parsed target task and its similarity score."""
        best_id, score = self.search(spec.core, 1, normalize=False)[0]
        return self.kb.get(best_id), score


_CACHE: dict[tuple[str, str], Retriever] = {}
_LOCK = threading.Lock()


def get_retriever(kb_dir: str | Path | None = None) -> Retriever:
    """The process-wide retriever of a KB folder (rebuilt if the folder's content changed)."""
    kb = load_kb(kb_dir)
    key = (str(kb.path.resolve()), kb.content_hash)
    with _LOCK:
        found = _CACHE.get(key)
        if found is None:
            found = Retriever(kb)
            _CACHE[key] = found
        return found
