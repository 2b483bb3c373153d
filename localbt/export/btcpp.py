"""BehaviorTree.CPP XML: v4 export, v3/v4 import, and ticking in the real engine.

Export (:func:`to_xml`) writes one ``<BehaviorTree>`` and a ``<TreeNodesModel>`` declaring every
Action, Condition and custom control/decorator, so Groot2 opens the file. Leaves of generated trees
get IDs derived from their text (:func:`derive_id`), unique within the tree; the text stays in
``name``. Two modes:

* faithful (default): every node as it is, ports and custom node types included; a robot that
  registers those node types loads it.
* portable (``portable=True``): loads into a stock BehaviorTree.CPP with only stub leaves and stub
  decorators registered. Custom controls (Nav2's PipelineSequence, RecoveryNode, RoundRobin, ...)
  become the nearest built-in control with the original type in ``_localbt_type``; ports of stub
  nodes are written as ``_p.<port>`` (BehaviorTree.CPP ignores attributes starting with ``_`` but
  would refuse ports its stubs do not declare). Import undoes both, so either file reads back to
  the same tree.

Import (:func:`from_xml`) reads v3 and v4 files: ``main_tree_to_execute``, several trees with
``<SubTree>`` inlined (port remapping applied, cycles refused), the v3 generic forms
``<Action ID=...>``/``<Condition ID=...>``/``<Control ID=...>``/``<Decorator ID=...>``, v3
renamed nodes, TreeNodesModel, ports and comments. The XML is untrusted (see ``xmlsafe``).
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Iterable
from dataclasses import dataclass, field

from localbt.errors import ExportError, ValidationError, XMLImportError
from localbt.export import TickResult
from localbt.export.xmlsafe import Element, parse
from localbt.tree import (
    ACTION,
    BUILTIN_CONTROLS,
    BUILTIN_DECORATORS,
    CONDITION,
    Category,
    Node,
    TaskTree,
    child_segment,
    validate,
    walk,
)

# --- what BehaviorTree.CPP knows -------------------------------------------------------------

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

#: Controls in ``tree.BUILTIN_CONTROLS`` that the stock v4 factory does not register.
_UNREGISTERED_CONTROLS = frozenset({"ManualSelector"})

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
_STRUCTURAL = frozenset(
    {"root", "BehaviorTree", "TreeNodesModel", "include", "SubTree", "SubTreePlus",
     "Action", "Condition", "Control", "Decorator", "input_port", "output_port", "inout_port"}
)

#: Attributes of a ``<SubTree>`` element that are not port remappings.
_SUBTREE_OWN = frozenset({"ID", "name", "__shared_blackboard", "_autoremap", "__autoremap"})

_CONTROL_NAME = re.compile(
    r"(?i)sequence|fallback|selector|parallel|pipeline|recovery|roundrobin|switch"
)

PORTABLE_TYPE_ATTR = "_localbt_type"
PORTABLE_PORT_PREFIX = "_p."

MAX_NODES = 100_000
_XML_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_BAD_CHARS = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def is_condition_name(name: str) -> bool:
    """Heuristic for leaves of files without a TreeNodesModel entry (documented in formats.md)."""
    return name in KNOWN_CONDITIONS or bool(_CONDITION_NAME.match(name))


def portable_control(type_: str) -> str:
    """The built-in control a custom control becomes in portable mode (nearest in behaviour)."""
    low = type_.lower()
    if "parallel" in low:
        return "Parallel"
    if any(w in low for w in ("fallback", "selector", "recovery", "roundrobin", "switch")):
        return "ReactiveFallback" if "reactive" in low else "Fallback"
    if "reactive" in low:
        return "ReactiveSequence"
    return "Sequence"


#: Numeric ports of built-ins that BehaviorTree.CPP reads or converts when it creates the tree:
#: in portable mode a value that is not a whole number (a blackboard reference, an empty
#: string) is replaced by this stand-in ("-": left out, the port has a default) and kept in
#: ``_p.<port>``.
_STAND_INS: dict[tuple[str, str], str] = {
    ("Repeat", "num_cycles"): "1",
    ("RetryUntilSuccessful", "num_attempts"): "1",
    ("Timeout", "msec"): "60000",
    ("Delay", "delay_msec"): "0",
    ("Parallel", "success_count"): "-",
    ("Parallel", "failure_count"): "-",
}


def _is_int(value: str) -> bool:
    try:
        int(value)
    except ValueError:
        return False
    return True


_SWITCH = re.compile(r"^Switch(\d)$")


def _portable_tag(node: Node) -> str | None:
    """The built-in a composite becomes in portable mode, or None when it loads as it is.

    Custom controls and ``ManualSelector`` are not in a stock factory; a built-in control with a
    child count BehaviorTree.CPP refuses at run time (IfThenElse/WhileDoElse need 2-3 children,
    SwitchN needs N+1) could not be ticked. All become the nearest runnable control.
    """
    if node.kind is not Category.CONTROL:
        return None
    n = len(node.children)
    if node.type in _UNREGISTERED_CONTROLS:
        return "Fallback"
    if node.type in ("IfThenElse", "WhileDoElse"):
        return None if 2 <= n <= 3 else "Sequence"
    m = _SWITCH.match(node.type)
    if m:
        return None if n == int(m.group(1)) + 1 else "Fallback"
    if node.type in BUILTIN_CONTROLS:
        return None
    return portable_control(node.type)


# --- leaf IDs --------------------------------------------------------------------------------


def derive_id(text: str, *, max_len: int = 48) -> str:
    """CamelCase identifier of a step text: ``"Put car at a conveyor"`` -> ``PutCarAtAConveyor``.

    Accents are dropped (NFKD), every other non-alphanumeric character splits words, words keep
    their inner capitals (so the rule is idempotent: ``derive_id(derive_id(t)) == derive_id(t)``),
    a leading digit gets the prefix ``N``, an empty result is ``Node``.
    """
    ascii_text = unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")
    words = re.findall(r"[A-Za-z0-9]+", ascii_text)
    ident = "".join(w[0].upper() + w[1:] for w in words)[:max_len]
    if not ident:
        return "Node"
    if ident[0].isdigit():
        ident = ("N" + ident)[:max_len]
    return ident


def _reserved_ids() -> set[str]:
    return set(BUILTIN_CONTROLS | BUILTIN_DECORATORS | set(BUILTIN_LEAVES) | _STRUCTURAL)


def assign_ids(root: Node) -> dict[tuple[str, str], str]:
    """Leaf ID of every (type, name) whose node has no explicit ID, unique within the tree.

    Pre-order; a clash with another text, an explicit ID or a BehaviorTree.CPP built-in gets the
    suffix ``_2``, ``_3``, ... The same text under the same type always shares one ID.
    """
    taken = _reserved_ids()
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


# --- export ----------------------------------------------------------------------------------


def _attr(value: str, path: str) -> str:
    if _BAD_CHARS.search(value):
        raise ExportError(f"{path}: text {value!r} holds a character XML cannot carry")
    return (
        value.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
        .replace('"', "&quot;").replace("\n", "&#10;").replace("\r", "&#13;")
        .replace("\t", "&#9;")
    )


@dataclass
class _Model:
    kind: str
    ports: set[str] = field(default_factory=set)


def _is_custom(node: Node) -> bool:
    return not node.is_leaf and node.type not in BUILTIN_CONTROLS | BUILTIN_DECORATORS


def main_tree_id(tree: TaskTree, taken: set[str] | None = None) -> str:
    """``CamelCase`` of the root's name, or of the task when the root is unnamed.

    BehaviorTree.CPP refuses a tree ID that names a registered node, so a clash with a built-in
    or with a node ID of the tree gets the suffix ``Tree``.
    """
    root = tree.root
    named = root.name and root.name != root.type
    ident = derive_id(root.name if named else tree.task) if (named or tree.task) else "MainTree"
    clash = _reserved_ids() | (taken or set())
    while ident in clash:
        ident += "Tree"
    return ident


def to_xml(tree: TaskTree, *, portable: bool = False) -> str:
    """BehaviorTree.CPP v4 XML of ``tree`` (see the module doc for ``portable``)."""
    validate(tree.root)
    ids = assign_ids(tree.root)
    models: dict[str, _Model] = {}
    lines: list[str] = []

    def declare(ident: str, kind: str, ports: Iterable[str], path: str) -> None:
        model = models.setdefault(ident, _Model(kind))
        if model.kind != kind:
            raise ExportError(f"{path}: ID {ident!r} is used both as {model.kind} and as {kind}")
        model.ports.update(ports)

    def emit(node: Node, path: str, depth: int) -> None:
        pad = "  " * depth
        attrs: list[tuple[str, str]] = []
        hide_ports = False
        if node.is_leaf:
            ident = node.id if node.id is not None else ids[(node.type, node.name)]
            builtin = ident in BUILTIN_LEAVES
            if not builtin:
                declare(ident, node.type, (k for k, _ in node.ports), path)
            hide_ports = portable and not builtin
            plain = (
                bool(_XML_NAME.match(ident))
                and ident not in _STRUCTURAL
                and ident not in BUILTIN_CONTROLS
                and ident not in BUILTIN_DECORATORS
                and BUILTIN_LEAVES.get(ident, node.type) == node.type
            )
            if plain:
                tag = ident
            else:
                tag = node.type
                attrs.append(("ID", ident))
            default_name = ident
        else:
            custom = _is_custom(node)
            kind = "Control" if node.kind is Category.CONTROL else "Decorator"
            if custom:
                declare(node.type, kind, (k for k, _ in node.ports), path)
            tag = node.type
            if portable:
                mapped = _portable_tag(node)
                if mapped is not None:
                    tag, custom = mapped, True
            if not _XML_NAME.match(tag) or tag in _STRUCTURAL:
                attrs.append(("ID", tag))
                tag = kind
            default_name = node.type
            hide_ports = portable and custom
        generic_id = any(k == "ID" for k, _ in attrs)
        for key, _ in node.ports:
            if not _XML_NAME.match(key) or key == "name" or (generic_id and key == "ID"):
                raise ExportError(f"{path}: port name {key!r} cannot be written as an attribute")
            if key == PORTABLE_TYPE_ATTR or key.startswith(PORTABLE_PORT_PREFIX):
                raise ExportError(f"{path}: port name {key!r} is reserved by localbt")
        if node.name != default_name:
            attrs.append(("name", node.name))
        generic_tag = tag in ("Control", "Decorator")
        if portable and tag != node.type and not node.is_leaf and not generic_tag:
            attrs.append((PORTABLE_TYPE_ATTR, node.type))
        for key, value in node.ports:
            hide = hide_ports or (portable and key == "ID")
            stand_in = _STAND_INS.get((node.type, key), "") if portable and not hide else ""
            if stand_in and not _is_int(value):
                # Read when the tree is created: it must be a number there (docs/formats.md).
                if stand_in != "-":
                    attrs.append((key, stand_in))
                hide = True
            attrs.append((PORTABLE_PORT_PREFIX + key if hide else key, value))
        text = "".join(f' {k}="{_attr(v, path)}"' for k, v in attrs)
        if not node.children:
            lines.append(f"{pad}<{tag}{text}/>")
            return
        lines.append(f"{pad}<{tag}{text}>")
        for i, child in enumerate(node.children, 1):
            emit(child, f"{path}/{child_segment(child, i)}", depth + 1)
        lines.append(f"{pad}</{tag}>")

    used = set(ids.values()) | {n.id for _, n in walk(tree.root) if n.id is not None}
    used |= {n.type for _, n in walk(tree.root) if not n.is_leaf}
    main = main_tree_id(tree, used)
    lines.append('<?xml version="1.0" encoding="UTF-8"?>')
    lines.append(f'<root BTCPP_format="4" main_tree_to_execute="{_attr(main, "root")}">')
    lines.append(f'  <BehaviorTree ID="{_attr(main, "root")}">')
    emit(tree.root, "root", 2)
    lines.append("  </BehaviorTree>")
    order = {ACTION: 0, CONDITION: 1, "Control": 2, "Decorator": 3}
    if models:
        lines.append("  <TreeNodesModel>")
        for ident, model in sorted(models.items(), key=lambda kv: (order[kv[1].kind], kv[0])):
            head = f'    <{model.kind} ID="{_attr(ident, "TreeNodesModel")}"'
            if not model.ports:
                lines.append(head + "/>")
                continue
            lines.append(head + ">")
            for port in sorted(model.ports):
                lines.append(f'      <input_port name="{_attr(port, "TreeNodesModel")}"/>')
            lines.append(f"    </{model.kind}>")
        lines.append("  </TreeNodesModel>")
    else:
        lines.append("  <TreeNodesModel/>")
    lines.append("</root>")
    return "\n".join(lines) + "\n"


# --- import ----------------------------------------------------------------------------------


@dataclass
class _Ctx:
    source: str
    version: int
    trees: dict[str, Element]
    models: dict[str, str]
    includes: list[str]
    shapes: dict[str, set[int]]
    notes: list[str] = field(default_factory=list)
    count: int = 0

    def note(self, el: Element, text: str) -> None:
        self.notes.append(f"line {el.line}: {text}")


def _read_models(el: Element, models: dict[str, str]) -> None:
    for decl in el.children:
        ident = decl.get("ID")
        if decl.tag in ("Action", "Condition", "Control", "Decorator", "SubTree") and ident:
            models[ident] = decl.tag


def _remap(value: str, remap: dict[str, str]) -> str:
    if remap and value.startswith("{") and value.endswith("}"):
        return remap.get(value[1:-1], value)
    return value


def _v3_parallel(ports: list[tuple[str, str]], n_children: int) -> list[tuple[str, str]]:
    """v3 Parallel ports in v4 terms: ``threshold`` T -> success_count T, failure_count N-T+1."""
    out: list[tuple[str, str]] = []
    for key, value in ports:
        if key == "threshold":
            out.append(("success_count", value))
            try:
                out.append(("failure_count", str(n_children - int(value) + 1)))
            except ValueError:
                pass
        elif key == "success_threshold":
            out.append(("success_count", value))
        elif key == "failure_threshold":
            out.append(("failure_count", value))
        else:
            out.append((key, value))
    return out


def _build(el: Element, ctx: _Ctx, stack: tuple[str, ...], remap: dict[str, str]) -> Node:
    ctx.count += 1
    if ctx.count > MAX_NODES:
        raise XMLImportError(f"{ctx.source}: more than {MAX_NODES} nodes after inlining subtrees")
    where = el.where(ctx.source)
    tag = el.tag
    attrs = [(k, _remap(v, remap)) for k, v in el.attrs]

    if tag in ("SubTree", "SubTreePlus"):
        return _inline(el, attrs, ctx, stack, remap)

    generic = tag in ("Action", "Condition", "Control", "Decorator")
    if generic:
        ident = el.get("ID")
        if not ident:
            raise XMLImportError(f"{where}: <{tag}> without an ID attribute")
        attrs = [(k, v) for k, v in attrs if k != "ID"]
        type_ = ident
    elif tag in _STRUCTURAL:
        raise XMLImportError(f"{where}: <{tag}> cannot appear inside a tree")
    else:
        type_ = tag

    name = None
    ports: list[tuple[str, str]] = []
    declared_type = None
    for key, value in attrs:
        if key == "name":
            name = value
        elif key == PORTABLE_TYPE_ATTR:
            declared_type = value
        elif key.startswith(PORTABLE_PORT_PREFIX):
            ports.append((key[len(PORTABLE_PORT_PREFIX):], value))
        else:
            ports.append((key, value))
    hidden = [k for k, _ in attrs if k.startswith(PORTABLE_PORT_PREFIX)]
    if hidden:
        # A portable stand-in "k" followed by the original "_p.k": the original wins, in place.
        originals = {k[len(PORTABLE_PORT_PREFIX):]: v for k, v in attrs
                     if k.startswith(PORTABLE_PORT_PREFIX)}
        plain = {k for k, _ in attrs if not k.startswith(PORTABLE_PORT_PREFIX)}
        merged: list[tuple[str, str]] = []
        for k, v in ports:
            if k in originals and k in plain:
                if k not in {m for m, _ in merged}:
                    merged.append((k, originals[k]))
                continue
            merged.append((k, v))
        ports = merged
    if declared_type:
        type_ = declared_type
    type_ = V3_RENAMES.get(type_, type_)

    children = [
        _build(child, ctx, stack, remap) for child in el.children
    ]
    model = ctx.models.get(type_)
    if generic and tag in ("Action", "Condition"):
        leaf_kind: str | None = tag
    elif type_ in BUILTIN_CONTROLS or type_ in BUILTIN_DECORATORS or declared_type:
        leaf_kind = None
    elif type_ in BUILTIN_LEAVES:
        leaf_kind = BUILTIN_LEAVES[type_]
    elif model in ("Action", "Condition"):
        leaf_kind = model
    elif model in ("Control", "Decorator") or (generic and tag in ("Control", "Decorator")):
        leaf_kind = None
    else:
        leaf_kind = None if children else (CONDITION if is_condition_name(type_) else ACTION)

    if leaf_kind is not None:
        if children:
            raise XMLImportError(
                f"{where}: {type_!r} is a {leaf_kind} (a leaf) but has {len(children)} children"
            )
        return Node(leaf_kind, name or type_, (), type_, tuple(ports))

    if type_ in BUILTIN_DECORATORS or type_ in BUILTIN_CONTROLS:
        if not children:
            ctx.note(el, f"{type_} has no child: AlwaysSuccess added")
            children = [Node(ACTION, "AlwaysSuccess", (), "AlwaysSuccess")]
        elif type_ in BUILTIN_DECORATORS and len(children) > 1:
            ctx.note(el, f"decorator {type_} has {len(children)} children: wrapped in a Sequence")
            children = [Node("Sequence", "Sequence", tuple(children))]
    if ctx.version == 3 and type_ == "Parallel":
        ports = _v3_parallel(ports, len(children))
    category: Category | None = None
    if type_ not in BUILTIN_CONTROLS and type_ not in BUILTIN_DECORATORS:
        declared = model or (tag if generic else None)
        category = _category(type_, declared, bool(declared_type), ctx)
        if category is Category.CONTROL and declared == "Decorator" and len(children) != 1:
            ctx.note(el, f"{type_} is declared a Decorator but has {len(children)} children: "
                     "imported as a control")
    return Node(type_, name or type_, tuple(children), None, tuple(ports), category)


def _category(type_: str, declared: str | None, mapped: bool, ctx: _Ctx) -> Category:
    """One category per custom type for the whole file, so its TreeNodesModel agrees with itself.

    A decorator has one child wherever it is used; a type declared (or named) as a control, or
    used anywhere with another number of children, is a control.
    """
    if mapped or declared == "Control":
        return Category.CONTROL
    single = ctx.shapes.get(type_, set()) == {1}
    if declared == "Decorator" or type_ in V3_DECORATORS:
        return Category.DECORATOR if single else Category.CONTROL
    looks_control = bool(_CONTROL_NAME.search(type_))
    return Category.DECORATOR if single and not looks_control else Category.CONTROL


def _inline(
    el: Element,
    attrs: list[tuple[str, str]],
    ctx: _Ctx,
    stack: tuple[str, ...],
    remap: dict[str, str],
) -> Node:
    where = el.where(ctx.source)
    ident = el.get("ID")
    if not ident:
        raise XMLImportError(f"{where}: <{el.tag}> without an ID attribute")
    if ident in stack:
        chain = " -> ".join((*stack, ident))
        raise XMLImportError(f"{where}: SubTree cycle {chain}")
    target = ctx.trees.get(ident)
    if target is None:
        # Defined in an <include>d file (never read: it is a path on someone else's disk) or
        # nowhere: keep the call as a leaf of that ID so the rest of the tree still imports.
        hint = f"; the file includes {', '.join(ctx.includes)}" if ctx.includes else ""
        ctx.note(el, f"SubTree {ident!r} is not defined in this file{hint}: kept as an Action")
        ports = tuple((k, v) for k, v in attrs if k not in _SUBTREE_OWN)
        return Node(ACTION, el.get("name") or ident, (), ident, ports)
    # Inlining shares one blackboard: a port "{k}" inside the subtree reads what the SubTree
    # element remaps k to in the parent ("{goal}" or a literal value).
    child_remap = {k: v for k, v in attrs if k not in _SUBTREE_OWN}
    return _tree_root(target, ctx, (*stack, ident), child_remap)


def _tree_root(tree_el: Element, ctx: _Ctx, stack: tuple[str, ...], remap: dict[str, str]) -> Node:
    nodes = list(tree_el.children)
    ident = tree_el.get("ID") or "?"
    if not nodes:
        ctx.note(tree_el, f"BehaviorTree {ident!r} is empty: imported as AlwaysSuccess")
        return Node(ACTION, ident, (), "AlwaysSuccess")
    if len(nodes) != 1:
        raise XMLImportError(
            f"{tree_el.where(ctx.source)}: BehaviorTree {ident!r} must hold exactly one root "
            f"node, has {len(nodes)}"
        )
    return _build(nodes[0], ctx, stack, remap)


def _type_of(el: Element) -> str:
    """The node type an element stands for (generic forms, portable and v3 names resolved)."""
    type_ = el.get("ID") or el.tag if el.tag in ("Control", "Decorator") else el.tag
    type_ = el.get(PORTABLE_TYPE_ATTR) or type_
    return V3_RENAMES.get(type_, type_)


def _collect_shapes(el: Element, shapes: dict[str, set[int]]) -> None:
    """Child counts of every node type, to give a custom type one category for the file."""
    for child in el.children:
        shapes.setdefault(_type_of(child), set()).add(len(child.children))
        _collect_shapes(child, shapes)


def from_xml(text: str, *, source: str = "<xml>") -> TaskTree:
    """The main tree of a BehaviorTree.CPP v3 or v4 XML document as a :class:`TaskTree`."""
    root = parse(text, source=source)
    if root.tag != "root":
        raise XMLImportError(
            f"{root.where(source)}: the document element is <{root.tag}>, not <root>"
        )
    fmt = root.get("BTCPP_format")
    if fmt is None or fmt.strip() == "3":
        version = 3
    elif fmt.strip() == "4":
        version = 4
    else:
        raise XMLImportError(f"{root.where(source)}: BTCPP_format={fmt!r} is not 3 or 4")
    trees: dict[str, Element] = {}
    models: dict[str, str] = {}
    includes: list[str] = []
    order: list[str] = []
    notes: list[str] = []
    for child in root.children:
        if child.tag == "BehaviourTree":
            notes.append(f"line {child.line}: <BehaviourTree> read as <BehaviorTree>")
            child.tag = "BehaviorTree"
        if child.tag == "BehaviorTree":
            ident = child.get("ID") or ("MainTree" if not trees else None)
            if ident is None:
                raise XMLImportError(f"{child.where(source)}: <BehaviorTree> without an ID")
            if ident in trees:
                raise XMLImportError(f"{child.where(source)}: BehaviorTree {ident!r} defined twice")
            trees[ident] = child
            order.append(ident)
        elif child.tag == "TreeNodesModel":
            _read_models(child, models)
        elif child.tag == "include":
            includes.append(child.get("path") or "?")
        else:
            raise XMLImportError(
                f"{child.where(source)}: unexpected <{child.tag}> under <root> "
                "(expected BehaviorTree, TreeNodesModel or include)"
            )
    if not trees:
        raise XMLImportError(f"{root.where(source)}: no <BehaviorTree> in the document")
    main = root.get("main_tree_to_execute")
    if main is None:
        if len(trees) > 1:
            raise XMLImportError(
                f"{root.where(source)}: {len(trees)} trees and no main_tree_to_execute"
            )
        main = order[0]
    if main not in trees:
        # Seen in real files after a tree was renamed: run the tree no other tree calls.
        called = {el.get("ID") for t in trees.values() for el in _iter(t)
                  if el.tag in ("SubTree", "SubTreePlus")}
        fallback = next((t for t in order if t not in called), order[0])
        notes.append(f"main_tree_to_execute={main!r} names no BehaviorTree: ran {fallback!r}")
        main = fallback
    shapes: dict[str, set[int]] = {}
    for tree_el in trees.values():
        _collect_shapes(tree_el, shapes)
    ctx = _Ctx(source, version, trees, models, includes, shapes, notes)
    node = _tree_root(trees[main], ctx, (main,), {})
    try:
        validate(node)
    except ValidationError as exc:
        raise XMLImportError(f"{source}: {exc}") from None
    main_children = trees[main].children
    named = bool(main_children) and main_children[0].get("name") is not None
    task = node.name if named or node.name != (node.id or node.type) else main
    extra = {"import_notes": list(ctx.notes)} if ctx.notes else {}
    return TaskTree(task=task, root=node, extra=extra)


def _iter(el: Element) -> Iterable[Element]:
    yield el
    for child in el.children:
        yield from _iter(child)


# --- ticking in the real BehaviorTree.CPP ----------------------------------------------------

#: Ports of built-in nodes that a stub run must be able to read without a real blackboard.
_LOOP_PORTS = {"Repeat": "num_cycles", "RetryUntilSuccessful": "num_attempts"}


def tick_ready(node: Node, loop_limit: int) -> Node:
    """The tree a stub run ticks: loops bounded, delays zero, unreadable timeouts made readable.

    A stub run checks that the engine accepts and runs the structure; waiting out a
    ``Delay delay_msec="3000"`` or looping ``Repeat num_cycles="-1"`` forever would check nothing.
    """
    ports = list(node.ports)
    if node.type in _LOOP_PORTS:
        key = _LOOP_PORTS[node.type]
        new = []
        for k, v in ports:
            if k == key:
                try:
                    n = int(v)
                    v = str(loop_limit if n < 0 or n > loop_limit else n)
                except ValueError:
                    v = str(loop_limit)
            new.append((k, v))
        ports = new
    elif node.type == "Delay":
        ports = [(k, "0" if k == "delay_msec" else v) for k, v in ports]
    elif node.type == "Timeout":
        ports = [(k, v if k != "msec" or v.strip().isdigit() else "60000") for k, v in ports]
    elif node.type == "Sleep":
        ports = [(k, "0" if k == "msec" else v) for k, v in ports]
    elif node.type == "Parallel":
        ports = [(k, v) for k, v in ports if v.strip().lstrip("-").isdigit()]
    children = tuple(tick_ready(c, loop_limit) for c in node.children)
    return Node(node.type, node.name, children, node.id, tuple(ports), node.category)


def tick(
    tree: TaskTree,
    *,
    condition_status: str = "FAILURE",
    max_ticks: int = 100,
    loop_limit: int = 3,
    max_trace: int = 10_000,
) -> TickResult:
    """Load ``tree`` (portable v4 XML) into BehaviorTree.CPP with stub leaves and tick it.

    Actions succeed, Conditions return ``condition_status``, custom decorators pass their
    child's status through. Root ticks stop when the tree is no longer RUNNING or after
    ``max_ticks`` or once ``max_trace`` stub ticks are recorded (a tree that keeps running,
    e.g. under ``KeepRunningUntilFailure``, is reported with ``complete=False``). Loops are
    bounded by ``loop_limit`` and delays set to zero (see :func:`tick_ready`).
    """
    status_name = condition_status.upper()
    if status_name not in ("SUCCESS", "FAILURE"):
        raise ExportError(f"condition status {condition_status!r} is not SUCCESS or FAILURE")
    try:
        import behaviortreepy as bt
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ExportError(f"BehaviorTree.CPP bindings (behaviortreepy) missing: {exc}") from None

    ready = TaskTree(task=tree.task, root=tick_ready(tree.root, loop_limit))
    xml = to_xml(ready, portable=True)
    ids = assign_ids(ready.root)
    trace: list[tuple[str, str]] = []
    factory = bt.BehaviorTreeFactory()
    cond = bt.NodeStatus.SUCCESS if status_name == "SUCCESS" else bt.NodeStatus.FAILURE
    registered: set[str] = set()

    def leaf_stub(status: object, label: str):  # type: ignore[no-untyped-def]
        def fn(node):  # type: ignore[no-untyped-def]
            trace.append((node.name(), label))
            return status

        return fn

    def decorator_stub(child_status, node):  # type: ignore[no-untyped-def]
        return child_status

    for _, node in walk(ready.root):
        if node.is_leaf:
            ident = node.id if node.id is not None else ids[(node.type, node.name)]
            if ident in BUILTIN_LEAVES or ident in registered:
                continue
            registered.add(ident)
            if node.type == CONDITION:
                factory.register_simple_condition(ident, leaf_stub(cond, status_name))
            else:
                factory.register_simple_action(ident, leaf_stub(bt.NodeStatus.SUCCESS, "SUCCESS"))
        elif _is_custom(node) and node.kind is Category.DECORATOR and node.type not in registered:
            registered.add(node.type)
            factory.register_simple_decorator(node.type, decorator_stub)
    try:
        engine_tree = factory.create_tree_from_text(xml)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ExportError(f"BehaviorTree.CPP refused the tree {tree.task!r}: {first}") from None
    ticks = 0
    status = "IDLE"
    try:
        while ticks < max_ticks:
            result = engine_tree.tick_once()
            ticks += 1
            status = result.name
            if status != "RUNNING" or len(trace) >= max_trace:
                break
            engine_tree.sleep(0)
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ExportError(f"BehaviorTree.CPP failed while ticking {tree.task!r}: {first}") from None
    finally:
        if status == "RUNNING":
            engine_tree.halt_tree()
    return TickResult("btcpp", status, trace, ticks, status != "RUNNING")
