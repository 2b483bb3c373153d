"""Property-based fuzzing of every input kind a user hands localbt (issue 28).

Each test feeds ``EXAMPLES`` generated inputs of one kind (``tests/fuzz_strategies.py``) to the
commands that read it, in-process; derandomized (conftest's profile), so the suite sees the same
examples every run. ``scripts/fuzz_long.py`` runs the same kinds with 10,000 examples each.
"""

from __future__ import annotations

from typing import Any

from fuzz_strategies import EXAMPLES, KINDS, Kind, bounded
from hypothesis import given, settings


def fuzz_test(kind: Kind, examples: int = EXAMPLES) -> Any:
    """The property test of one kind: its check holds on every example, within the bounds."""

    @settings(max_examples=examples)
    @given(kind.strategy)
    def test(value: Any) -> None:
        with bounded():
            kind.check(value)

    test.__name__ = f"test_fuzz_{kind.name.replace('-', '_')}"
    test.__doc__ = f"{kind.name}: no traceback, nothing outside the output, bounded."
    return test


test_fuzz_jobs = fuzz_test(KINDS["jobs"])
test_fuzz_tree_json = fuzz_test(KINDS["tree-json"])
test_fuzz_tree_xml = fuzz_test(KINDS["tree-xml"])
test_fuzz_palette = fuzz_test(KINDS["palette"])
test_fuzz_kb_add = fuzz_test(KINDS["kb-add"])
test_fuzz_kb_import = fuzz_test(KINDS["kb-import"])
test_fuzz_answer = fuzz_test(KINDS["answer"])
test_fuzz_task = fuzz_test(KINDS["task"])
