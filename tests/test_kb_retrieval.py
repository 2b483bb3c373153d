"""Source-task selection on the shipped KB: domain accuracy on held-out phrases, normalization,
determinism; and the lexical/humanizing helpers it relies on."""

from __future__ import annotations

from pathlib import Path

import pytest

from localbt.config import REPO_DIR
from localbt.kb.embedding import LONG, SHORT, humanize, tokenize, weights_for
from localbt.kb.retrieve import Retriever, get_retriever
from localbt.kb.store import load_kb
from localbt.taskspec import parse_task, retrieval_text, same_task

QUERIES = Path(__file__).parent / "data" / "domain_queries.tsv"


@pytest.fixture(scope="module")
def retriever(tmp_path_factory: pytest.TempPathFactory, encoder):  # type: ignore[no-untyped-def]
    mp = pytest.MonkeyPatch()
    mp.setenv("LOCALBT_CACHE", str(tmp_path_factory.mktemp("cache")))
    try:
        yield Retriever(load_kb(REPO_DIR / "kb"), encoder=encoder)
    finally:
        mp.undo()


def _labeled() -> list[tuple[str, frozenset[str]]]:
    rows = []
    for line in QUERIES.read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            query, domains = line.split("\t")
            rows.append((query, frozenset(domains.split("|"))))
    return rows


def test_domain_accuracy_on_held_out_phrases(retriever) -> None:  # type: ignore[no-untyped-def]
    rows = _labeled()
    assert len(rows) >= 40
    kb_tasks = [t.task for t in retriever.kb]
    assert not [q for q, _ in rows if any(same_task(q, t) for t in kb_tasks)], (
        "queries must not be KB tasks"
    )
    assert set().union(*(d for _, d in rows)) <= set(retriever.kb.domains)
    results = retriever.search_many([q for q, _ in rows], 1)
    hits = [retriever.kb.get(r[0][0]).domain in d for r, (_, d) in zip(results, rows)]
    accuracy = sum(hits) / len(rows)
    misses = [q for (q, _), h in zip(rows, hits) if not h]
    assert accuracy >= 0.90, f"top-1 domain accuracy {accuracy:.3f}; misses: {misses}"


def test_paper_targets_and_normalization(retriever) -> None:  # type: ignore[no-untyped-def]
    assert retriever.search("Desktop assembly", 1)[0][0] == "desktop-assembly"
    assert retrieval_text("Make coffee with coffee machine in 5 phases") == "Make coffee"
    ranked = retriever.search("Make coffee with coffee machine in 5 phases", 3)
    assert ranked[0][0] == "coffee-making"
    assert ranked == retriever.search("Make coffee", 3)
    tree, score = retriever.select(parse_task("Wheel assembly in 3 phases"))
    assert tree.id == "wheel-assembly" and 0.5 < score <= 1.0 + 1e-6


def test_ranking_is_deterministic_and_sorted(retriever) -> None:  # type: ignore[no-untyped-def]
    a = retriever.search("Assemble a wooden bookcase", 10)
    b = retriever.search("Assemble a wooden bookcase", 10)
    assert a == b and len(a) == 10
    assert [s for _, s in a] == sorted((s for _, s in a), reverse=True)
    assert a[0][0] == "bookshelf-assembly"
    assert len(retriever.search("Vacuum the floor", len(retriever.kb) + 50)) == len(retriever.kb)


def test_get_retriever_is_cached_per_kb(  # type: ignore[no-untyped-def]
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, encoder
) -> None:
    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "kb"
    folder.mkdir()
    for i in ("wheel-assembly", "tea-making"):
        (folder / f"{i}.json").write_bytes((REPO_DIR / "kb" / f"{i}.json").read_bytes())
    first = get_retriever(folder)
    assert get_retriever(folder) is first
    (folder / "tea-making.json").unlink()
    assert get_retriever(folder) is not first


def test_humanize_and_tokenize() -> None:
    assert humanize("ComputePathToPose") == "Compute path to pose"
    assert humanize("is_battery_low") == "Is battery low"
    assert humanize("GoToPoseNAV2") == "Go to pose NAV2"
    assert humanize("Pick the wheel") == "Pick the wheel"
    toks = tokenize('ComputePathToPose planner_id="GridBased" hz="1.0" assembling batteries')
    # identifiers are split and also kept whole; numbers normalized ("1.0" -> "1")
    assert set(tokenize("compute path pose grid based hz 1")) <= set(toks)
    whole = [t for t in toks if t.startswith(("computepath", "gridb"))]
    assert tokenize("computepathtopose gridbased") == whole
    assert tokenize("Assemble") == tokenize("assembly") == tokenize("assembling")
    assert "the" not in tokenize("the robot picks the cup")
    assert weights_for(tokenize("Desktop assembly")) == SHORT
    assert weights_for(tokenize(" ".join(["word"] * 40))) == LONG
