"""Time localbt's text processing on large inputs, to show it is linear in their size.

    PYTHONPATH=$PWD python scripts/bench_inputs.py

Prints seconds for: reading and running a 10k-line jobs file (every line an instant job error,
so only the batch's own bookkeeping is timed: jobs file, summary, manifest), and turning a 1 MB
name into words and an imported KB entry (an all-capitals name was quadratic). Each size is also
run at a tenth, so the ratio shows the growth (about 10 for linear).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from localbt.batch.jobs import read_jobs
from localbt.batch.runner import Progress, run_batch
from localbt.kb.embedding import humanize
from localbt.kb.importer import import_xml


class _Quiet:
    def write(self, text: str) -> None:
        pass

    def flush(self) -> None:
        pass


def _never(model: str | None) -> Any:
    raise AssertionError("every job line is invalid: no generator is needed")


def batch_seconds(lines: int, folder: Path) -> float:
    """A jsonl file of ``lines`` bad lines, read and run into a fresh folder."""
    jobs_file = folder / f"jobs-{lines}.jsonl"
    jobs_file.write_text(
        "".join(f'{{"id": "job-{i}", "task": ""}}\n' for i in range(lines)), encoding="utf-8"
    )
    began = time.perf_counter()
    jobs = read_jobs(jobs_file)
    run_batch(jobs, folder / f"out-{lines}", _never, progress=Progress(len(jobs), _Quiet()))
    return time.perf_counter() - began


def name_seconds(chars: int) -> float:
    """Humanize and import a tree whose name is ``chars`` capitals (the former worst case)."""
    name = "A" * chars
    xml = (
        f'<root BTCPP_format="4" main_tree_to_execute="{name}"><BehaviorTree ID="{name}">'
        '<Sequence><Action ID="PickCup"/><Action ID="PlaceCup"/></Sequence></BehaviorTree></root>'
    )
    began = time.perf_counter()
    humanize(name)
    humanize("Ab" * (chars // 2))
    import_xml(xml, entry_id="big-name", domain="bench", source="<bench>")
    return time.perf_counter() - began


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        small, large = batch_seconds(1_000, folder), batch_seconds(10_000, folder)
    print(
        f"jobs file   1,000 lines: {small:6.2f} s   10,000 lines: {large:6.2f} s   ratio {large / small:5.1f}"
    )
    small, large = name_seconds(100_000), name_seconds(1_000_000)
    print(
        f"name      100,000 chars: {small:6.2f} s   1,000,000 chars: {large:6.2f} s   ratio {large / small:5.1f}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
