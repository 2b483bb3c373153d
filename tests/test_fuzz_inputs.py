"""Property-based fuzzing of every input kind a user hands localbt (issue 28).

Each test feeds ``EXAMPLES`` generated texts of one kind (``tests/fuzz_strategies.py``) to the
commands that read it, in-process; derandomized (conftest's profile), so the suite sees the same
examples every run. ``scripts/fuzz_long.py`` runs the same kinds with 10,000 examples each.
"""

from __future__ import annotations

from typing import Any

from fuzz_strategies import EXAMPLES, KINDS, Kind, bounded
from hypothesis import given, settings


def _property(kind: Kind) -> Any:
    @settings(max_examples=EXAMPLES)
    @given(kind.strategy)
    def test(value: Any) -> None:
        with bounded():
            kind.check(value)

    test.__name__ = f"test_fuzz_{kind.name.replace('-', '_')}"
    test.__doc__ = f"{kind.name}: no traceback, nothing outside the output, bounded."
    return test


test_fuzz_jobs = _property(KINDS["jobs"])
test_fuzz_tree_json = _property(KINDS["tree-json"])
test_fuzz_tree_xml = _property(KINDS["tree-xml"])
test_fuzz_palette = _property(KINDS["palette"])
test_fuzz_kb_add = _property(KINDS["kb-add"])
test_fuzz_kb_import = _property(KINDS["kb-import"])
test_fuzz_answer = _property(KINDS["answer"])
test_fuzz_task = _property(KINDS["task"])
