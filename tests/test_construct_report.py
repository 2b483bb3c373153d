"""scripts/construct_report.py rewrites only its marked block of docs/construction.md: the
hand-written sections around it keep their bytes, and a file without the markers is refused in
one line before anything is measured."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

from localbt.errors import FormatError

REPO = Path(__file__).resolve().parent.parent


def _script() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "construct_report", REPO / "scripts" / "construct_report.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("construct_report", module)
    spec.loader.exec_module(module)
    return module


report = _script()
HEAD = "# Title\n\nHand-written intro, *with* `markup`.\n\n"
TAIL = "\n## Hand-written\n\nKept as it is.  \ntrailing spaces and\r\nno final newline"


def _doc(inside: str) -> str:
    return f"{HEAD}{report.BEGIN}{inside}{report.END}{TAIL}"


def test_the_block_is_replaced_and_every_other_byte_kept() -> None:
    old = _doc("\n\n## Old figures\n\nstale\n\n")
    new = report.replace_block(old, "## New figures\n\nfresh\n")
    assert new == _doc("\n\n## New figures\n\nfresh\n\n")
    assert new.startswith(HEAD + report.BEGIN) and new.endswith(report.END + TAIL)
    assert report.replace_block(new, "## New figures\n\nfresh\n") == new  # idempotent


@pytest.mark.parametrize(
    "text, says",
    [
        (HEAD + TAIL, "BEGIN marker"),
        (f"{HEAD}{report.BEGIN}\nx\n{TAIL}", "END marker"),
        (_doc("x") + report.BEGIN, "BEGIN marker"),
        (f"{report.END}{HEAD}{report.BEGIN}", "END marker comes before"),
    ],
)
def test_missing_or_misplaced_markers_are_a_one_line_error(text: str, says: str) -> None:
    with pytest.raises(FormatError) as err:
        report.replace_block(text, "## New\n", source="doc.md")
    assert str(err.value).startswith("doc.md: ") and says in str(err.value)
    assert "\n" not in str(err.value)


def test_a_file_without_markers_is_refused_before_measuring(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "construction.md"
    out.write_bytes(b"# Hand-written only\n")
    assert report.main(["--calibration-only", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"construct_report: error: {out}: ")
    assert out.read_bytes() == b"# Hand-written only\n"


def test_a_new_file_gets_the_block_between_markers(tmp_path: Path) -> None:
    out = tmp_path / "new.md"
    report.write_block(out, "## Figures\n")
    assert out.read_text() == f"{report.BEGIN}\n\n## Figures\n\n{report.END}\n"


def test_the_shipped_document_has_its_markers_around_the_generated_sections() -> None:
    text = (REPO / "docs" / "construction.md").read_text(encoding="utf-8")
    start, stop = report._block_span(text, "docs/construction.md")
    assert text[start:stop].lstrip().startswith("## Reading steps")
    assert "## Construction over the evaluation targets" in text[start:stop]
    assert "## Skill palette" in text[stop:] and "## Physical checks" in text[stop:]


def test_a_file_keeps_its_line_endings_outside_the_block(tmp_path: Path) -> None:
    out = tmp_path / "crlf.md"
    out.write_bytes(_doc("\r\nold\r\n").encode("utf-8"))
    report.write_block(out, "## New\n")
    assert out.read_bytes() == _doc("\n\n## New\n\n").encode("utf-8")
