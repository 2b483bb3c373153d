"""``localbt.tree/1`` and ``/2``: the JSON form of a :class:`~localbt.tree.TaskTree` (docs/formats.md).

``/2`` adds, on leaves bound to a palette skill, ``skill`` (the node ID) and ``args`` (its
ports); a tree is written as ``/2`` when it has such a leaf, as ``/1`` otherwise, and both read.

Lossless: every field of the tree model and every key localbt does not know (document or node
level) survive ``loads(dumps(t)) == t``. Output is stable: fixed key order (known keys first in
the documented order, unknown keys after them sorted), ``indent=2``, UTF-8, one trailing newline.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from localbt.errors import FormatError, ParseError
from localbt.files import TextFileKind, atomic_write_text, read_text_file
from localbt.formats.btcpp_read import from_xml
from localbt.formats.btcpp_write import to_xml
from localbt.tree import (
    MAX_DEPTH,
    MAX_NODES,
    Category,
    Node,
    SourceRef,
    TaskTree,
    child_segment,
    validate,
    walk,
)

FORMAT = "localbt.tree/1"
FORMAT_V2 = "localbt.tree/2"
FORMATS = (FORMAT, FORMAT_V2)

_DOC_KEYS = ("format", "id", "task", "domain", "description", "source", "root")
_NODE_KEYS = ("type", "name", "id", "skill", "category", "ports", "args", "children")
_SOURCE_KEYS = ("id", "task", "score")

#: Refuse documents larger than this: a tree file is kilobytes; a huge file is a mistake.
MAX_BYTES = 32 * 1024 * 1024

#: A tree file (JSON or XML) as :func:`read_tree` reads it.
TREE_FILE = TextFileKind(
    max_bytes=MAX_BYTES,
    directory="{path}: is a directory, not a tree file",
    too_large="{path}: {size} bytes is too large for a tree file",
)


# --- writing ----------------------------------------------------------------------------------


def _node_obj(node: Node, path: str) -> dict[str, Any]:
    obj: dict[str, Any] = {"type": node.type, "name": node.name}
    if node.id is not None and node.id != node.skill:
        obj["id"] = node.id
    if node.skill is not None:
        obj["skill"] = node.skill
    if node.category is not None:
        obj["category"] = Category(node.category).value
    if node.ports:
        ports: dict[str, str] = {}
        for key, value in node.ports:
            if key in ports:
                raise FormatError(f"{path}: port {key!r} appears twice")
            ports[key] = value
        obj["args" if node.skill is not None else "ports"] = ports
    if node.children:
        obj["children"] = [
            _node_obj(c, f"{path}/{child_segment(c, i)}") for i, c in enumerate(node.children, 1)
        ]
    for key in sorted(node.extra):
        if key in _NODE_KEYS:
            raise FormatError(f"{path}: extra key {key!r} clashes with a localbt.tree/1 key")
        obj[key] = node.extra[key]
    return obj


def to_obj(tree: TaskTree) -> dict[str, Any]:
    """The JSON object of ``tree`` (key order as written by :func:`dumps`)."""
    bound = any(n.skill is not None for _, n in walk(tree.root))
    doc: dict[str, Any] = {"format": FORMAT_V2 if bound else FORMAT}
    if tree.id is not None:
        doc["id"] = tree.id
    doc["task"] = tree.task
    if tree.domain is not None:
        doc["domain"] = tree.domain
    if tree.description is not None:
        doc["description"] = tree.description
    if tree.source is None:
        doc["source"] = None
    else:
        src: dict[str, Any] = {"id": tree.source.id, "task": tree.source.task}
        if tree.source.score is not None:
            src["score"] = tree.source.score
        doc["source"] = src
    for key in sorted(tree.extra):
        if key in _DOC_KEYS:
            raise FormatError(f"extra key {key!r} clashes with a localbt.tree/1 key")
        doc[key] = tree.extra[key]
    doc["root"] = _node_obj(tree.root, "root")
    return doc


def dumps(tree: TaskTree) -> str:
    """``tree`` as ``localbt.tree/1`` JSON text: same tree, same bytes."""
    return json.dumps(to_obj(tree), indent=2, ensure_ascii=False, allow_nan=False) + "\n"


# --- reading ----------------------------------------------------------------------------------


def _str(obj: Mapping[str, Any], key: str, where: str, *, optional: bool = False) -> str | None:
    value = obj.get(key)
    if value is None:
        if optional:
            return None
        raise FormatError(f"{where}: missing {key!r}")
    if not isinstance(value, str):
        raise FormatError(f"{where}: {key!r} must be a string, not {type(value).__name__}")
    return value


def _segment(obj: Any, index: int) -> str:
    """The path segment of a raw child object, as :func:`~localbt.tree.walk` would name it."""
    if isinstance(obj, dict) and obj.get("type") in ("Action", "Condition"):
        return child_segment(Node(obj["type"], "?"), index)
    name = obj.get("name") if isinstance(obj, dict) else None
    return name if isinstance(name, str) and name else f"#{index}"


def _node(obj: Any, path: str, where: str, depth: int, count: list[int]) -> Node:
    here = f"{where}: {path}"
    if not isinstance(obj, dict):
        raise FormatError(f"{here}: a node must be an object, not {type(obj).__name__}")
    if depth >= MAX_DEPTH:
        raise FormatError(f"{where}: tree is nested deeper than {MAX_DEPTH} levels")
    count[0] += 1
    if count[0] > MAX_NODES:
        raise FormatError(f"{where}: more than {MAX_NODES} nodes")
    type_ = _str(obj, "type", here)
    name = _str(obj, "name", here)
    assert type_ is not None and name is not None
    skill = _str(obj, "skill", here, optional=True)
    node_id = _str(obj, "id", here, optional=True) or skill
    category: Category | None = None
    if obj.get("category") is not None:
        raw = obj["category"]
        try:
            category = Category(raw)
        except ValueError:
            allowed = ", ".join(c.value for c in Category)
            raise FormatError(f"{here}: category {raw!r} is not one of {allowed}") from None
    ports: list[tuple[str, str]] = []
    port_key = "args" if skill is not None else "ports"
    raw_ports = obj.get(port_key)
    if raw_ports is not None:
        if not isinstance(raw_ports, dict):
            raise FormatError(f"{here}: {port_key!r} must be an object of strings")
        for key, value in raw_ports.items():
            if not isinstance(value, str):
                raise FormatError(
                    f"{here}: port {key!r} must be a string, not {type(value).__name__}"
                )
            ports.append((key, value))
    raw_children = obj.get("children")
    children: list[Node] = []
    if raw_children is not None:
        if not isinstance(raw_children, list):
            raise FormatError(f"{here}: 'children' must be a list")
        for i, child in enumerate(raw_children, 1):
            children.append(_node(child, f"{path}/{_segment(child, i)}", where, depth + 1, count))
    extra = {k: v for k, v in obj.items() if k not in _NODE_KEYS}
    return Node(type_, name, tuple(children), node_id, tuple(ports), category, extra, skill)


def from_obj(doc: Any, *, source: str = "<string>") -> TaskTree:
    """A :class:`TaskTree` from a parsed JSON object; ``FormatError`` names source and node path."""
    if not isinstance(doc, dict):
        raise FormatError(f"{source}: a localbt.tree/1 document is a JSON object")
    fmt = doc.get("format")
    if fmt not in FORMATS:
        raise FormatError(f"{source}: format is {fmt!r}, expected {FORMAT!r} or {FORMAT_V2!r}")
    task = _str(doc, "task", source)
    assert task is not None
    if "root" not in doc:
        raise FormatError(f"{source}: missing 'root'")
    raw_source = doc.get("source")
    ref: SourceRef | None = None
    if raw_source is not None:
        where = f"{source}: source"
        if not isinstance(raw_source, dict):
            raise FormatError(f"{where}: must be an object or null")
        unknown = sorted(set(raw_source) - set(_SOURCE_KEYS))
        if unknown:
            raise FormatError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}")
        score = raw_source.get("score")
        if score is not None and (isinstance(score, bool) or not isinstance(score, int | float)):
            raise FormatError(f"{where}: 'score' must be a number")
        src_id = _str(raw_source, "id", where)
        src_task = _str(raw_source, "task", where)
        assert src_id is not None and src_task is not None
        ref = SourceRef(src_id, src_task, None if score is None else float(score))
    root = _node(doc["root"], "root", source, 0, [0])
    extra = {k: v for k, v in doc.items() if k not in _DOC_KEYS}
    tree = TaskTree(
        task=task,
        root=root,
        source=ref,
        id=_str(doc, "id", source, optional=True),
        domain=_str(doc, "domain", source, optional=True),
        description=_str(doc, "description", source, optional=True),
        extra=extra,
    )
    try:
        validate(tree.root)
    except Exception as exc:
        raise FormatError(f"{source}: {exc}") from None
    return tree


def loads(text: str, *, source: str = "<string>") -> TaskTree:
    """Parse ``localbt.tree/1`` JSON text; errors name ``source`` and the line:column or node."""
    if len(text) > MAX_BYTES:
        raise FormatError(f"{source}: {len(text)} characters is too large for a tree document")
    try:
        doc = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise ParseError(f"invalid JSON: {exc.msg}", source=source, line=exc.lineno,
                         column=exc.colno) from None
    except RecursionError:
        raise FormatError(f"{source}: JSON nested too deeply") from None
    except ValueError as exc:  # NaN/Infinity (refused below), a 5000-digit number
        raise FormatError(f"{source}: invalid JSON: {str(exc)[:120]}") from None
    try:
        json.dumps(doc, ensure_ascii=False).encode("utf-8")
    except RecursionError:
        raise FormatError(f"{source}: JSON nested too deeply") from None
    except UnicodeEncodeError:
        raise FormatError(f"{source}: invalid JSON: a \\u escape is a lone surrogate, not text") from None
    return from_obj(doc, source=source)


def _no_constant(name: str) -> Any:
    """JSON has no NaN or Infinity; Python's reader would take them and the writers then fail."""
    raise ValueError(f"{name} is not a JSON number")


def looks_like_xml(path: str | os.PathLike[str], text: str) -> bool:
    """XML by extension, or by content when the extension says neither."""
    suffix = Path(path).suffix.lower()
    if suffix == ".xml":
        return True
    if suffix == ".json":
        return False
    return text.lstrip().startswith("<")


def read_tree(path: str | os.PathLike[str], *, tree: str | None = None) -> TaskTree:
    """Read a ``tree.json`` or a BehaviorTree.CPP XML file (by extension, else by content);
    ``tree`` picks one BehaviorTree of an XML file with several."""
    return parse_tree(read_text_file(path, TREE_FILE), source=str(path), tree=tree)


def parse_tree(text: str, *, source: str, tree: str | None = None) -> TaskTree:
    """Tree JSON or BehaviorTree.CPP XML text (by ``source``'s extension, else by content)."""
    if looks_like_xml(source, text):
        return from_xml(text, source=source, tree=tree)
    if tree is not None:
        raise FormatError(f"{source}: --tree {tree!r} only applies to BehaviorTree.CPP XML")
    return loads(text, source=source)


def write_tree(path: str | os.PathLike[str], tree: TaskTree) -> Path:
    """Write ``tree`` atomically: as BehaviorTree.CPP v4 XML for ``.xml``, else as JSON."""
    if Path(path).suffix.lower() == ".xml":
        return atomic_write_text(path, to_xml(tree))
    return atomic_write_text(path, dumps(tree))
