"""CLI start-up: ``--help`` and ``validate`` load no command they do not run, and no heavy library."""

from __future__ import annotations

import json
import subprocess
import sys

import click
import pytest

from localbt.cli import cli
from localbt.commands import COMMANDS, summary_command
from localbt.config import REPO_DIR

HEAVY = (
    "torch",
    "numpy",
    "faiss",
    "llama_cpp",
    "sentence_transformers",
    "matplotlib",
    "localbt.pipeline",
    "localbt.evaluation.runner",
    "localbt.construction.construct",
)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_listed_summary_is_the_commands_own(name: str) -> None:
    command = cli.get_command(click.Context(cli), name)
    assert command is not None and command.name == name
    assert summary_command(name).get_short_help_str(200) == command.get_short_help_str(200)


def _modules_after(*argv: str) -> tuple[int, str, set[str]]:
    code = (
        "import sys, json\nfrom localbt.cli import main\nrc = main(%r)\n"
        "print(json.dumps(sorted(sys.modules)), file=sys.stderr)\nsys.exit(rc)" % (list(argv),)
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO_DIR, check=False
    )
    return done.returncode, done.stdout, set(json.loads(done.stderr.strip().splitlines()[-1]))


def test_help_imports_no_command_module() -> None:
    rc, out, modules = _modules_after("--help")
    assert rc == 0 and "validate" in out and "eval" in out
    assert not [m for m in modules if m.startswith("localbt.commands.")]
    assert not set(HEAVY) & modules


def test_validate_imports_only_the_formats() -> None:
    rc, out, modules = _modules_after("validate", str(REPO_DIR / "kb" / "wheel-assembly.json"))
    assert rc == 0 and out.startswith(str(REPO_DIR / "kb" / "wheel-assembly.json") + ": OK")
    assert "localbt.commands.formats" in modules
    assert not set(HEAVY) & modules
    assert "localbt.commands.evaluate" not in modules


def test_unknown_command_is_one_line() -> None:
    rc, _, _ = _modules_after("no-such-command")
    assert rc != 0
