"""FAISS index over KB tree vectors, persisted with a manifest and rebuilt when stale.

Exact inner-product search (``IndexFlatIP``) on unit vectors is cosine similarity with no
approximation; it is used up to ``FLAT_LIMIT`` vectors, where one query scans ~30 MB in a few
milliseconds. Above that an inverted file (``IndexIVFFlat``, inner product, ``IVF_NLIST`` cells,
``IVF_NPROBE`` of them scanned per query): on the clustered synthetic 100k-tree set of
``scripts/bench_index.py`` it finds 0.967 of the exact nearest 10 in ~4.5 ms CPU per query,
where HNSW stayed at 0.88 even with efSearch = 1024 (docs/retrieval.md). HNSW is still
available (``kind="hnsw"``).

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

#: Up to this many vectors the index is exact (flat); above it, IVF-Flat.
FLAT_LIMIT = 20_000
HNSW_M = 32
HNSW_EF_CONSTRUCTION = 80
HNSW_EF_SEARCH = 128
#: IVF-Flat: inverted lists (k-means cells) and how many of them one query scans.
IVF_NLIST = 1024
IVF_NPROBE = 192

MANIFEST = "manifest.json"
INDEX_FILE = "vectors.faiss"
MANIFEST_FORMAT = "localbt.index/1"


def auto_kind(count: int) -> str:
    """The index the KB uses for ``count`` vectors: exact up to ``FLAT_LIMIT``, else IVF-Flat."""
    return "flat" if count <= FLAT_LIMIT else "ivf"


def ivf_cells(count: int) -> int:
    """IVF cells for ``count`` vectors: ``IVF_NLIST``, fewer when a cell would get under the
    39 training points per cell that FAISS's k-means asks for."""
    return max(1, min(IVF_NLIST, count // 39))


def settings(count: int) -> dict[str, Any]:
    """What the index for ``count`` vectors is built with (a persisted one built otherwise is
    stale)."""
    kind = auto_kind(count)
    if kind == "ivf":
        return {"kind": kind, "nlist": ivf_cells(count), "nprobe": IVF_NPROBE}
    return {"kind": kind}


@dataclass
class VectorIndex:
    """A FAISS index plus the row -> entry id map and the raw vectors (for exact re-scoring)."""

    ids: list[str]
    vectors: np.ndarray
    faiss_index: Any
    kind: str

    @classmethod
    def build(cls, ids: list[str], vectors: np.ndarray, kind: str = "auto") -> VectorIndex:
        """``kind``: "flat", "ivf", "hnsw", or "auto" (``auto_kind``)."""
        import faiss
        import numpy as np

        if len(ids) != len(vectors):
            raise KBError(f"index: {len(ids)} ids but {len(vectors)} vectors")
        vecs = np.ascontiguousarray(vectors, dtype=np.float32)
        dim = int(vecs.shape[1]) if vecs.ndim == 2 else 0
        if kind == "auto":
            kind = auto_kind(len(ids))
        if kind == "flat":
            index = faiss.IndexFlatIP(dim)
        elif kind == "hnsw":
            index = faiss.IndexHNSWFlat(dim, HNSW_M, faiss.METRIC_INNER_PRODUCT)
            index.hnsw.efConstruction = HNSW_EF_CONSTRUCTION
            index.hnsw.efSearch = HNSW_EF_SEARCH
        elif kind == "ivf":
            quantizer = faiss.IndexFlatIP(dim)
            nlist = ivf_cells(len(vecs))
            index = faiss.IndexIVFFlat(quantizer, dim, nlist, faiss.METRIC_INNER_PRODUCT)
            index.cp.seed = 1234  # same cells every build
            if len(vecs):
                index.train(vecs)
            index.nprobe = min(IVF_NPROBE, nlist)
        else:
            raise KBError(f"index: unknown kind {kind!r} (flat, hnsw, ivf or auto)")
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
        elif kind == "ivf":
            index.nprobe = min(IVF_NPROBE, index.nlist)
            index.make_direct_map()  # reconstruct_n needs the row -> list map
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
        "index": settings(len(ids)),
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
