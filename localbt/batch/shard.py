"""Splitting a batch over machines: ``--shard K/N`` picks the jobs whose id hashes to ``K``.

A job belongs to shard ``1 + (first 8 bytes of sha256(id), big-endian) mod N``. The split depends
on the id alone, never on a job's position, so adding, removing or reordering jobs moves no
other job to another shard, and every machine computes the same split without talking to the
others. Each shard writes its own folder; ``localbt merge`` (``localbt.batch.merge``) puts them
back together in job order, which the shard's manifest records as the jobs' positions.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from localbt.batch.jobs import Job
from localbt.errors import UsageError, shown

#: Upper bound of N: a sanity limit (a job array of 100,000 tasks is already unusual).
MAX_SHARDS = 100_000
_SHARD_RE = re.compile(r"\s*(\d+)\s*/\s*(\d+)\s*")


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` (1-based) of ``count``."""

    index: int
    count: int

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"

    def holds(self, job_id: str) -> bool:
        return shard_of(job_id, self.count) == self.index


def parse_shard(text: str) -> Shard:
    """``"2/8"`` -> ``Shard(2, 8)``; a one-line usage error for anything else."""
    match = _SHARD_RE.fullmatch(text)
    if match is None:
        raise UsageError(f"--shard must be K/N with whole numbers (e.g. 2/8), got {shown(text)}")
    index, count = int(match.group(1)), int(match.group(2))
    if not 1 <= count <= MAX_SHARDS:
        raise UsageError(f"--shard {text}: N must be from 1 to {MAX_SHARDS}")
    if not 1 <= index <= count:
        raise UsageError(f"--shard {text}: K must be from 1 to N ({count})")
    return Shard(index, count)


def shard_of(job_id: str, count: int) -> int:
    """The 1-based shard of ``job_id`` among ``count``: stable across runs, machines, versions."""
    digest = hashlib.sha256(job_id.encode("utf-8", "backslashreplace")).digest()
    return 1 + int.from_bytes(digest[:8], "big") % count


def batch_digest(jobs: Sequence[Job]) -> str:
    """A digest of the whole batch (every job's id, task, line, options, error, in order): shards
    of one batch carry the same one, so a merge can refuse shards of different job files."""
    h = hashlib.sha256()
    for job in jobs:
        row = [job.id, job.task, job.line, dict(sorted(job.options.items())), job.error]
        h.update(json.dumps(row, ensure_ascii=True, default=str).encode("ascii"))
        h.update(b"\n")
    return h.hexdigest()


def select(jobs: Sequence[Job], shard: Shard) -> tuple[list[Job], dict[str, Any]]:
    """The jobs of ``shard`` in batch order, and the manifest's ``shard`` record: which shard,
    the batch it was cut from, and each job's position in the whole batch (for the merge)."""
    positions = [n for n, job in enumerate(jobs) if shard.holds(job.id)]
    record = {
        "index": shard.index,
        "count": shard.count,
        "batch_jobs": len(jobs),
        "batch_sha256": batch_digest(jobs),
        "positions": positions,
    }
    return [jobs[n] for n in positions], record
