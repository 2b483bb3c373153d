"""Load XML into the real BehaviorTree.CPP, independently of localbt's own ``tick``.

Stubs are registered from the file's own TreeNodesModel (what Groot2 and a robot would read), so
a test that loads an exported file checks the file, not localbt's knowledge of the tree.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET


def load_in_btcpp(
    xml: str, *, condition: str = "FAILURE", tick: bool = True, subtrees: bool = False
) -> str:
    """Create the tree in BehaviorTree.CPP with stub nodes and tick it once: the status.

    ``tick=False`` only creates the tree ("LOADED"): trees with unbounded loops would never
    return from one tick (``localbt.formats.ticking.tick`` bounds them). ``subtrees``: the
    file may hold more than the main tree (``to_xml(subtrees="keep")``).
    """
    import behaviortreepy as bt

    doc = ET.fromstring(xml.encode("utf-8"))
    assert doc.get("BTCPP_format") == "4"
    trees = doc.findall("BehaviorTree")
    assert len(trees) == 1 or subtrees, "localbt exports exactly one BehaviorTree"
    assert doc.get("main_tree_to_execute") == trees[0].get("ID")
    factory = bt.BehaviorTreeFactory()
    status = bt.NodeStatus.SUCCESS if condition == "SUCCESS" else bt.NodeStatus.FAILURE
    for decl in doc.find("TreeNodesModel") or []:
        ident = decl.get("ID")
        if decl.tag == "Action":
            factory.register_simple_action(ident, lambda node: bt.NodeStatus.SUCCESS)
        elif decl.tag == "Condition":
            factory.register_simple_condition(ident, lambda node, s=status: s)
        elif decl.tag == "Decorator":
            factory.register_simple_decorator(ident, lambda child_status, node: child_status)
    tree = factory.create_tree_from_text(xml)
    return tree.tick_once().name if tick else "LOADED"


def needs_portable(root) -> bool:  # type: ignore[no-untyped-def]
    """Whether a stock factory with stubs must refuse the faithful file (docs/formats.md).

    True when the tree has a node the stock factory lacks or cannot tick as it is (a custom
    control, see ``_portable_tag``), a port on a stub node (a non-built-in leaf or a custom
    decorator: stubs declare no ports), or a numeric built-in port that is not a number.
    """
    from localbt.formats import btcpp_nodes, btcpp_write
    from localbt.tree import walk

    for _, node in walk(root):
        if not node.is_leaf and btcpp_write._portable_tag(node) is not None:
            return True
        builtin_leaf = node.is_leaf and node.id in btcpp_nodes.BUILTIN_LEAVES
        stub = (node.is_leaf and not builtin_leaf) or btcpp_nodes.is_custom(node)
        if stub and node.ports:
            return True
        for key, value in node.ports:
            read_at_creation = (node.type, key) in btcpp_write._STAND_INS
            if key == "ID" or (read_at_creation and not btcpp_write._is_int(value)):
                return True
    return False
