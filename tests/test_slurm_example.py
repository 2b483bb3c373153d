"""examples/slurm-array.sh as Slurm would run it: each array task in turn, then the merge job,
with a stand-in ``sbatch`` that records what it is asked and a localbt on the scripted decoder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from batch_fakes import folder_bytes

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "examples" / "slurm-array.sh"
TASKS = ["Desk assembly", "Make tea with a kettle", "FAIL this one", "Pack shoes", "Stack cups"]


def _fake_localbt(bin_dir: Path) -> Path:
    """``localbt`` whose pipeline is tests/batch_fakes.py's scripted one."""
    code = (
        "import sys; sys.path[:0] = [{tests!r}, {repo!r}]\n"
        "import batch_fakes, localbt.pipeline\n"
        "localbt.pipeline.Pipeline = batch_fakes.FakePipeline\n"
        "from localbt.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    ).format(tests=str(REPO / "tests"), repo=str(REPO))
    (bin_dir / "localbt_main.py").write_text(code, encoding="utf-8")
    exe = bin_dir / "localbt"
    exe.write_text(
        f'#!/bin/sh\nexec {sys.executable} {bin_dir / "localbt_main.py"} "$@"\n', encoding="utf-8"
    )
    exe.chmod(0o755)
    return exe


def test_array_tasks_then_merge_equal_one_plain_run(tmp_path: Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    localbt = _fake_localbt(bin_dir)
    sbatch_log = tmp_path / "sbatch.log"
    sbatch = bin_dir / "sbatch"
    sbatch.write_text(f'#!/bin/sh\necho "$@" >> {sbatch_log}\n', encoding="utf-8")
    sbatch.chmod(0o755)
    jobs = tmp_path / "jobs.txt"
    jobs.write_text("\n".join(TASKS) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    env = {
        **os.environ,
        "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}",
        "LOCALBT": str(localbt),
    }
    count = 3
    for k in range(1, count + 1):
        task_env = {
            **env,
            "SLURM_ARRAY_TASK_ID": str(k),
            "SLURM_ARRAY_TASK_MIN": "1",
            "SLURM_ARRAY_TASK_COUNT": str(count),
            "SLURM_ARRAY_JOB_ID": "77",
            "SLURM_CPUS_PER_TASK": "1",
        }
        done = subprocess.run(
            ["bash", str(SCRIPT), str(jobs), str(out)],
            env=task_env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0, done.stderr
        assert f"shard {k}/{count} done" in done.stdout
    submitted = sbatch_log.read_text().split()
    assert (
        "--dependency=afterany:77" in submitted
        and f"--export=ALL,LOCALBT_MERGE=1,LOCALBT_SHARDS={count}" in submitted
    )
    merge = subprocess.run(
        ["bash", str(SCRIPT), str(jobs), str(out)],
        env={**env, "LOCALBT_MERGE": "1", "LOCALBT_SHARDS": str(count)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert merge.returncode == 0, merge.stderr
    plain = subprocess.run(
        [
            str(localbt),
            "run",
            str(jobs),
            "--out",
            str(tmp_path / "plain"),
            "--quiet",
            "--threads",
            "1",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert plain.returncode == 1  # the FAIL job
    assert folder_bytes(out / "merged") == folder_bytes(tmp_path / "plain")
    assert json.loads((out / "merged" / "summary.json").read_text())["failed"] == 1
