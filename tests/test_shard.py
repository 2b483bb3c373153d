"""``--shard K/N``: a split by a hash of the job id, stable when jobs are added or moved."""

from __future__ import annotations

import pytest

from localbt.batch.jobs import Job
from localbt.batch.shard import Shard, batch_digest, parse_shard, select, shard_of
from localbt.errors import UsageError


def _jobs(n: int) -> list[Job]:
    return [Job(f"{i:03d}-task-{i}", f"Task {i}", i) for i in range(1, n + 1)]


def test_every_job_is_in_exactly_one_shard_in_batch_order() -> None:
    jobs = _jobs(200)
    parts = [select(jobs, Shard(k, 4))[0] for k in range(1, 5)]
    assert sorted(j.id for part in parts for j in part) == sorted(j.id for j in jobs)
    for part in parts:
        assert part == sorted(part, key=jobs.index)
        assert 30 <= len(part) <= 70  # a hash spreads them: no shard empty or twice its share


def test_split_depends_on_the_id_not_the_position() -> None:
    jobs = _jobs(100)
    before = {j.id: shard_of(j.id, 8) for j in jobs}
    more = [Job("new-one", "New task", 0), *reversed(jobs), Job("new-two", "Other", 101)]
    assert {j.id: shard_of(j.id, 8) for j in more if j.id in before} == before


def test_split_is_the_documented_hash() -> None:
    # The README promises: 1 + (first 8 bytes of sha256(id), big-endian) mod N. Pinned, so that
    # shards of one batch made by two versions of localbt still fit together.
    import hashlib

    for job_id in ("001-desktop-assembly", "tea", "a" * 100):
        digest = hashlib.sha256(job_id.encode()).digest()
        assert shard_of(job_id, 7) == 1 + int.from_bytes(digest[:8], "big") % 7
    assert [shard_of("001-desktop-assembly", n) for n in (1, 2, 3, 8)] == [
        1 + int.from_bytes(hashlib.sha256(b"001-desktop-assembly").digest()[:8], "big") % n
        for n in (1, 2, 3, 8)
    ]


def test_shard_record_positions_and_batch_digest() -> None:
    jobs = _jobs(10)
    part, record = select(jobs, Shard(2, 3))
    assert [jobs[p] for p in record["positions"]] == part
    assert record["batch_jobs"] == 10 and record["index"] == 2 and record["count"] == 3
    assert record["batch_sha256"] == batch_digest(jobs)
    changed = [*jobs[:-1], Job(jobs[-1].id, "Another task", jobs[-1].line)]
    assert batch_digest(changed) != batch_digest(jobs)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("3", "K/N"),
        ("a/b", "K/N"),
        ("0/4", "K must be from 1 to N"),
        ("5/4", "K must be from 1 to N"),
        ("1/0", "N must be from 1"),
        ("-1/4", "K/N"),
    ],
)
def test_bad_shard_is_a_one_line_usage_error(text: str, message: str) -> None:
    with pytest.raises(UsageError, match=message):
        parse_shard(text)
    assert parse_shard(" 2 / 8 ") == Shard(2, 8)
