"""``localbt train`` refuses what it cannot train on with one line, before loading anything."""

from __future__ import annotations

from pathlib import Path

import pytest

from localbt.cli import main


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--out", "x.bin"], "must end with .gguf"),
        (["--out", "x.lora.gguf", "--model", "smollm2-135m"], "chat template"),
        (["--out", "x.lora.gguf", "--set", "rank=0"], "rank=0 is out of range"),
        (["--out", "x.lora.gguf", "--set", "colour=blue"], "expected KEY=VALUE with KEY one of"),
        (["--out", "x.lora.gguf", "--set", "epochs=many"], "'many' is not a number"),
        (["--out", "x.lora.gguf", "--set", "precision=fp8"], "expected one of bfloat16, float32"),
        (["--out", "x.lora.gguf", "--model", "no-such-model"], "unknown model 'no-such-model'"),
    ],
)
def test_bad_training_requests_are_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, argv: list[str], message: str
) -> None:
    argv = [str(tmp_path / a) if a.endswith((".gguf", ".bin")) else a for a in argv]
    code, err = _run(capsys, "train", *argv)
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("localbt: error: ") and message in lines[0]
    assert not list(tmp_path.iterdir())  # nothing written


def test_train_is_listed_in_the_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--help"]) == 0
    assert "train" in capsys.readouterr().out
