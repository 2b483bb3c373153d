"""Which knowledge-base entries an honest held-out measure must never train on.

``localbt eval --holdout`` leaves out of retrieval every entry whose task is the target
(``same_task``: ``task_key`` folds "Desktop assembly" and "Assemble a desktop"). An adapter used
by that measure must not have learned those procedures either, or the measure would be a
look-up again. ``task_key`` does not fold every phrasing of one task ("Do the laundry" and
"Wash clothes in a washing machine"); those pairs are listed by hand in
``localbt/data/holdout_extra.tsv`` (KB id, the evaluation task it answers, and why).
"""

from __future__ import annotations

from collections.abc import Iterable
from importlib import resources

from localbt.errors import UsageError
from localbt.taskspec import TaskKey, task_key_of
from localbt.tree import TaskTree

EXTRA_FILE = "holdout_extra.tsv"


def evaluation_tasks() -> list[str]:
    """Every task the shipped evaluation sets measure: the concept sets (dev and general) and
    the paper's 30 targets, each once, in file order."""
    from localbt.evaluation.concepts import read_concepts
    from localbt.evaluation.tasks import read_tasks

    data = resources.files("localbt.data")
    tasks: list[str] = []
    for name in ("concepts.tsv", "concepts-general.tsv"):
        with resources.as_file(data / name) as path:
            tasks.extend(t.task for t in read_concepts(path))
    tasks.extend(t.task for t in read_tasks())
    return list(dict.fromkeys(tasks))


def extra_exclusions() -> dict[str, str]:
    """KB id -> the evaluation task it is another phrasing of (``holdout_extra.tsv``)."""
    text = (resources.files("localbt.data") / EXTRA_FILE).read_text(encoding="utf-8")
    out: dict[str, str] = {}
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.split("\t")
        if len(parts) < 2:
            raise UsageError(f"{EXTRA_FILE}:{lineno}: expected 'kb-id<TAB>task<TAB>why'")
        out[parts[0].strip()] = parts[1].strip()
    return out


def held_out_ids(entries: Iterable[TaskTree], tasks: Iterable[str] | None = None) -> dict[str, str]:
    """KB id -> the evaluation task it is, for every entry a held-out adapter leaves out:
    same ``task_key`` as an evaluation task, or listed in ``holdout_extra.tsv``."""
    wanted = list(evaluation_tasks() if tasks is None else tasks)
    by_key: dict[TaskKey, str] = {}
    for task in wanted:
        key = task_key_of(task)
        if key is not None:
            by_key.setdefault(key, task)
    out: dict[str, str] = {}
    for entry in entries:
        key = task_key_of(entry.task)
        if key is not None and key in by_key and entry.id is not None:
            out[entry.id] = by_key[key]
    if tasks is None:
        for entry_id, task in extra_exclusions().items():
            out.setdefault(entry_id, task)
    return dict(sorted(out.items()))
