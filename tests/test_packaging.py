"""The wheel carries the knowledge base and the presets, and the installed tool finds them."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


def test_every_subpackage_is_listed_in_pyproject() -> None:
    """The package list is written out (data packages need it): a new subpackage must be added."""
    listed = set(_pyproject()["tool"]["setuptools"]["packages"])
    on_disk = {
        ".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "localbt").rglob("__init__.py")
    }
    assert on_disk - listed == set(), "add these to [tool.setuptools] packages"
    mapped = _pyproject()["tool"]["setuptools"]["package-dir"]
    assert mapped == {"localbt.kb_data": "kb", "localbt.presets_data": "models"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    # A copy of what a clean clone holds (the build writes build/ and *.egg-info beside it).
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(REPO / name, src / name)
    for name in ("localbt", "kb", "models"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    # No build isolation: offline, with the venv's setuptools (>= 77, as pyproject requires).
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--no-deps",
        "--no-build-isolation",
        "-q",
        "-w",
        str(out),
        str(src),
    ]
    subprocess.run(cmd, check=True, capture_output=True, cwd=out)
    (found,) = out.glob("localbt-*.whl")
    return found


def test_wheel_holds_kb_presets_and_licence(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    kb = {Path(n).name for n in names if n.startswith("localbt/kb_data/") and n.endswith(".json")}
    assert kb == {p.name for p in (REPO / "kb").glob("*.json")}
    assert "localbt/presets_data/presets.json" in names
    assert "localbt/data/verbs_labeled.tsv" in names
    # Every data file the package reads (the default skill palette too) travels with it.
    data = {f"localbt/data/{p.name}" for p in (REPO / "localbt" / "data").iterdir() if p.is_file()}
    assert data <= names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any("tests/" in n or n.endswith(".whl") for n in names)


def test_installed_wheel_lists_kb_and_models_from_another_folder(
    wheel: Path, tmp_path: Path
) -> None:
    target = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        capture_output=True,
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("LOCALBT_")}
    env["PYTHONPATH"] = str(target)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()

    def run(*args: str) -> str:
        proc = subprocess.run(
            [sys.executable, "-m", "localbt", *args],
            cwd=elsewhere,
            env=env,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    where = subprocess.run(
        [sys.executable, "-c", "import localbt.config as c; print(c.default_kb_dir())"],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert where == str(target / "localbt" / "kb_data")
    listing = run("kb", "list")
    assert len(listing.splitlines()) == len(list((REPO / "kb").glob("*.json")))
    assert "tea-making" in listing
    assert "gemma-3-270m" in run("models", "list")
    # Export reads the default skill palette from the package's data.
    xml = run(
        "export", str(target / "localbt" / "kb_data" / "desktop-assembly.json"), "--to", "xml"
    )
    assert "<TreeNodesModel>" in xml
    # The shipped KB inside the package is read-only to localbt: a one-line error, no write.
    refused = subprocess.run(
        [
            sys.executable,
            "-m",
            "localbt",
            "kb",
            "add",
            str(REPO / "kb" / "tea-making.json"),
            "--force",
        ],
        cwd=elsewhere,
        env=env,
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 1
    assert refused.stderr.count("\n") == 1 and "--kb DIR or $LOCALBT_KB" in refused.stderr
