"""FAISS index over KB tree vectors, persisted with a manifest and rebuilt when stale.

Exact inner-product search (``IndexFlatIP``) on unit vectors is cosine similarity with no
approximation; it is used up to ``FLAT_LIMIT`` vectors, where one query scans ~30 MB in a few
milliseconds. Above that an HNSW graph (``IndexHNSWFlat``, inner product) keeps queries
sub-millisecond at a small recall cost (``scripts/bench_index.py`` measures both).

The index lives in ``config.cache_dir()/index/<key>/`` (the shipped ``kb/`` may be read-only),
``key`` derived from the KB folder's absolute path. ``manifest.json`` records the encoder id, the
embedding version, the KB content hash, the program version and the entry ids; any mismatch
means the index is rebuilt. Files are written atomically, the manifest last.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from localbt.config import VERSION, cache_dir
from localbt.errors import KBError
from localbt.files import atomic_write_bytes, atomic_write_text

if TYPE_CHECKING:
    import numpy as np

#: Up to this many vectors the index is exact (flat); above it, HNSW.
FLAT_LIMIT = 20_000
HNSW_M = 32
HNSW_EF_CONSTRUCTION = 80
HNSW_EF_SEARCH = 128

MANIFEST = "manifest.json"
INDEX_FILE = "vectors.faiss"
MANIFEST_FORMAT = "localbt.index/1"


@dataclass
class VectorIndex:
    """A FAISS index plus the row -> entry id map and the raw vectors (for exact re-scoring)."""

    ids: list[str]
    vectors: np.ndarray
    faiss_index: Any
    kind: str

    @classmethod
    def build(cls, ids: list[str], vectors: np.ndarray, kind: str = "auto") -> VectorIndex:
        """``kind``: "flat", "hnsw", or "auto" (flat up to ``FLAT_LIMIT`` vectors)."""
        import faiss
        import numpy as np

        if len(ids) != len(vectors):
            raise KBError(f"index: {len(ids)} ids but {len(vectors)} vectors")
        vecs = np.ascontiguousarray(vectors, dtype=np.float32)
        dim = int(vecs.shape[1]) if vecs.ndim == 2 else 0
        if kind == "auto":
            kind = "flat" if len(ids) <= FLAT_LIMIT else "hnsw"
        if kind == "flat":
            index = faiss.IndexFlatIP(dim)
        elif kind == "hnsw":
            index = faiss.IndexHNSWFlat(dim, HNSW_M, faiss.METRIC_INNER_PRODUCT)
            index.hnsw.efConstruction = HNSW_EF_CONSTRUCTION
            index.hnsw.efSearch = HNSW_EF_SEARCH
        else:
            raise KBError(f"index: unknown kind {kind!r} (flat, hnsw or auto)")
        if len(vecs):
            index.add(vecs)
        return cls(ids=list(ids), vectors=vecs, faiss_index=index, kind=kind)

    def search(self, queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(scores, rows) of the ``k`` nearest rows per query; rows are -1 past the end."""
        import numpy as np

        q = np.ascontiguousarray(np.atleast_2d(queries), dtype=np.float32)
        k = max(1, min(k, len(self.ids)))
        scores, rows = self.faiss_index.search(q, k)
        return scores, rows

    def to_bytes(self) -> bytes:
        import faiss

        return bytes(faiss.serialize_index(self.faiss_index))

    @classmethod
    def from_bytes(cls, data: bytes, ids: list[str], kind: str) -> VectorIndex:
        import faiss
        import numpy as np

        index = faiss.deserialize_index(np.frombuffer(data, dtype=np.uint8))
        if kind == "hnsw":
            index.hnsw.efSearch = HNSW_EF_SEARCH
        vecs = _reconstruct_all(index)
        if index.ntotal != len(ids):
            raise KBError(
                f"index holds {index.ntotal} vectors but the manifest lists {len(ids)} ids"
            )
        return cls(ids=ids, vectors=vecs, faiss_index=index, kind=kind)


def _reconstruct_all(index: Any) -> np.ndarray:
    import numpy as np

    if index.ntotal == 0:
        return np.zeros((0, index.d), dtype=np.float32)
    return np.asarray(index.reconstruct_n(0, index.ntotal), dtype=np.float32)


# --- persistence ------------------------------------------------------------------------------


def index_dir(kb_path: str | Path) -> Path:
    """Where the index of the KB at ``kb_path`` is cached."""
    key = hashlib.sha256(str(Path(kb_path).resolve()).encode("utf-8")).hexdigest()[:16]
    return cache_dir() / "index" / key


def expected_manifest(
    content_hash: str, encoder_id: str, embedding_version: str, ids: list[str]
) -> dict[str, Any]:
    return {
        "format": MANIFEST_FORMAT,
        "program_version": VERSION,
        "encoder": encoder_id,
        "embedding": embedding_version,
        "kb_content_hash": content_hash,
        "ids": ids,
    }


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The cached index's manifest; anything but a JSON object (``[1]``, garbage) means no cache."""
    try:
        data = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) else None


def is_fresh(manifest: dict[str, Any] | None, expected: dict[str, Any]) -> bool:
    """A persisted index is usable only when every identity field matches."""
    if not manifest:
        return False
    return all(manifest.get(k) == v for k, v in expected.items())


def save(folder: Path, index: VectorIndex, expected: dict[str, Any]) -> Path:
    """Write the index then its manifest (a crash in between leaves a stale, not a wrong, index)."""
    atomic_write_bytes(folder / INDEX_FILE, index.to_bytes())
    dim = int(index.vectors.shape[1])
    manifest = dict(expected, kind=index.kind, count=len(index.ids), dim=dim)
    atomic_write_text(folder / MANIFEST, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return folder


def load(folder: Path, expected: dict[str, Any]) -> VectorIndex | None:
    """The persisted index when fresh, else None."""
    manifest = read_manifest(folder)
    if not is_fresh(manifest, expected):
        return None
    assert manifest is not None
    try:
        data = (folder / INDEX_FILE).read_bytes()
        kind = str(manifest.get("kind", "flat"))
        return VectorIndex.from_bytes(data, list(manifest["ids"]), kind)
    except (OSError, RuntimeError, KBError, KeyError, TypeError, ValueError):
        return None
