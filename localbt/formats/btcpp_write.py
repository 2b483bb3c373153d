"""BehaviorTree.CPP v4 XML out of a :class:`~localbt.tree.TaskTree`.

:func:`to_xml` writes one ``<BehaviorTree>`` and a ``<TreeNodesModel>`` declaring every Action,
Condition and custom control/decorator, so Groot2 opens the file. Two modes:

* faithful (default): every node as it is, ports and custom node types included; a robot that
  registers those node types loads it.
* portable (``portable=True``): loads into a stock BehaviorTree.CPP with only stub leaves and stub
  decorators registered. Custom controls (Nav2's PipelineSequence, RecoveryNode, RoundRobin, ...)
  become the nearest built-in control with the original type in ``_localbt_type``; ports of stub
  nodes are written as ``_p.<port>`` (BehaviorTree.CPP ignores attributes starting with ``_`` but
  would refuse ports its stubs do not declare). The reader (``btcpp_read``) undoes both, so either
  file reads back to the same tree.

Leaves bound to a palette skill (``Node.skill``) are written as the skill's node with their
arguments as ports (``<Pick object="CPU fan" name="Pick up the CPU fan"/>``) and the skill is
declared with the palette's ports, directions and descriptions; ``palette`` defaults to the
default palette. Steps no skill covers keep an ID derived from their text.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field

from localbt.construction.palette import DIRECTIONS, Palette, Skill, default_palette
from localbt.errors import ExportError
from localbt.formats.btcpp_nodes import (
    BUILTIN_COMPOSITES,
    BUILTIN_LEAVES,
    PORTABLE_PORT_PREFIX,
    PORTABLE_TYPE_ATTR,
    STRUCTURAL_TAGS,
    SUBTREE_KEY,
    UNREGISTERED_CONTROLS,
    V3_RENAMES,
    assign_ids,
    derive_id,
    is_custom,
    main_tree_id,
)
from localbt.tree import (
    ACTION,
    BUILTIN_CONTROLS,
    CONDITION,
    Category,
    Node,
    TaskTree,
    child_segment,
    portable_control,
    validate,
    walk,
)

_XML_NAME = re.compile(r"\A[A-Za-z_][A-Za-z0-9_.\-]*\Z")
_BAD_CHARS = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")
_SWITCH = re.compile(r"^Switch(\d)$")
#: What BehaviorTree.CPP 4 (``findForbiddenChar``) and Groot2 refuse in node IDs and port names:
#: whitespace, XML specials, path separators, wildcards, the period and control characters.
_FORBIDDEN = re.compile(r"[\x00-\x20\x7f<>&\"'/\\:*?|.]")


def check_name(name: str, what: str, path: str) -> None:
    """Refuse a node ID or port name that BehaviorTree.CPP 4 would refuse when it loads the file."""
    bad = _FORBIDDEN.search(name)
    if bad:
        raise ExportError(f"{path}: {what} {name!r} holds {bad.group()!r}, which BehaviorTree.CPP "
                          "forbids in IDs and port names")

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


def _portable_tag(node: Node) -> str | None:
    """The built-in a composite becomes in portable mode, or None when it loads as it is.

    Custom controls and ``ManualSelector`` are not in a stock factory; a built-in control with a
    child count BehaviorTree.CPP refuses at run time (IfThenElse/WhileDoElse need 2-3 children,
    SwitchN needs N+1) could not be ticked. All become the nearest runnable control.
    """
    if node.kind is not Category.CONTROL:
        return None
    n = len(node.children)
    if node.type in UNREGISTERED_CONTROLS:
        return "Fallback"
    if node.type in ("IfThenElse", "WhileDoElse"):
        return None if 2 <= n <= 3 else "Sequence"
    m = _SWITCH.match(node.type)
    if m:
        return None if n == int(m.group(1)) + 1 else "Fallback"
    if node.type in BUILTIN_CONTROLS:
        return None
    return portable_control(node.type)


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
    skill: Skill | None = None


def _declaration(ident: str, model: _Model) -> list[str]:
    """The TreeNodesModel lines of one node: a palette skill with its own ports, else inputs."""
    head = f'    <{model.kind} ID="{_attr(ident, "TreeNodesModel")}"'
    if model.skill is not None:
        ports = [(DIRECTIONS[p.direction], p.name, p.description, p.default)
                 for p in model.skill.ports]
    else:
        ports = [("input_port", port, "", "") for port in sorted(model.ports)]
    if not ports:
        return [head + "/>"]
    lines = [head + ">"]
    for tag, name, desc, default in ports:
        open_tag = f'      <{tag} name="{_attr(name, "TreeNodesModel")}"'
        if default:
            open_tag += f' default="{_attr(default, "TreeNodesModel")}"'
        lines.append(f"{open_tag}>{_attr(desc, 'TreeNodesModel')}</{tag}>" if desc else open_tag + "/>")
    lines.append(f"    </{model.kind}>")
    return lines


#: How :func:`to_xml` writes subtrees: all inlined; the imported tree's own SubTrees kept; each
#: phase (a composite child of the root) as its own ``<BehaviorTree>``.
SUBTREE_MODES: tuple[str, ...] = ("inline", "keep", "phases")


def to_xml(tree: TaskTree, *, portable: bool = False, subtrees: str = "inline",
           palette: Palette | None = None) -> str:
    """BehaviorTree.CPP v4 XML of ``tree`` (see the module doc for ``portable`` and ``palette``).

    ``subtrees="keep"``: a node imported from a ``<SubTree>`` (``SUBTREE_KEY``) is written as its
    own ``<BehaviorTree>`` and called with ``<SubTree ID=... _autoremap="true"/>``: its ports hold
    the parent's keys already, so the shared blackboard reads as the inlined tree does. Calls
    with the same content share one block; a call whose ports differ gets ``ID_2``, ...
    ``subtrees="phases"``: every phase is such a block, named after the phase ("Phase1"), so a
    robot programmer can test, reuse or replace one phase on its own.
    """
    if subtrees not in SUBTREE_MODES:
        raise ExportError(f"subtrees {subtrees!r} is not one of {', '.join(SUBTREE_MODES)}")
    validate(tree.root)
    skills = palette or default_palette()
    ids = assign_ids(tree.root)
    models: dict[str, _Model] = {}
    lines: list[str] = []
    blocks: dict[str, tuple[Node, list[str]]] = {}
    used = set(ids.values()) | {n.id for _, n in walk(tree.root) if n.id is not None}
    used |= {n.type for _, n in walk(tree.root) if not n.is_leaf}
    main = main_tree_id(tree, used)
    used.add(main)
    phase_calls: dict[int, str] = {}
    if subtrees == "phases":
        phase_calls = {id(c): derive_id(c.name) for c in tree.root.children if not c.is_leaf}

    def block_for(node: Node, name: str, path: str) -> str:
        """The ``<BehaviorTree>`` ID of a kept subtree, written on first use."""
        for ident, (seen, _) in blocks.items():
            if seen == node:
                return ident
        check_name(name, "SubTree ID", path)
        ident, n = name, 2
        while ident in blocks or ident in used:
            ident, n = f"{name}_{n}", n + 1
        body: list[str] = []
        blocks[ident] = (node, body)
        emit(node, path, 2, body, block_root=True)
        return ident

    def declare(ident: str, kind: str, ports: Iterable[str], path: str) -> None:
        model = models.setdefault(ident, _Model(kind))
        if model.kind != kind:
            raise ExportError(f"{path}: ID {ident!r} is used both as {model.kind} and as {kind}")
        model.ports.update(ports)

    def emit(node: Node, path: str, depth: int, out: list[str], block_root: bool = False) -> None:
        pad = "  " * depth
        called: object = None
        if not block_root:
            if subtrees == "keep":
                called = node.extra.get(SUBTREE_KEY)
            elif subtrees == "phases":
                called = phase_calls.get(id(node))
        if isinstance(called, str):
            ident = block_for(node, called, path)
            out.append(f'{pad}<SubTree ID="{_attr(ident, path)}" _autoremap="true"/>')
            return
        attrs: list[tuple[str, str]] = []
        hide_ports = False
        if node.is_leaf:
            ident = node.id if node.id is not None else ids[(node.type, node.name)]
            check_name(ident, "node ID", path)
            builtin = ident in BUILTIN_LEAVES
            if not builtin:
                declare(ident, node.type, (k for k, _ in node.ports), path)
                skill = skills.skill(node.skill) if node.skill else None
                if skill is not None and skill.kind == node.type:
                    models[ident].skill = skill
            hide_ports = portable and not builtin
            plain = (
                bool(_XML_NAME.match(ident))
                and ident not in STRUCTURAL_TAGS
                and ident not in BUILTIN_COMPOSITES
                and ident not in V3_RENAMES
                and BUILTIN_LEAVES.get(ident, node.type) == node.type
            )
            if plain:
                tag = ident
            else:
                tag = node.type
                attrs.append(("ID", ident))
            default_name = ident
        else:
            custom = is_custom(node)
            kind = "Control" if node.kind is Category.CONTROL else "Decorator"
            if custom:
                check_name(node.type, "node type", path)
                declare(node.type, kind, (k for k, _ in node.ports), path)
            tag = node.type
            if portable:
                mapped = _portable_tag(node)
                if mapped is not None:
                    tag, custom = mapped, True
            if not _XML_NAME.match(tag) or tag in STRUCTURAL_TAGS:
                attrs.append(("ID", tag))
                tag = kind
            default_name = node.type
            hide_ports = portable and custom
        generic_id = any(k == "ID" for k, _ in attrs)
        for key, _ in node.ports:
            if not _XML_NAME.match(key) or key == "name" or (generic_id and key == "ID"):
                raise ExportError(f"{path}: port name {key!r} cannot be written as an attribute")
            check_name(key.removeprefix(PORTABLE_PORT_PREFIX), "port name", path)
            if key == PORTABLE_TYPE_ATTR or key.startswith(PORTABLE_PORT_PREFIX):
                raise ExportError(f"{path}: port name {key!r} is reserved by localbt")
        # The reader takes the task from the root's name, else from the tree ID: a root whose
        # name is its ID but not the tree ID (a leaf "A" in tree "ATree") says so explicitly.
        names_task = node is tree.root and node.name == tree.task and node.name != main
        if node.name != default_name or names_task:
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
            out.append(f"{pad}<{tag}{text}/>")
            return
        out.append(f"{pad}<{tag}{text}>")
        for i, child in enumerate(node.children, 1):
            emit(child, f"{path}/{child_segment(child, i)}", depth + 1, out)
        out.append(f"{pad}</{tag}>")

    lines.append('<?xml version="1.0" encoding="UTF-8"?>')
    lines.append(f'<root BTCPP_format="4" main_tree_to_execute="{_attr(main, "root")}">')
    lines.append(f'  <BehaviorTree ID="{_attr(main, "root")}">')
    emit(tree.root, "root", 2, lines, block_root=True)
    lines.append("  </BehaviorTree>")
    for ident, (_, body) in blocks.items():
        lines.append(f'  <BehaviorTree ID="{_attr(ident, "root")}">')
        lines.extend(body)
        lines.append("  </BehaviorTree>")
    order = {ACTION: 0, CONDITION: 1, "Control": 2, "Decorator": 3}
    if models:
        lines.append("  <TreeNodesModel>")
        for ident, model in sorted(models.items(), key=lambda kv: (order[kv[1].kind], kv[0])):
            lines.extend(_declaration(ident, model))
        lines.append("  </TreeNodesModel>")
    else:
        lines.append("  <TreeNodesModel/>")
    lines.append("</root>")
    return "\n".join(lines) + "\n"
