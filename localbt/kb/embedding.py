"""The behavior-tree embedding: what text of a tree is embedded, and the lexical side of retrieval.

Design (measured alternatives in ``docs/retrieval.md``):

* **Dense views (two vectors per tree).** ``Enc(task)``: the task line alone;
  ``Enc(body)``: the humanized names of the tree's nodes and their port values
  (``ComputePathToPose goal="{goal}"`` -> "Compute path to pose, Goal goal"), de-duplicated in
  tree order. A query mixes the two cosines with weights that depend on its length: short
  targets such as "Desktop assembly" match the task line, long summaries match the body.
  Descriptions and XML comments go to the lexical view only: embedded, they crowd the node
  names out of the encoder's 256-token window (measured: body recall@5 0.50 -> 0.23).
* **Lexical view.** BM25 over identifier-aware tokens: camelCase and snake_case identifiers are
  split *and* kept whole (``GridBased`` -> gridbased, grid, based), numbers are normalized
  (``1.0`` -> 1), a light suffix stemmer folds plurals/tenses. Port values, IDs and comments are
  what distinguish near-identical navigation trees, and a sentence encoder blurs exactly those.
* **Hybrid.** ``alpha * dense + (1 - alpha) * bm25 / max_bm25(query)``; see ``Weights``.

Imported BehaviorTree.CPP entries are embedded from their full tree (kept in the entry under
``btcpp_xml``), not from the 3-layer summary shown to the language model.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from localbt.encoder import Encoder
from localbt.formats.btcpp_read import from_xml
from localbt.tree import Node, TaskTree, walk

if TYPE_CHECKING:
    import numpy as np

#: Bumped whenever the text or weighting below changes: persisted indexes then rebuild.
EMBEDDING_VERSION = "tree-embed/7"  # 7: one text per encoder pass (bit-stable vectors)

@dataclass(frozen=True)
class Weights:
    """How one query mixes the tree's two vectors and the lexical score.

    ``score = alpha * (task * cos(q, task_vec) + (1 - task) * cos(q, body_vec))
    + (1 - alpha) * bm25 / max_bm25(query)``
    """

    task: float
    alpha: float


#: Short one-line targets ("Desktop assembly") name a task: they are compared mostly with the
#: entry's task line, and barely with BM25, because BM25 normalized by its per-query maximum
#: turns one shared word ("coffee" in "Coffee table assembly") into a full score.
SHORT = Weights(task=0.9, alpha=0.95)
#: Long descriptions (tree summaries) describe the procedure: they are compared with the body,
#: and BM25 gets half the say because identifiers, port values and numbers decide between
#: near-identical trees and a sentence encoder blurs exactly those.
LONG = Weights(task=0.0, alpha=0.5)
SHORT_QUERY_TOKENS = 12


def weights_for(query_tokens: Sequence[str]) -> Weights:
    """The weights for a query, given its lexical tokens."""
    return SHORT if len(query_tokens) <= SHORT_QUERY_TOKENS else LONG


BM25_K1 = 2.0
BM25_B = 0.75

#: Words that carry no retrieval signal in task texts and tree summaries.
STOPWORDS: frozenset[str] = frozenset(
    "a an the of to and in is it its that this for by with as on be are then if or which "
    "robot robots tree behavior behaviour uses using use first into from at".split()
)

_IDENT = re.compile(r"[A-Za-z][A-Za-z0-9_]*|\d+(?:\.\d+)?")
_SEPARATORS = re.compile(r"[\s_\-]+")


def _is_upper(c: str) -> bool:
    return "A" <= c <= "Z"


def _is_lower(c: str) -> bool:
    return "a" <= c <= "z"


def _camel_spaced(text: str) -> str:
    """A space at every camel-case boundary (``aB`` -> ``a B``, ``HTTPServer`` -> ``HTTP Server``).

    One pass, linear in the text: a backtracking regex took quadratic time on a run of capitals
    (40k capitals, 25 s). Boundaries are found left to right without overlap.
    """
    n = len(text)
    run_end = [0] * (n + 1)  # run_end[i]: where the run of capitals starting at i ends
    run_end[n] = n
    for i in range(n - 1, -1, -1):
        run_end[i] = run_end[i + 1] if _is_upper(text[i]) else i
    out: list[str] = []
    i = 0
    while i < n:
        c = text[i]
        if (_is_lower(c) or "0" <= c <= "9") and i + 1 < n and _is_upper(text[i + 1]):
            out.append(f"{c} {text[i + 1]}")
            i += 2
            continue
        end = run_end[i]
        if end - i >= 2 and end < n and _is_lower(text[end]):
            out.append(f"{text[i:end - 1]} {text[end - 1:end + 1]}")
            i = end + 1
            continue
        out.append(c)
        i += 1
    return "".join(out)


def xml_comments(text: str) -> list[str]:
    """The text of every ``<!-- ... -->`` in ``text``, in one linear pass."""
    found: list[str] = []
    i = 0
    while (start := text.find("<!--", i)) >= 0:
        end = text.find("-->", start + 4)
        if end < 0:
            break
        found.append(text[start + 4:end])
        i = end + 3
    return found


def split_identifier(text: str) -> list[str]:
    """``ComputePathToPose`` -> [Compute, Path, To, Pose]; ``is_ok`` -> [is, ok]."""
    return [p for p in _SEPARATORS.split(_camel_spaced(text)) if p]


def humanize(identifier: str) -> str:
    """An identifier as a sentence-case phrase: "ComputePathToPose" -> "Compute path to pose".

    Text that already contains spaces is returned stripped, so step texts pass unchanged.
    """
    text = identifier.strip().strip("{}")
    if " " in text:
        return text
    words = split_identifier(text)
    if not words:
        return text
    phrase = " ".join(w if (w.isupper() and len(w) > 1) else w.lower() for w in words)
    return phrase[:1].upper() + phrase[1:]


def _stem(word: str) -> str:
    """Fold inflections so "assemble"/"assembly"/"assembling" and "battery"/"batteries" meet."""
    for suffix in ("ing", "ies", "ed", "es", "s"):
        if len(word) > 4 and word.endswith(suffix):
            word = word[: -len(suffix)]
            break
    if len(word) > 4 and word[-1] in "eyi":
        word = word[:-1]
    return word


def tokenize(text: str) -> list[str]:
    """Lexical tokens: identifiers split and kept whole, numbers normalized, light stemming."""
    out: list[str] = []
    for raw in _IDENT.findall(text):
        if raw[0].isdigit():
            out.append(str(float(raw)).rstrip("0").rstrip("."))
            continue
        parts = split_identifier(raw)
        if len(parts) > 1:
            out.append(raw.lower().replace("_", ""))
        out.extend(p.lower() for p in parts)
    return [_stem(w) for w in out if w not in STOPWORDS]


# --- what of a tree is embedded ---------------------------------------------------------------


@dataclass(frozen=True)
class TreeText:
    """The texts retrieval sees for one tree."""

    task: str
    body: str
    lexical: str


def _node_phrases(root: Node) -> list[str]:
    phrases: list[str] = []
    for _, node in walk(root):
        phrases.append(humanize(node.id or node.name if node.is_leaf else node.type))
        if node.name and node.name != (node.id or node.type):
            phrases.append(humanize(node.name))
        for key, value in node.ports:
            if key in ("ID", "name"):
                continue
            phrases.append(f"{humanize(key)} {value.strip('{}')}".strip())
    return list(dict.fromkeys(p for p in phrases if p))


def full_root(tree: TaskTree) -> tuple[Node, list[str]]:
    """The tree to embed and its XML comments: the kept BehaviorTree.CPP original if any."""
    xml = tree.extra.get("btcpp_xml") if tree.extra else None
    if isinstance(xml, str) and xml.strip():
        comments = [c.strip() for c in xml_comments(xml) if c.strip()]
        chosen = tree.extra.get("btcpp_tree")
        return from_xml(xml, source=f"kb entry {tree.id}",
                        tree=chosen if isinstance(chosen, str) else None).root, comments
    return tree.root, []


def tree_text(tree: TaskTree) -> TreeText:
    """Task line, dense body and lexical document of a KB tree."""
    root, comments = full_root(tree)
    task = tree.task
    phrases = _node_phrases(root)
    if root is tree.root:
        phrases = phrases[1:]  # the root's name repeats the task
    body = ", ".join(phrases)
    raw_ids = " ".join(
        " ".join([n.id or n.type, n.name] + [f"{k} {v}" for k, v in n.ports]) for _, n in walk(root)
    )
    lexical = " ".join([task, tree.description or "", " ".join(comments), body, raw_ids])
    return TreeText(task=task, body=body, lexical=lexical)


#: Vectors per tree in the index: row ``VIEWS * j`` is entry j's task, the next its body.
VIEWS = 2


def embed_trees(texts: Sequence[TreeText], encoder: Encoder) -> np.ndarray:
    """(VIEWS * n, dim) unit vectors: task and body embedding of each tree, interleaved."""
    import numpy as np

    if not texts:
        return np.zeros((0, encoder.dim), dtype=np.float32)
    t = encoder.encode([x.task for x in texts])
    b = encoder.encode([x.body or x.task for x in texts])
    out = np.empty((VIEWS * len(texts), t.shape[1]), dtype=np.float32)
    out[0::2] = t
    out[1::2] = b
    return out


# --- BM25 -------------------------------------------------------------------------------------


class BM25:
    """Okapi BM25 over an inverted index of numpy postings (fast enough for 10^5 documents)."""

    def __init__(
        self, documents: Iterable[Sequence[str]], k1: float = BM25_K1, b: float = BM25_B
    ) -> None:
        import numpy as np

        docs = [list(d) for d in documents]
        self.n = len(docs)
        lengths = np.array([len(d) for d in docs], dtype=np.float32)
        avg = float(lengths.mean()) if self.n else 1.0
        postings: dict[str, dict[int, int]] = {}
        for j, doc in enumerate(docs):
            for w in doc:
                row = postings.setdefault(w, {})
                row[j] = row.get(j, 0) + 1
        self._terms: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for w, row in postings.items():
            ids = np.fromiter(row.keys(), dtype=np.int64, count=len(row))
            tf = np.fromiter(row.values(), dtype=np.float32, count=len(row))
            idf = math.log(1.0 + (self.n - len(row) + 0.5) / (len(row) + 0.5))
            norm = k1 * (1.0 - b + b * lengths[ids] / max(avg, 1e-9))
            self._terms[w] = (ids, (idf * tf * (k1 + 1.0) / (tf + norm)).astype(np.float32))

    def scores(self, query_tokens: Sequence[str]) -> np.ndarray:
        """BM25 score of every document for one query (each query term counted once)."""
        import numpy as np

        out = np.zeros(self.n, dtype=np.float32)
        for w in sorted(set(query_tokens)):
            hit = self._terms.get(w)
            if hit is not None:
                out[hit[0]] += hit[1]  # a term's postings name each document once
        return out
