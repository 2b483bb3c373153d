"""``localbt.tree/1`` JSON: exact layout, lossless round trip, errors that name the place."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from tree_strategies import task_trees

from localbt.errors import FormatError, ParseError
from localbt.formats.treejson import dumps, loads, read_tree, write_tree
from localbt.tree import Category, Node, SourceRef, TaskTree, action, condition, fallback, sequence

DESIGN_EXAMPLE = """{"format": "localbt.tree/1", "task": "Desktop assembly",
 "source": {"id": "wheel-assembly", "task": "Wheel assembly", "score": 0.71},
 "root": {"type": "Sequence", "name": "Desktop assembly", "children": [
   {"type": "Sequence", "name": "Phase 1", "children": [
     {"type": "Action", "name": "Place the desktop on a flat surface"},
     {"type": "Fallback", "name": "...", "children": [
        {"type": "Condition", "name": "if reaches desired location"},
        {"type": "Action", "name": "Move robot arm to desired location"}]}]}]}}"""


def test_reads_the_design_example() -> None:
    tree = loads(DESIGN_EXAMPLE)
    assert tree.task == "Desktop assembly"
    assert tree.source == SourceRef("wheel-assembly", "Wheel assembly", 0.71)
    guard = tree.root.children[0].children[1]
    assert guard.type == "Fallback"
    assert [c.type for c in guard.children] == ["Condition", "Action"]


def test_layout_is_stable_indent_2_trailing_newline() -> None:
    tree = TaskTree(
        "Wash dishes", sequence("Wash dishes", [sequence("Phase 1", [action("Pick the plate")])]),
        id="wash-dishes", domain="household", extra={"zeta": 1, "alpha": [1, 2]},
    )
    text = dumps(tree)
    assert text.endswith("}\n") and not text.endswith("\n\n")
    assert text.startswith('{\n  "format": "localbt.tree/1",\n  "id": "wash-dishes",\n')
    assert list(json.loads(text)) == ["format", "id", "task", "domain", "source", "alpha",
                                      "zeta", "root"]
    assert json.loads(text)["source"] is None  # KB entries store "source": null
    assert dumps(loads(text)) == text


def test_imported_node_fields_survive() -> None:
    root = Node(
        "PipelineSequence", "Navigate",
        (Node("RateController", "RateController", (action("Compute", id="ComputePathToPose",
                                                           ports=(("goal", "{goal}"),)),),
              ports=(("hz", "1.0"),), category=Category.DECORATOR),
         condition("GoalReached", id="GoalReached")),
        category=Category.CONTROL, extra={"comment": "from Nav2"},
    )
    tree = TaskTree("nav", root, extra={"import_notes": ["line 3: ..."]})
    back = loads(dumps(tree))
    assert back == tree
    assert back.root.children[0].children[0].ports == (("goal", "{goal}"),)
    assert back.root.extra == {"comment": "from Nav2"}


@settings(max_examples=60, deadline=None)
@given(task_trees())
def test_json_round_trip_is_lossless(tree: TaskTree) -> None:
    text = dumps(tree)
    back = loads(text)
    assert back == tree
    assert dumps(back) == text


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.update(format="localbt.tree/9"), "format is 'localbt.tree/9'"),
        (lambda d: d.pop("task"), "missing 'task'"),
        (lambda d: d.pop("root"), "missing 'root'"),
        (lambda d: d["root"]["children"][0]["children"][1].pop("name"),
         "root/Phase 1/#2: missing 'name'"),
        (lambda d: d["root"]["children"][0]["children"][0].update(ports={"a": 1}),
         "root/Phase 1/Step 1: port 'a' must be a string"),
        (lambda d: d["root"]["children"][0].update(category="leafy"),
         "root/Phase 1: category 'leafy' is not one of"),
        (lambda d: d["root"]["children"][0]["children"][1].update(children=[]),
         "root/Phase 1/...: Fallback has no children"),
        (lambda d: d["source"].update(rank=1), "source: unknown key(s) 'rank'"),
        (lambda d: d["root"].update(children="x"), "root: 'children' must be a list"),
    ],
)
def test_schema_errors_name_source_and_node(
    mutate: Callable[[dict[str, Any]], object], needle: str
) -> None:
    doc = json.loads(DESIGN_EXAMPLE)
    mutate(doc)
    with pytest.raises(FormatError) as info:
        loads(json.dumps(doc), source="tree.json")
    assert str(info.value).startswith("tree.json: ")
    assert needle in str(info.value)


def test_invalid_json_names_line_and_column() -> None:
    with pytest.raises(ParseError) as info:
        loads('{\n  "format": "localbt.tree/1",\n  "task" "x"\n}', source="t.json")
    assert (info.value.line, info.value.column) == (3, 10)
    assert str(info.value).startswith("t.json:3:10: invalid JSON")


def test_read_and_write_files_atomically(tmp_path: Path) -> None:
    tree = TaskTree("T", sequence("T", [fallback("F", [condition("if ok"), action("Do it")])]))
    json_path = write_tree(tmp_path / "tree.json", tree)
    assert read_tree(json_path) == tree
    xml_path = write_tree(tmp_path / "tree.xml", tree)
    assert xml_path.read_text().startswith("<?xml")
    back = read_tree(xml_path)
    assert [n.name for n in back.root.children[0].children] == ["if ok", "Do it"]
    # XML recognised by content when the extension says nothing.
    other = tmp_path / "tree.bt"
    other.write_text(xml_path.read_text())
    assert read_tree(other).root.type == "Sequence"
    assert not list(tmp_path.glob(".*.tmp"))


def test_missing_and_non_utf8_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="nope.json: no such file"):
        read_tree(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_bytes(b'{"task": "\xff"}')
    with pytest.raises(FormatError, match="bad.json: not UTF-8"):
        read_tree(bad)
