"""FAISS index: exact vs HNSW search, persistence with a manifest, rebuild when stale."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from localbt.config import REPO_DIR, VERSION
from localbt.kb import index as kbindex
from localbt.kb.retrieve import Retriever
from localbt.kb.store import load_kb

KB_DIR = REPO_DIR / "kb"


def _unit(n: int, d: int, seed: int) -> np.ndarray:
    v = np.random.default_rng(seed).standard_normal((n, d)).astype(np.float32)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_flat_is_exact_and_hnsw_is_close() -> None:
    vecs, queries = _unit(2000, 64, 1), _unit(50, 64, 2)
    ids = [f"e{i}" for i in range(len(vecs))]
    truth = np.argsort(-(queries @ vecs.T), axis=1, kind="stable")[:, :10]
    flat = kbindex.VectorIndex.build(ids, vecs, kind="auto")
    assert flat.kind == "flat"
    _, rows = flat.search(queries, 10)
    assert (rows[:, 0] == truth[:, 0]).all()
    hnsw = kbindex.VectorIndex.build(ids, vecs, kind="hnsw")
    _, approx = hnsw.search(queries, 10)
    recall = np.mean([len(set(a) & set(t)) / 10 for a, t in zip(approx, truth)])
    assert recall >= 0.9
    again = kbindex.VectorIndex.from_bytes(hnsw.to_bytes(), ids, "hnsw")
    assert np.array_equal(again.search(queries, 10)[1], approx)
    assert np.allclose(again.vectors, vecs)


def test_auto_kind_switches_above_the_limit(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(kbindex, "FLAT_LIMIT", 100)
    vecs = _unit(101, 16, 3)
    assert kbindex.VectorIndex.build([str(i) for i in range(101)], vecs).kind == "ivf"
    assert kbindex.VectorIndex.build([str(i) for i in range(100)], vecs[:100]).kind == "flat"


def test_ivf_is_close_and_persists() -> None:
    vecs, queries = _unit(8000, 32, 4), _unit(50, 32, 5)
    ids = [f"e{i}" for i in range(len(vecs))]
    truth = np.argsort(-(queries @ vecs.T), axis=1, kind="stable")[:, :10]
    ivf = kbindex.VectorIndex.build(ids, vecs, kind="ivf")
    assert ivf.faiss_index.nlist == kbindex.ivf_cells(len(vecs)) == 205  # 39 points per cell
    _, approx = ivf.search(queries, 10)
    recall = np.mean([len(set(a) & set(t)) / 10 for a, t in zip(approx, truth)])
    assert recall >= 0.95
    again = kbindex.VectorIndex.from_bytes(ivf.to_bytes(), ids, "ivf")
    assert again.faiss_index.nprobe == kbindex.IVF_NPROBE
    assert np.array_equal(again.search(queries, 10)[1], approx)
    assert np.allclose(again.vectors, vecs)


def test_index_settings_are_part_of_the_manifest(monkeypatch: pytest.MonkeyPatch) -> None:
    rows = [str(i) for i in range(kbindex.FLAT_LIMIT + 1)]
    built = kbindex.expected_manifest("h", "enc", "v", rows)
    assert built["index"] == {
        "kind": "ivf",
        "nlist": kbindex.ivf_cells(len(rows)),
        "nprobe": kbindex.IVF_NPROBE,
    }
    monkeypatch.setattr(kbindex, "IVF_NPROBE", kbindex.IVF_NPROBE + 1)
    assert not kbindex.is_fresh(built, kbindex.expected_manifest("h", "enc", "v", rows))
    assert kbindex.expected_manifest("h", "enc", "v", rows[:10])["index"] == {"kind": "flat"}


@pytest.fixture()
def small_kb(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "kb"
    folder.mkdir()
    for i in ("wheel-assembly", "desktop-assembly", "coffee-making", "floor-mopping"):
        shutil.copy(KB_DIR / f"{i}.json", folder / f"{i}.json")
    return folder


def test_index_is_persisted_with_a_manifest_and_reused(  # type: ignore[no-untyped-def]
    small_kb: Path, encoder
) -> None:
    kb = load_kb(small_kb)
    first = Retriever(kb, encoder=encoder)
    assert first.rebuilt
    manifest = json.loads((first.index_path / kbindex.MANIFEST).read_text())
    assert manifest["encoder"] == encoder.id
    assert manifest["kb_content_hash"] == kb.content_hash
    assert manifest["program_version"] == VERSION
    assert manifest["kind"] == "flat" and manifest["count"] == 2 * len(kb)
    assert str(first.index_path).startswith(str(small_kb.parent / "cache"))
    second = Retriever(load_kb(small_kb), encoder=encoder)
    assert not second.rebuilt
    assert np.array_equal(second.index.vectors, first.index.vectors)
    assert second.search("Desktop assembly", 4) == first.search("Desktop assembly", 4)
    assert not list(first.index_path.glob(".*.tmp"))


def test_stale_or_corrupt_index_is_rebuilt(  # type: ignore[no-untyped-def]
    small_kb: Path, encoder
) -> None:
    first = Retriever(load_kb(small_kb), encoder=encoder)
    # a changed KB file makes the manifest's content hash stale
    path = small_kb / "floor-mopping.json"
    doc = json.loads(path.read_text())
    doc["task"] = "Mop the kitchen floor"
    path.write_text(json.dumps(doc, indent=2))
    changed = Retriever(load_kb(small_kb), encoder=encoder)
    assert changed.rebuilt
    assert changed.search("Mop the kitchen floor", 1)[0][0] == "floor-mopping"
    # a manifest from another program version, then a truncated index file
    mpath = first.index_path / kbindex.MANIFEST
    manifest = json.loads(mpath.read_text())
    mpath.write_text(json.dumps(dict(manifest, program_version="0.0.0")))
    assert Retriever(load_kb(small_kb), encoder=encoder).rebuilt
    (first.index_path / kbindex.INDEX_FILE).write_bytes(b"garbage")
    assert Retriever(load_kb(small_kb), encoder=encoder).rebuilt
    assert not Retriever(load_kb(small_kb), encoder=encoder).rebuilt
