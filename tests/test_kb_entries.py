"""Every shipped knowledge-base entry is a procedure a robot could follow: it loads, its id and
task are unique (however the task is phrased), every step starts with an imperative verb, and no step is written twice
(articles, case and plural -s aside)."""

from __future__ import annotations

from collections import Counter

import pytest

from localbt.kb.store import load_kb
from localbt.text import imperative_verbs, normalize_step, task_key
from localbt.tree import ACTION, walk

KB = load_kb()
ENTRIES = sorted(KB, key=lambda e: e.id or "")


def _steps(entry):  # type: ignore[no-untyped-def]
    return [n.name for _, n in walk(entry.root) if n.type == ACTION]


def test_the_kb_covers_the_field() -> None:
    domains = Counter(e.domain for e in ENTRIES)
    assert len(ENTRIES) >= 500
    assert len(domains) >= 20
    assert min(domains.values()) >= 5, domains


def test_ids_and_tasks_are_unique() -> None:
    ids = Counter(e.id for e in ENTRIES)
    # However it is phrased: "Bookshelf assembly" and "Assemble a bookshelf" are one task.
    tasks = Counter(task_key(e.task) for e in ENTRIES)
    assert [i for i, n in ids.items() if n > 1] == []
    assert [" ".join(t) for t, n in tasks.items() if n > 1] == []


@pytest.mark.parametrize("entry", ENTRIES, ids=lambda e: e.id)
def test_entry_is_a_procedure(entry) -> None:  # type: ignore[no-untyped-def]
    steps = _steps(entry)
    assert 4 <= len(steps) <= 24, f"{entry.id}: {len(steps)} steps"
    verbs = imperative_verbs()
    for step in steps:
        first = step.split()[0].lower()
        assert first in verbs, f"{entry.id}: step {step!r} does not start with a known verb"
    normalized = [normalize_step(s) for s in steps]
    repeated = [s for s, n in zip(steps, normalized) if normalized.count(n) > 1]
    assert repeated == [], f"{entry.id}: repeated steps {repeated}"
