"""The same batch gives the same bytes: a reference batch run with the packaged default model.

``tests/data/golden/`` holds the files a real ``localbt run tests/data/golden/jobs.txt`` wrote
(tree.json, tree.xml, tree.txt, and calls.jsonl without its wall-clock ``seconds``). A change that
alters no output must leave them identical; a change that alters output on purpose regenerates
them with ``python -m tests.golden --write`` and says why in its commit.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.golden import GOLDEN_DIR, JOB_FILES, run_reference_batch

pytestmark = [pytest.mark.model, pytest.mark.encoder]


@pytest.fixture(scope="module")
def batch_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_reference_batch(tmp_path_factory.mktemp("golden"))


def _job_ids() -> list[str]:
    return sorted(p.name for p in GOLDEN_DIR.iterdir() if p.is_dir())


def test_reference_batch_has_jobs() -> None:
    assert len(_job_ids()) >= 2


@pytest.mark.parametrize("job_id", _job_ids())
@pytest.mark.parametrize("name", JOB_FILES)
def test_file_bytes_unchanged(batch_out: Path, job_id: str, name: str) -> None:
    expected = (GOLDEN_DIR / job_id / name).read_bytes()
    produced = (batch_out / job_id / name).read_bytes()
    assert produced == expected, f"{job_id}/{name} differs from tests/data/golden"


@pytest.mark.parametrize("job_id", _job_ids())
def test_calls_unchanged(batch_out: Path, job_id: str) -> None:
    expected = (GOLDEN_DIR / job_id / "calls.jsonl").read_text("utf-8").splitlines()
    produced = []
    for line in (batch_out / job_id / "calls.jsonl").read_text("utf-8").splitlines():
        record = json.loads(line)
        record.pop("seconds", None)
        produced.append(json.dumps(record, sort_keys=True))
    assert produced == expected
