"""BehaviorTree.CPP XML in: v3 and v4 files as a :class:`~localbt.tree.TaskTree`.

:func:`from_xml` reads ``main_tree_to_execute``, several trees with ``<SubTree>`` inlined (port
remapping applied, cycles refused), the v3 generic forms ``<Action ID=...>``/``<Condition
ID=...>``/``<Control ID=...>``/``<Decorator ID=...>``, v3 renamed nodes, TreeNodesModel, ports,
comments and localbt's own portable files (``btcpp_write``). Real-world breakage that has one
sensible reading is repaired and noted in ``extra["import_notes"]``. The XML is untrusted (see
``localbt.xmlsafe``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace

from localbt.errors import ValidationError, XMLImportError
from localbt.formats.btcpp_nodes import (
    BUILTIN_COMPOSITES,
    BUILTIN_LEAVES,
    PORTABLE_PORT_PREFIX,
    PORTABLE_TYPE_ATTR,
    STRUCTURAL_TAGS,
    SUBTREE_KEY,
    V3_DECORATORS,
    V3_RENAMES,
    is_condition_name,
)
from localbt.tree import (
    ACTION,
    BUILTIN_DECORATORS,
    CONDITION,
    MAX_DEPTH,
    Category,
    Node,
    TaskTree,
    validate,
)
from localbt.tree import MAX_NODES as TREE_MAX_NODES
from localbt.xmlsafe import Element, parse

#: Attributes of a ``<SubTree>`` element that are not port remappings.
_SUBTREE_OWN = frozenset({"ID", "name", "__shared_blackboard", "_autoremap", "__autoremap"})

_CONTROL_NAME = re.compile(
    r"(?i)sequence|fallback|selector|parallel|pipeline|recovery|roundrobin|switch"
)

#: Nodes of the main tree after inlining subtrees (a file that fans out is refused, not expanded);
#: levels are capped at ``MAX_DEPTH``, the same caps as the JSON reader's.
MAX_NODES = TREE_MAX_NODES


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
    depth: int = 0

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
    elif tag in STRUCTURAL_TAGS:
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
    if not (generic and tag in ("Action", "Condition")):  # a leaf's own ID is never renamed
        type_ = V3_RENAMES.get(type_, type_)

    _deeper(ctx, el)
    children = [
        _build(child, ctx, stack, remap) for child in el.children
    ]
    ctx.depth -= 1
    model = ctx.models.get(type_)
    if generic and tag in ("Action", "Condition"):
        leaf_kind: str | None = tag
    elif type_ in BUILTIN_COMPOSITES or declared_type:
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

    if type_ in BUILTIN_COMPOSITES:
        if not children:
            ctx.note(el, f"{type_} has no child: AlwaysSuccess added")
            children = [Node(ACTION, "AlwaysSuccess", (), "AlwaysSuccess")]
        elif type_ in BUILTIN_DECORATORS and len(children) > 1:
            ctx.note(el, f"decorator {type_} has {len(children)} children: wrapped in a Sequence")
            children = [Node("Sequence", "Sequence", tuple(children))]
    if ctx.version == 3 and type_ == "Parallel":
        ports = _v3_parallel(ports, len(children))
    category: Category | None = None
    if type_ not in BUILTIN_COMPOSITES:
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
    _deeper(ctx, el)
    node = _tree_root(target, ctx, (*stack, ident), child_remap)
    ctx.depth -= 1
    # Remember where the subtree was, so that export can keep it (``--subtrees keep``).
    return replace(node, extra={**node.extra, SUBTREE_KEY: ident})


def _deeper(ctx: _Ctx, el: Element) -> None:
    """One level down (a child or an inlined subtree); refuse past the readers' depth cap."""
    ctx.depth += 1
    if ctx.depth > MAX_DEPTH:
        raise XMLImportError(
            f"{el.where(ctx.source)}: tree nested deeper than {MAX_DEPTH} levels after inlining subtrees"
        )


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


def _main_tree(
    root: Element, trees: dict[str, Element], order: list[str], notes: list[str],
    wanted: str | None, source: str,
) -> str:
    """The tree to import: ``wanted``, else ``main_tree_to_execute``, else the one tree no
    other tree calls (BehaviorTree.CPP's tutorials ship files with two trees and no main)."""
    if wanted is not None:
        if wanted not in trees:
            raise XMLImportError(f"{source}: no BehaviorTree {wanted!r} (trees: {', '.join(order)})")
        return wanted
    called = {el.get("ID") for t in trees.values() for el in _iter(t)
              if el.tag in ("SubTree", "SubTreePlus")}
    roots = [t for t in order if t not in called]
    main = root.get("main_tree_to_execute")
    if main is None:
        if len(trees) == 1:
            return order[0]
        if len(roots) != 1:
            raise XMLImportError(
                f"{source}: {len(trees)} trees, no main_tree_to_execute and "
                f"{len(roots) or 'no'} uncalled trees: choose one with --tree "
                f"({', '.join(roots or order)})"
            )
        return roots[0]
    if main not in trees:
        # Seen in real files after a tree was renamed: run the tree no other tree calls.
        fallback = roots[0] if roots else order[0]
        notes.append(f"main_tree_to_execute={main!r} names no BehaviorTree: ran {fallback!r}")
        return fallback
    return main


def from_xml(text: str, *, source: str = "<xml>", tree: str | None = None) -> TaskTree:
    """The main tree of a BehaviorTree.CPP v3 or v4 XML document as a :class:`TaskTree`
    (``tree``: the BehaviorTree of that ID instead)."""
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
    main = _main_tree(root, trees, order, notes, tree, source)
    shapes: dict[str, set[int]] = {}
    for tree_el in trees.values():
        _collect_shapes(tree_el, shapes)
    ctx = _Ctx(source, version, trees, models, includes, shapes, notes)
    try:
        node = _tree_root(trees[main], ctx, (main,), {})
    except RecursionError:  # the depth cap comes first; this is the last line of defence
        raise XMLImportError(f"{source}: tree nested too deeply") from None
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
