"""What BehaviorTree.CPP knows: its built-in nodes, v3 names, and the IDs localbt gives leaves.

Shared by the writer (``btcpp_write``), the reader (``btcpp_read``) and the stub runs
(``btcpp_run``), so the three agree on which names are built in, reserved or conditions.
Leaves of generated trees get IDs derived from their text (:func:`derive_id`), unique within the
tree (:func:`assign_ids`); the text stays in ``name``.
"""

from __future__ import annotations

import re

from localbt.text import slug
from localbt.tree import (
    ACTION,
    BUILTIN_CONTROLS,
    BUILTIN_DECORATORS,
    CONDITION,
    Node,
    TaskTree,
    walk,
)

#: Leaves built into BehaviorTree.CPP v4 (never stubbed: registering them again is an error).
BUILTIN_LEAVES: dict[str, str] = {
    "AlwaysSuccess": ACTION,
    "AlwaysFailure": ACTION,
    "SetBlackboard": ACTION,
    "UnsetBlackboard": ACTION,
    "Script": ACTION,
    "Sleep": ACTION,
    "ScriptCondition": CONDITION,
    "WasEntryUpdated": CONDITION,
}

#: Controls and decorators built into BehaviorTree.CPP (``tree`` lists them by category).
BUILTIN_COMPOSITES: frozenset[str] = BUILTIN_CONTROLS | BUILTIN_DECORATORS

#: Controls in ``tree.BUILTIN_CONTROLS`` that the stock v4 factory does not register.
UNREGISTERED_CONTROLS = frozenset({"ManualSelector"})

#: v3 (and v2) spellings and their v4 names.
V3_RENAMES: dict[str, str] = {
    "SequenceStar": "SequenceWithMemory",
    "RetryUntilSuccesful": "RetryUntilSuccessful",
}

#: v3 built-in decorators that v4 removed: imported as custom decorators.
V3_DECORATORS = frozenset(
    {"BlackboardCheckInt", "BlackboardCheckDouble", "BlackboardCheckString", "BlackboardCheckBool"}
)

#: Leaf names that are conditions in Nav2 and common ROS packages, for files with no model.
KNOWN_CONDITIONS = frozenset(
    {
        "GoalUpdated", "GoalReached", "IsStuck", "IsBatteryLow", "IsBatteryCharging",
        "TransformAvailable", "DistanceTraveled", "TimeExpired", "InitialPoseReceived",
        "initialPoseReceived", "IsPathValid", "GlobalUpdatedGoal", "PathExpiringTimer",
        "AreErrorCodesPresent", "WouldAControllerRecoveryHelp", "WouldAPlannerRecoveryHelp",
        "WouldASmootherRecoveryHelp", "IsLocalized", "BooleanCondition", "AllGoalsAchieved",
    }
)
_CONDITION_NAME = re.compile(r"^(?:is|has|are|can|check|should|need|was|if)(?:[A-Z_]|$)", re.I)

#: Tags with meaning in the file structure; never used as a node type.
STRUCTURAL_TAGS = frozenset(
    {"root", "BehaviorTree", "TreeNodesModel", "include", "SubTree", "SubTreePlus",
     "Action", "Condition", "Control", "Decorator", "input_port", "output_port", "inout_port"}
)

#: Portable files keep a custom control's own type here and a stub node's ports under this prefix.
PORTABLE_TYPE_ATTR = "_localbt_type"
PORTABLE_PORT_PREFIX = "_p."


def is_condition_name(name: str) -> bool:
    """Heuristic for leaves of files without a TreeNodesModel entry (documented in formats.md)."""
    return name in KNOWN_CONDITIONS or bool(_CONDITION_NAME.match(name))


def is_custom(node: Node) -> bool:
    """A control or decorator that BehaviorTree.CPP does not build in (declared in the model)."""
    return not node.is_leaf and node.type not in BUILTIN_COMPOSITES


def derive_id(text: str, *, max_len: int = 48) -> str:
    """CamelCase identifier of a step text: ``"Put car at a conveyor"`` -> ``PutCarAtAConveyor``.

    Accents are dropped (NFKD), every other non-alphanumeric character splits words, words keep
    their inner capitals (so the rule is idempotent: ``derive_id(derive_id(t)) == derive_id(t)``),
    a leading digit gets the prefix ``N``, an empty result is ``Node``.
    """
    ident = slug(text, max_len, sep="", camel=True, whole_words=False, empty="Node")
    if ident[0].isdigit():
        ident = ("N" + ident)[:max_len]
    return ident


#: Node attribute (``Node.extra``, kept in tree JSON) naming the ``<BehaviorTree>`` an imported
#: node was the root of, inlined from a ``<SubTree>``: ``to_xml(subtrees=True)`` writes it back.
SUBTREE_KEY = "subtree"


def reserved_ids() -> set[str]:
    """Names a leaf ID or tree ID must not take: BehaviorTree.CPP's own nodes and tags."""
    return set(BUILTIN_COMPOSITES | set(BUILTIN_LEAVES) | STRUCTURAL_TAGS)


def assign_ids(root: Node) -> dict[tuple[str, str], str]:
    """Leaf ID of every (type, name) whose node has no explicit ID, unique within the tree.

    Pre-order; a clash with another text, an explicit ID or a BehaviorTree.CPP built-in gets the
    suffix ``_2``, ``_3``, ... The same text under the same type always shares one ID.
    """
    taken = reserved_ids()
    for _, node in walk(root):
        if node.is_leaf and node.id is not None:
            taken.add(node.id)
    out: dict[tuple[str, str], str] = {}
    for _, node in walk(root):
        if not node.is_leaf or node.id is not None:
            continue
        key = (node.type, node.name)
        if key in out:
            continue
        base = derive_id(node.name)
        candidate, n = base, 2
        while candidate in taken:
            candidate = f"{base}_{n}"
            n += 1
        taken.add(candidate)
        out[key] = candidate
    return out


def main_tree_id(tree: TaskTree, taken: set[str] | None = None) -> str:
    """``CamelCase`` of the root's name, or of the task when the root is unnamed.

    BehaviorTree.CPP refuses a tree ID that names a registered node, so a clash with a built-in
    or with a node ID of the tree gets the suffix ``Tree``.
    """
    root = tree.root
    named = root.name and root.name != root.type
    ident = derive_id(root.name if named else tree.task) if (named or tree.task) else "MainTree"
    clash = reserved_ids() | (taken or set())
    while ident in clash:
        ident += "Tree"
    return ident
