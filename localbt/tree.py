"""The one tree type of localbt: immutable behavior-tree nodes and the task document around them.

Generated trees use four node types (Sequence, Fallback, Action, Condition). Trees imported from
BehaviorTree.CPP may carry any other node kind; they keep their type, registration ID and ports so
that an import -> export round trip loses nothing.

Leaves are always ``Action`` or ``Condition``: a BehaviorTree.CPP leaf such as
``<ComputePathToPose goal="{goal}"/>`` becomes ``Node(type="Action", id="ComputePathToPose",
ports=(("goal", "{goal}"),))``. Control and decorator nodes use their BehaviorTree.CPP type name.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from localbt.errors import ValidationError

#: A port name the BehaviorTree.CPP writer can put in an attribute (ASCII, as BehaviorTree.CPP
#: itself reads port names); the readers refuse others, so validate, export and tick agree.
PORT_NAME_RE = re.compile(r"\A[A-Za-z_][A-Za-z0-9_.\-]*\Z")


class Category(str, enum.Enum):
    """What a node does in a tree, which decides how many children it may have."""

    CONTROL = "control"
    DECORATOR = "decorator"
    ACTION = "action"
    CONDITION = "condition"


#: The largest tree any reader accepts (JSON and XML alike, after inlining subtrees): levels
#: from the root, and nodes. Real trees are a few levels deep; deeper is a mistake or an attack.
MAX_DEPTH = 256
MAX_NODES = 100_000

ACTION = "Action"
CONDITION = "Condition"
SEQUENCE = "Sequence"
FALLBACK = "Fallback"

#: Control nodes built into BehaviorTree.CPP v4 (plus v3 spellings still found in the wild).
BUILTIN_CONTROLS: frozenset[str] = frozenset(
    {
        "Sequence",
        "SequenceWithMemory",
        "ReactiveSequence",
        "Fallback",
        "ReactiveFallback",
        "Parallel",
        "ParallelAll",
        "IfThenElse",
        "WhileDoElse",
        "Switch2",
        "Switch3",
        "Switch4",
        "Switch5",
        "Switch6",
        "AsyncSequence",
        "AsyncFallback",
        "ManualSelector",
    }
)

#: Decorator nodes built into BehaviorTree.CPP v4.
BUILTIN_DECORATORS: frozenset[str] = frozenset(
    {
        "Inverter",
        "ForceSuccess",
        "ForceFailure",
        "KeepRunningUntilFailure",
        "Repeat",
        "RetryUntilSuccessful",
        "Timeout",
        "Delay",
        "RunOnce",
        "Precondition",
        "LoopInt",
        "LoopDouble",
        "LoopString",
        "LoopBool",
        "SkipUnlessUpdated",
        "WaitValueUpdate",
    }
)

LEAF_TYPES: frozenset[str] = frozenset({ACTION, CONDITION})


@dataclass(frozen=True)
class Node:
    """One behavior-tree node.

    ``id`` is the BehaviorTree.CPP registration ID of a leaf; ``None`` means "derive it from the
    name" (generated trees). ``ports`` are the node's other XML attributes in document order.
    ``category`` is only needed for node types localbt does not know (custom controls and
    decorators of imported trees); for every other type it is derived from ``type``.
    """

    type: str
    name: str
    children: tuple[Node, ...] = ()
    id: str | None = None
    ports: tuple[tuple[str, str], ...] = ()
    category: Category | None = None
    #: JSON keys of this node that localbt does not know, kept so a JSON round trip loses nothing.
    extra: Mapping[str, Any] = field(default_factory=dict, hash=False, compare=True)
    #: The palette skill a generated leaf is bound to (``localbt.construction.skills``); its
    #: ``id`` is then the skill's node ID and its ``ports`` the skill's arguments.
    skill: str | None = None

    @property
    def kind(self) -> Category:
        """The node's category, derived from its type where localbt knows the type."""
        if self.type == ACTION:
            return Category.ACTION
        if self.type == CONDITION:
            return Category.CONDITION
        if self.type in BUILTIN_CONTROLS:
            return Category.CONTROL
        if self.type in BUILTIN_DECORATORS:
            return Category.DECORATOR
        if self.category is not None:
            return self.category
        # A custom type with no declared category: judge by shape, as BehaviorTree.CPP would
        # have to from its TreeNodesModel.
        return Category.DECORATOR if len(self.children) == 1 else Category.CONTROL

    @property
    def is_leaf(self) -> bool:
        return self.kind in (Category.ACTION, Category.CONDITION)

    def with_children(self, children: tuple[Node, ...] | list[Node]) -> Node:
        return replace(self, children=tuple(children))

    def port(self, key: str) -> str | None:
        for k, v in self.ports:
            if k == key:
                return v
        return None


@dataclass(frozen=True)
class SourceRef:
    """Which knowledge-base tree a generated tree was prompted with."""

    id: str
    task: str
    score: float | None = None


@dataclass(frozen=True)
class TaskTree:
    """A task and its tree: the document of ``localbt.tree/1``.

    Knowledge-base entries fill ``id``, ``domain`` and optionally ``description``; generated trees
    fill ``source``. ``extra`` keeps JSON keys that localbt does not know, so they survive a round
    trip.
    """

    task: str
    root: Node
    source: SourceRef | None = None
    id: str | None = None
    domain: str | None = None
    description: str | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)


# --- building -------------------------------------------------------------------------------


def action(name: str, **kw: Any) -> Node:
    return Node(ACTION, name, **kw)


def condition(name: str, **kw: Any) -> Node:
    return Node(CONDITION, name, **kw)


def sequence(name: str, children: list[Node] | tuple[Node, ...]) -> Node:
    return Node(SEQUENCE, name, tuple(children))


def fallback(name: str, children: list[Node] | tuple[Node, ...]) -> Node:
    return Node(FALLBACK, name, tuple(children))


def phase_name(index: int) -> str:
    """The name of the ``index``-th (1-based) second-layer Sequence of a Phase-Step tree."""
    return f"Phase {index}"


def three_layer(task: str, phases: list[list[str]] | tuple[tuple[str, ...], ...]) -> Node:
    """Root Sequence -> one Sequence per phase -> Action leaves (the Phase-Step shape)."""
    return sequence(
        task,
        [sequence(phase_name(i), [action(s) for s in steps]) for i, steps in enumerate(phases, 1)],
    )


# --- walking --------------------------------------------------------------------------------


def child_segment(child: Node, index: int) -> str:
    """Path segment of a child: composites by name, leaves by position (``Step 3``)."""
    if child.is_leaf:
        return f"Step {index}" if child.type == ACTION else f"Condition {index}"
    return child.name or f"#{index}"


def walk(root: Node, path: str = "root") -> Iterator[tuple[str, Node]]:
    """Depth-first, pre-order (path, node) pairs; paths look like ``root/Phase 2/Step 3``."""
    stack = [(path, root)]  # iterative: no recursion limit on deep trees
    while stack:
        here, node = stack.pop()
        yield here, node
        stack.extend(
            (f"{here}/{child_segment(child, i)}", child)
            for i, child in reversed(list(enumerate(node.children, 1)))
        )


def leaves(root: Node) -> list[Node]:
    return [n for _, n in walk(root) if n.is_leaf]


def actions(root: Node) -> list[Node]:
    return [n for _, n in walk(root) if n.type == ACTION]


def step_texts(tree: Node | TaskTree) -> list[str]:
    """Names of every Action, depth first: the "steps" that best-of-k and the measures count."""
    return [n.name for n in actions(tree.root if isinstance(tree, TaskTree) else tree)]


def phase_compliance(tree: Node | TaskTree, phases: int | None) -> bool | None:
    """Did the tree get the asked-for number of phases? ``None`` when none was asked for."""
    if phases is None:
        return None
    root = tree.root if isinstance(tree, TaskTree) else tree
    return sum(1 for c in root.children if not c.is_leaf) == phases


def portable_control(type_: str) -> str:
    """The built-in control a custom control becomes in portable mode (nearest in behaviour):
    what the exporters write and what the plan check reads a custom control as."""
    low = type_.lower()
    if "parallel" in low:
        return "Parallel"
    if any(w in low for w in ("fallback", "selector", "recovery", "roundrobin", "switch")):
        return "ReactiveFallback" if "reactive" in low else "Fallback"
    if "reactive" in low:
        return "ReactiveSequence"
    return "Sequence"


def depth(root: Node) -> int:
    """Number of layers: a lone leaf has depth 1, a Phase-Step tree depth 3."""
    deepest, stack = 0, [(root, 1)]
    while stack:
        node, level = stack.pop()
        deepest = max(deepest, level)
        stack.extend((child, level + 1) for child in node.children)
    return deepest


def is_three_layer(root: Node) -> bool:
    """True for the Phase-Step shape: Sequence of Sequences of Actions."""
    return (
        root.type == SEQUENCE
        and bool(root.children)
        and all(
            p.type == SEQUENCE and p.children and all(s.type == ACTION for s in p.children)
            for p in root.children
        )
    )


def phases_of(root: Node) -> list[list[str]]:
    """The step texts of a Phase-Step tree, phase by phase."""
    if not is_three_layer(root):
        raise ValidationError("not a 3-layer Phase-Step tree", path="root")
    return [[s.name for s in p.children] for p in root.children]


# --- validation -----------------------------------------------------------------------------


def validate(root: Node) -> None:
    """Raise ``ValidationError`` naming the first node that breaks a structural rule."""
    # BehaviorTree.CPP registers one kind per ID: a leaf ID that is also a leaf of the other kind,
    # or the type of a custom control or decorator, cannot be declared (nor exported).
    kinds: dict[str, str] = {}
    for path, node in walk(root):
        if not node.type or not node.type.strip():
            raise ValidationError("node type is empty", path=path)
        if not node.name or not node.name.strip():
            raise ValidationError(f"{node.type} has an empty name", path=path)
        kind = node.kind
        n = len(node.children)
        if kind in (Category.ACTION, Category.CONDITION) and n:
            raise ValidationError(f"{node.type} is a leaf but has {n} children", path=path)
        if kind is Category.CONTROL and n == 0:
            raise ValidationError(f"{node.type} has no children", path=path)
        if kind is Category.DECORATOR and n != 1:
            raise ValidationError(f"decorator {node.type} needs exactly 1 child, has {n}", path=path)
        composite = "Control" if kind is Category.CONTROL else "Decorator"
        ident, as_kind = (node.id, node.type) if node.is_leaf else (node.type, composite)
        builtin = node.type in BUILTIN_CONTROLS or node.type in BUILTIN_DECORATORS
        if ident is not None and (node.is_leaf or not builtin):
            first = kinds.setdefault(ident, as_kind)
            if first != as_kind:
                raise ValidationError(
                    f"ID {ident!r} is used both as {first} and as {as_kind}", path=path
                )
        for key, _ in node.ports:
            if not PORT_NAME_RE.match(key) or key == "name":
                raise ValidationError(
                    f"port name {key!r} is not one BehaviorTree.CPP XML can carry (letters, "
                    "digits, '_', '.', '-', not starting with a digit; not 'name')",
                    path=path,
                )
