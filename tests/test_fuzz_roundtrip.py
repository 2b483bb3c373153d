"""Fuzzed round trips: a valid tree survives JSON -> XML -> JSON, through the commands a user runs.

``validate`` accepts the tree file; ``export --to xml`` writes it; ``export --to json`` of that
XML gives back the same tree: every node, type, name, port and category, and each leaf that had
no ID carries the ID the XML gave it (BehaviorTree.CPP needs one). XML has no place for the JSON
document's metadata (source, id, domain, description, unknown keys), nor for a task other than
the root's name: the task is compared when the root is named after it, as in every tree localbt
writes. A second round trip changes nothing at all, byte for byte.
"""

from __future__ import annotations

from dataclasses import replace

from fuzz_strategies import EXAMPLES, bounded, cli, workdir
from hypothesis import given, settings
from tree_strategies import task_trees

from localbt.formats import treejson
from localbt.formats.btcpp_nodes import assign_ids
from localbt.tree import Node, TaskTree


def with_leaf_ids(root: Node) -> Node:
    """``root`` with the IDs export gives its leaves that have none."""
    ids = assign_ids(root)

    def fill(node: Node) -> Node:
        if node.is_leaf:
            return node if node.id is not None else replace(node, id=ids[(node.type, node.name)])
        return replace(node, children=tuple(fill(c) for c in node.children))

    return fill(root)


@settings(max_examples=EXAMPLES)
@given(task_trees())
def test_fuzz_a_valid_tree_survives_json_xml_json(tree: TaskTree) -> None:
    with bounded(), workdir() as d:
        first, xml, back, xml2, back2 = (
            d / n for n in ("tree.json", "t.xml", "back.json", "t2.xml", "back2.json")
        )
        first.write_text(treejson.dumps(tree), encoding="utf-8")
        assert cli(["validate", str(first)]).code == 0
        assert cli(["export", str(first), "--to", "xml", "-o", str(xml)]).code == 0
        assert cli(["export", str(xml), "--to", "json", "-o", str(back)]).code == 0
        read = treejson.read_tree(back)
        assert read.root == with_leaf_ids(tree.root)
        if tree.root.name == tree.task and tree.root.name != tree.root.type:
            assert read.task == tree.task
        assert cli(["export", str(back), "--to", "xml", "-o", str(xml2)]).code == 0
        assert cli(["export", str(xml2), "--to", "json", "-o", str(back2)]).code == 0
        assert xml2.read_bytes() == xml.read_bytes() and back2.read_bytes() == back.read_bytes()
