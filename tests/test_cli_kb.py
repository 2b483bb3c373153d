"""``localbt kb ...`` end to end through ``localbt.cli.main`` (real encoder, real FAISS)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from localbt.cli import main
from localbt.config import REPO_DIR

KB_DIR = REPO_DIR / "kb"


@pytest.fixture()
def kb_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("LOCALBT_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "kb"
    folder.mkdir()
    ids = ("wheel-assembly", "desktop-assembly", "coffee-making", "floor-mopping", "palletizing")
    for i in ids:
        shutil.copy(KB_DIR / f"{i}.json", folder / f"{i}.json")
    return folder


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_and_show(capsys: pytest.CaptureFixture[str], kb_copy: Path) -> None:
    code, out, _ = _run(capsys, "kb", "list", "--kb", str(kb_copy), "--format", "json")
    assert code == 0
    rows = json.loads(out)
    assert [r["id"] for r in rows] == sorted(p.stem for p in kb_copy.glob("*.json"))
    wheel = next(r for r in rows if r["id"] == "wheel-assembly")
    assert wheel == {"id": "wheel-assembly", "task": "Wheel assembly", "domain": "assembly",
                     "phases": 3, "steps": 8}
    code, out, _ = _run(capsys, "kb", "show", "wheel-assembly", "--kb", str(kb_copy))
    assert code == 0 and "Phase 2." in out and "Align wheel with wheel hub" in out
    code, _, err = _run(capsys, "kb", "show", "nope", "--kb", str(kb_copy))
    assert code == 1 and err.startswith("localbt: error: no entry 'nope'")


def test_search_single_and_batch(  # type: ignore[no-untyped-def]
    capsys: pytest.CaptureFixture[str], kb_copy: Path, encoder, tmp_path: Path
) -> None:
    code, out, _ = _run(capsys, "kb", "build", "--kb", str(kb_copy))
    assert code == 0 and out.startswith("built flat index of 5 entries")
    code, out, _ = _run(capsys, "kb", "build", "--kb", str(kb_copy))
    assert out.startswith("up to date:")
    code, out, _ = _run(capsys, "kb", "search", "Make coffee with coffee machine in 5 phases",
                        "--kb", str(kb_copy), "-k", "3", "--format", "json")
    assert code == 0
    ranked = json.loads(out)
    assert len(ranked) == 3 and ranked[0]["id"] == "coffee-making"
    assert set(ranked[0]) == {"id", "score"}
    queries = tmp_path / "q.txt"
    text = "Desktop assembly\n\nStack boxes on a pallet\nWheel assembly\n"
    queries.write_text(text, encoding="utf-8")
    code, out, _ = _run(capsys, "kb", "search", "--queries", str(queries), "--kb", str(kb_copy),
                        "-k", "2", "--format", "json")
    lines = [json.loads(line) for line in out.splitlines()]
    assert [r[0]["id"] for r in lines] == ["desktop-assembly", "palletizing", "wheel-assembly"]
    assert all(len(r) == 2 for r in lines)
    code, _, err = _run(capsys, "kb", "search", "x", "--queries", str(queries),
                        "--kb", str(kb_copy))
    assert code == 2 and "not both" in err


def test_add_and_import(
    capsys: pytest.CaptureFixture[str], kb_copy: Path, tmp_path: Path, btgenbot_path: Path
) -> None:
    doc = json.loads((KB_DIR / "tea-making.json").read_text())
    doc.pop("id")
    new = tmp_path / "my-tea.json"
    new.write_text(json.dumps(doc))
    code, out, _ = _run(capsys, "kb", "add", str(new), "--kb", str(kb_copy))
    assert code == 0 and (kb_copy / "my-tea.json").is_file()
    code, _, err = _run(capsys, "kb", "add", str(new), "--kb", str(kb_copy))
    assert code == 1 and "already exists" in err
    rows = json.loads(btgenbot_path.read_text(encoding="utf-8"))[:2]
    src = tmp_path / "xml"
    src.mkdir()
    (src / "replan_1hz.xml").write_text(rows[0]["output"], encoding="utf-8")
    (src / "bad.xml").write_text("<root><BehaviorTree>", encoding="utf-8")
    code, out, err = _run(capsys, "kb", "import", str(src), "--kb", str(kb_copy),
                          "--domain", "navigation")
    assert code == 1
    assert "imported replan-1hz: 1 phases, 2 steps" in out
    assert f"skipped {src / 'bad.xml'}" in err and "1 of 2 files could not be imported" in err
    code, out, _ = _run(capsys, "kb", "list", "--kb", str(kb_copy), "--domain", "navigation")
    assert code == 0 and "replan-1hz" in out


def test_broken_kb_is_reported(capsys: pytest.CaptureFixture[str], kb_copy: Path) -> None:
    (kb_copy / "oops.json").write_text("{ not json", encoding="utf-8")
    code, _, err = _run(capsys, "kb", "list", "--kb", str(kb_copy))
    assert code == 1 and "oops.json:1:" in err and "Traceback" not in err
