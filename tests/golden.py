"""The reference batch behind tests/test_output_bytes.py, and how to rewrite it on purpose.

    .venv/bin/python -m tests.golden --write    # after a change that alters output deliberately
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GOLDEN_DIR = REPO / "tests" / "data" / "golden"
JOBS = GOLDEN_DIR / "jobs.txt"
#: Files compared byte for byte; calls.jsonl is compared without its wall-clock seconds.
JOB_FILES = ("tree.json", "tree.xml", "tree.txt")


def run_reference_batch(out: Path) -> Path:
    """``localbt run`` on the reference jobs with the packaged default model, into ``out/batch``."""
    target = out / "batch"
    subprocess.run(
        [sys.executable, "-m", "localbt", "run", str(JOBS), "--out", str(target), "--force"],
        check=True,
        cwd=REPO,
        stdout=subprocess.DEVNULL,
    )
    return target


def write_reference(out: Path) -> None:
    """Replace tests/data/golden/<job>/ with a fresh run's files."""
    produced = run_reference_batch(out)
    for job in sorted(p for p in produced.iterdir() if p.is_dir()):
        dest = GOLDEN_DIR / job.name
        shutil.rmtree(dest, ignore_errors=True)
        dest.mkdir(parents=True)
        for name in JOB_FILES:
            shutil.copyfile(job / name, dest / name)
        lines = []
        for line in (job / "calls.jsonl").read_text("utf-8").splitlines():
            record = json.loads(line)
            record.pop("seconds", None)
            lines.append(json.dumps(record, sort_keys=True))
        (dest / "calls.jsonl").write_text("".join(f"{line}\n" for line in lines), "utf-8")


if __name__ == "__main__":
    import tempfile

    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python -m tests.golden --write")
    with tempfile.TemporaryDirectory() as tmp:
        write_reference(Path(tmp))
    print(f"rewrote {GOLDEN_DIR}")
