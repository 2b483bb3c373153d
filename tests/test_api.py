"""The Python API of docs/api.md: the names import from ``localbt``, lazily, and the example runs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import localbt

REPO = Path(__file__).resolve().parents[1]


def test_every_api_name_resolves() -> None:
    for name in localbt.__all__:
        assert getattr(localbt, name) is not None
    with pytest.raises(AttributeError):
        localbt.no_such_name  # noqa: B018


def test_import_localbt_stays_light() -> None:
    code = "import sys, localbt; print(sorted(m for m in ('localbt.pipeline', 'numpy', 'torch') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.encoder
def test_the_example_script_runs(tmp_path: Path) -> None:
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "examples" / "api_example.py"),
            "--fake",
            "Make a cup of green tea",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "tree.json").is_file() and (tmp_path / "tree.xml").is_file()
    assert "tick: SUCCESS" in done.stdout and "Pick the cup" in done.stdout
