"""Hypothesis strategies for trees, shared by the format tests."""

from __future__ import annotations

import functools

from hypothesis import strategies as st

from localbt.tree import ACTION, CONDITION, Category, Node, SourceRef, TaskTree, validate

#: Text XML can carry (no control characters other than tab/newline), incl. markup characters.
XML_TEXT = st.text(
    alphabet=st.characters(
        blacklist_categories=("Cs", "Cc"), blacklist_characters="\ufffe\uffff"
    ) | st.sampled_from("\t\n&<>\"'"),
    min_size=1,
    max_size=30,
).filter(lambda t: t.strip() != "")

IDENT = st.from_regex(r"\A[A-Za-z][A-Za-z0-9_]{0,11}\Z", fullmatch=True).filter(
    lambda t: t not in ("name", "ID")
)

PORTS = st.lists(st.tuples(IDENT, XML_TEXT | st.sampled_from(["{goal}", "{path}", "1.0"])),
                 max_size=3, unique_by=lambda kv: kv[0]).map(tuple)

#: Custom node types with a fixed category each (a type cannot be both in one file).
CUSTOM_CONTROLS = ["PipelineSequence", "RecoveryNode", "RoundRobin", "MyControl"]
CUSTOM_DECORATORS = ["RateController", "DistanceController", "MyDecorator"]
BUILTIN_COMPOSITES = ["Sequence", "Fallback", "ReactiveSequence", "ReactiveFallback",
                      "SequenceWithMemory"]
BUILTIN_DECORATORS = ["Inverter", "ForceSuccess", "ForceFailure"]


_KIND = st.sampled_from([ACTION, CONDITION])
# One explicit ID is never both an Action and a Condition (export refuses that).
_LEAF_ID = {
    kind: st.none() | IDENT.map(lambda s, prefix=prefix: prefix + s)
    for kind, prefix in ((ACTION, "Act"), (CONDITION, "Cond"))
}


@st.composite
def leaf(draw: st.DrawFn, *, with_ids: bool = True) -> Node:
    kind = draw(_KIND)
    name = draw(XML_TEXT)
    node_id = draw(_LEAF_ID[kind]) if with_ids else None
    ports = draw(PORTS) if with_ids else ()
    return Node(kind, name, (), node_id, ports)


@functools.lru_cache(maxsize=2)
def nodes(*, imported: bool = True) -> st.SearchStrategy[Node]:
    """Random valid trees; ``imported=False`` keeps to generated-tree node types. Built once
    per argument: a strategy built anew for every draw costs more than the draw itself."""
    leaves = leaf(with_ids=imported)

    def extend(children: st.SearchStrategy[Node]) -> st.SearchStrategy[Node]:
        kids = st.lists(children, min_size=1, max_size=4).map(tuple)
        if not imported:
            return st.builds(lambda t, n, k: Node(t, n, k),
                             st.sampled_from(["Sequence", "Fallback"]), XML_TEXT, kids)
        control = st.builds(
            lambda t, n, k, p: Node(t, n, k, None, p),
            st.sampled_from(BUILTIN_COMPOSITES), XML_TEXT | st.just("Sequence"), kids, st.just(()),
        )
        custom = st.builds(
            lambda t, n, k, p: Node(t, n, k, None, p, Category.CONTROL),
            st.sampled_from(CUSTOM_CONTROLS), XML_TEXT, kids, PORTS,
        )
        decorator = st.builds(
            lambda t, c: Node(t, t, (c,)), st.sampled_from(BUILTIN_DECORATORS), children
        )
        custom_decorator = st.builds(
            lambda t, c, p: Node(t, t, (c,), None, p, Category.DECORATOR),
            st.sampled_from(CUSTOM_DECORATORS), children, PORTS,
        )
        return control | custom | decorator | custom_decorator

    return st.recursive(leaves, extend, max_leaves=14).filter(_valid)


def _valid(node: Node) -> bool:
    validate(node)
    return True


#: The document fields of a tree (built once, as ``nodes``: not anew in every draw).
_SOURCE = st.none() | st.builds(SourceRef, IDENT, XML_TEXT,
                                st.none() | st.floats(-1, 1, allow_nan=False))
_EXTRA = st.dictionaries(IDENT.map(lambda s: "x_" + s),
                         st.integers() | XML_TEXT | st.lists(st.integers(), max_size=3),
                         max_size=2)
_DOC_ID = st.none() | IDENT
_DOMAIN = st.none() | st.sampled_from(["assembly", "kitchen"])
_DESCRIPTION = st.none() | XML_TEXT


@st.composite
def task_trees(draw: st.DrawFn, *, imported: bool = True) -> TaskTree:
    root = draw(nodes(imported=imported))
    source = draw(_SOURCE)
    extra = draw(_EXTRA)
    return TaskTree(
        task=draw(XML_TEXT),
        root=root,
        source=source,
        id=draw(_DOC_ID),
        domain=draw(_DOMAIN),
        description=draw(_DESCRIPTION),
        extra=extra,
    )
