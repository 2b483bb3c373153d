"""All 594 real BehaviorTree.CPP trees of BTGenBot through importer, exporter and engine.

Run with ``-s`` to see the figures that docs/formats.md quotes.
"""

from __future__ import annotations

import json
import time
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import pytest
from btcpp_helpers import load_in_btcpp, needs_portable

from localbt.errors import ExportError, XMLImportError
from localbt.formats.btcpp_read import from_xml
from localbt.formats.btcpp_write import to_xml
from localbt.formats.ticking import tick
from localbt.tree import TaskTree, walk

Imported = tuple[list[dict[str, str]], dict[int, TaskTree], dict[int, str]]


@pytest.fixture(scope="module")
def imported(btgenbot_path: Path) -> Imported:
    entries = json.loads(btgenbot_path.read_text(encoding="utf-8"))
    trees: dict[int, TaskTree] = {}
    errors: dict[int, str] = {}
    for i, entry in enumerate(entries):
        try:
            trees[i] = from_xml(entry["output"], source=f"bt_dataset.json[{i}]")
        except XMLImportError as exc:
            errors[i] = str(exc)
    return entries, trees, errors


def test_counts_578_import_and_16_malformed_are_named(imported: Imported) -> None:
    entries, trees, errors = imported
    assert len(entries) == 594
    assert len(trees) == 578
    assert len(errors) == 16
    # The refused entries are exactly those the standard library cannot parse either.
    malformed = set()
    for i, entry in enumerate(entries):
        try:
            ET.fromstring(entry["output"].strip())
        except ET.ParseError:
            malformed.add(i)
    assert set(errors) == malformed
    for i, message in errors.items():
        assert message.startswith(f"bt_dataset.json[{i}]:")
        assert "\n" not in message and "not well-formed XML" in message


def test_every_imported_tree_exports_loads_and_ticks(imported: Imported) -> None:
    entries, trees, _ = imported
    started = time.perf_counter()
    statuses: Counter[str] = Counter()
    incomplete = repaired = same_trace = nodes = faithful_loads = 0
    refused: list[str] = []
    for i, tree in trees.items():
        try:
            xml = to_xml(tree)
        except ExportError as exc:  # an ID or port name BehaviorTree.CPP 4 forbids
            refused.append(str(exc))
            assert "which BehaviorTree.CPP forbids in IDs and port names" in str(exc)
            continue
        portable = to_xml(tree, portable=True)
        assert to_xml(from_xml(xml)) == xml, f"entry {i}: v4 round trip not byte-stable"
        assert to_xml(from_xml(portable), portable=True) == portable, f"entry {i}: portable"
        assert to_xml(from_xml(portable)) == xml, f"entry {i}: portable reads back differently"
        assert load_in_btcpp(portable, tick=False) == "LOADED", f"entry {i}"
        try:
            load_in_btcpp(xml, tick=False)
            faithful_loads += 1
            assert not needs_portable(tree.root), f"entry {i}: faithful file loaded"
        except RuntimeError as exc:
            assert needs_portable(tree.root), f"entry {i}: faithful file refused: {exc}"
        result = tick(tree, engine="btcpp")
        assert result.status in ("SUCCESS", "FAILURE", "RUNNING")
        assert result.complete == (result.status != "RUNNING")
        statuses[result.status] += 1
        incomplete += not result.complete
        repaired += bool(tree.extra.get("import_notes"))
        nodes += sum(1 for _ in walk(tree.root))
        other = tick(tree, engine="pytrees")
        same_trace += (other.status, other.trace) == (result.status, result.trace)
    seconds = time.perf_counter() - started
    print(
        f"\nBTGenBot: {len(entries)} entries, {len(trees)} imported ({nodes} nodes), "
        f"{repaired} with import notes; {faithful_loads} faithful files load as they are; "
        f"BehaviorTree.CPP tick: {dict(statuses)}, "
        f"{incomplete} still running at the budget; py_trees gives the same trace for "
        f"{same_trace}; {seconds:.1f} s"
    )
    assert repaired < 20  # repairs are for real breakage, not the normal path
    # 'move to', 'move right', 'Arreter le robot' (spaces) and 'global_goal.pose.orientation.x'.
    assert len(refused) == 4, refused
    assert same_trace > len(trees) * 0.9


def test_import_notes_say_what_was_repaired(imported: Imported) -> None:
    _, trees, _ = imported
    notes = [n for t in trees.values() for n in t.extra.get("import_notes", [])]
    assert notes, "the real data holds broken trees that the importer repairs"
    for note in notes:
        assert "\n" not in note
        assert note.startswith(("line ", "main_tree_to_execute="))
