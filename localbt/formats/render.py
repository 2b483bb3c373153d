"""Pictures of a tree: a text drawing for the terminal, Graphviz dot text, SVG and PNG.

The text drawing and the dot text are written here, not by py_trees, so that they need no heavy
import and are byte-for-byte deterministic (node IDs are pre-order numbers, never object ids).
SVG and PNG are drawn by Graphviz's ``dot`` program, run as a subprocess with the dot text on
stdin; where ``dot`` is missing the error says so and how to get it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import textwrap

from localbt.errors import ExportError
from localbt.tree import CONDITION, Category, Node, TaskTree, validate, walk

IMAGE_FORMATS = ("svg", "png")
_UNICODE = ("├── ", "└── ", "│   ", "    ")
_ASCII = ("|-- ", "`-- ", "|   ", "    ")
DOT_ENV = "LOCALBT_DOT"

_SYMBOL = {
    "Sequence": "->", "SequenceWithMemory": "->*", "ReactiveSequence": "->r",
    "Fallback": "?", "ReactiveFallback": "?r", "Parallel": "=>", "ParallelAll": "=>",
}

#: Shape and fill of each kind of node, in the usual behavior-tree notation: Actions are boxes,
#: Conditions ellipses, Sequence and Fallback boxes holding their symbol, decorators diamonds.
_STYLE = {
    "action": ("box", "#e0e0e0"),
    "condition": ("ellipse", "#c0f0c0"),
    "sequence": ("box", "#ffa500"),
    "fallback": ("box", "#00ffff"),
    "parallel": ("box", "#ffd700"),
    "control": ("box", "#d3d3d3"),
    "decorator": ("diamond", "#ddddff"),
}
#: What the legend calls each kind; it lists the kinds the tree has, in this order.
_LEGEND = {
    "action": "Action", "condition": "Condition", "sequence": "-> Sequence",
    "fallback": "? Fallback", "parallel": "=> Parallel", "control": "other control",
    "decorator": "decorator",
}
#: With more leaves than this the tree is drawn left to right: one leaf a row, not a column, so
#: a wide tree becomes a tall picture instead of a strip thousands of pixels wide.
WIDE_LEAVES = 12
#: Characters per line of a node's label.
LABEL_WIDTH = 28

def _label(node: Node) -> str:
    """One line describing ``node``: type, name where it says more, leaf ID and ports."""
    if node.is_leaf:
        text = f"{node.type}: {node.name}"
        if node.id is not None and node.id != node.name:
            text += f" [{node.id}]"
    else:
        text = node.type if node.name == node.type else f"{node.type}: {node.name}"
    if node.ports:
        text += " (" + ", ".join(f"{k}={v}" for k, v in node.ports) + ")"
    return text.replace("\n", " ")


def ascii_tree(tree: TaskTree | Node, *, unicode: bool = True) -> str:
    """An indented drawing of the tree, one node a line (``unicode=False``: ASCII only)."""
    root = tree.root if isinstance(tree, TaskTree) else tree
    tee, last, bar, gap = _UNICODE if unicode else _ASCII
    lines = [_label(root)]

    def draw(node: Node, prefix: str) -> None:
        for i, child in enumerate(node.children):
            end = i == len(node.children) - 1
            lines.append(prefix + (last if end else tee) + _label(child))
            draw(child, prefix + (gap if end else bar))

    draw(root, "")
    return "\n".join(lines) + "\n"


def _kind(node: Node) -> str:
    """The key of ``node`` in ``_STYLE``."""
    if node.is_leaf:
        return "condition" if node.type == CONDITION else "action"
    if node.kind is Category.DECORATOR:
        return "decorator"
    low = node.type.lower()
    for key in ("sequence", "fallback", "parallel"):
        if key in low:
            return key
    return "control"


def _dot_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _dot_label(node: Node) -> str:
    """The node's text: a leaf's name (its shape says Action or Condition), a control's symbol
    and name; then the skill ID and the ports, when the node has them."""
    if node.is_leaf:
        lines = textwrap.wrap(node.name, LABEL_WIDTH) or [node.name]
        if node.id is not None and node.id != node.name:
            lines.append(f"[{node.id}]")
    else:
        lines = [_SYMBOL.get(node.type, node.type)]
        if node.name != node.type:
            lines += textwrap.wrap(node.name, LABEL_WIDTH)
    lines += [textwrap.shorten(f"{k}={v}", LABEL_WIDTH + 12, placeholder="...")
              for k, v in node.ports]
    return "\n".join(lines)


def _legend(kinds: list[str], deepest: str, *, upward: bool) -> list[str]:
    """A boxed key to the shapes the picture uses, one rank past the ``deepest`` node (below
    the tree, or right of it when drawn left to right), held there by invisible edges.
    ``upward``: Graphviz stacks a left-to-right drawing's same-rank chain bottom up."""
    out = ["  subgraph cluster_legend {", '    label="legend"; fontsize=10; color="#999999";']
    names = [f"legend_{kind}" for kind in kinds]
    for kind, name in zip(kinds, names):
        shape, fill = _STYLE[kind]
        out.append(f'    {name} [label={_dot_string(_LEGEND[kind])}, shape={shape}, '
                   f'fillcolor="{fill}", fontsize=9];')
    out.append(f"    {{rank=same; {'; '.join(names)};}}")
    if len(names) > 1:
        out.append(f"    {' -> '.join(reversed(names) if upward else names)} [style=invis];")
    out.append("  }")
    out.append(f"  {deepest} -> {names[0]} [style=invis];")
    return out


def to_dot(tree: TaskTree | Node) -> str:
    """Graphviz dot text of the tree and a legend; children in execution order. Drawn top down,
    or left to right (root at the left, children top to bottom) with more than ``WIDE_LEAVES``
    leaves."""
    root = tree.root if isinstance(tree, TaskTree) else tree
    validate(root)
    title = tree.task if isinstance(tree, TaskTree) else root.name
    leaves = sum(1 for _, node in walk(root) if node.is_leaf)
    rankdir = "LR" if leaves > WIDE_LEAVES else "TB"
    out = [
        f"digraph {_dot_string(title)} {{",
        (f'  graph [rankdir={rankdir}, ordering=out, newrank=true, fontname="Helvetica", '
         f'nodesep=0.15, ranksep={0.6 if rankdir == "LR" else 0.3}, splines=line];'),
        '  node [fontname="Helvetica", fontsize=11, style=filled, margin="0.08,0.03"];',
        # Edges leave a parent's far side and reach a child's near side: tree-like, fewer curls.
        (f"  edge [arrowhead=none, tailport={'e' if rankdir == 'LR' else 's'}, "
         f"headport={'w' if rankdir == 'LR' else 'n'}];"),
    ]
    counter = 0
    kinds: set[str] = set()
    deepest = (-1, "n0")

    def visit(node: Node, level: int = 0) -> str:
        nonlocal counter, deepest
        ident = f"n{counter}"
        counter += 1
        if level >= deepest[0]:
            deepest = (level, ident)
        kind = _kind(node)
        kinds.add(kind)
        shape, fill = _STYLE[kind]
        out.append(f'  {ident} [label={_dot_string(_dot_label(node))}, shape={shape}, '
                   f'fillcolor="{fill}"];')
        for child in node.children:
            child_id = visit(child, level + 1)
            out.append(f"  {ident} -> {child_id};")
        return ident

    visit(root)
    out.extend(_legend([kind for kind in _STYLE if kind in kinds], deepest[1],
                       upward=rankdir == "LR"))
    out.append("}")
    return "\n".join(out) + "\n"


def dot_program() -> str:
    """The path of Graphviz's ``dot`` (``LOCALBT_DOT`` overrides), or a clear ``ExportError``."""
    override = os.environ.get(DOT_ENV)
    if override:
        if os.path.isfile(override) and os.access(override, os.X_OK):
            return override
        raise ExportError(f"{DOT_ENV}={override!r} is not an executable file")
    found = shutil.which("dot")
    if not found:
        raise ExportError(
            "Graphviz's 'dot' program is not installed, so svg/png pictures cannot be drawn; "
            "install Graphviz (Debian/Ubuntu: apt-get install graphviz) or export --to dot"
        )
    return found


def render_image(tree: TaskTree | Node, fmt: str) -> bytes:
    """SVG or PNG bytes of the tree, drawn by Graphviz ``dot``."""
    if fmt not in IMAGE_FORMATS:
        raise ExportError(f"picture format {fmt!r} is not one of {', '.join(IMAGE_FORMATS)}")
    program = dot_program()
    try:
        done = subprocess.run(
            [program, f"-T{fmt}"],
            input=to_dot(tree).encode("utf-8"),
            capture_output=True,
            timeout=120,
            check=False,
        )
    except subprocess.TimeoutExpired:
        raise ExportError(f"Graphviz dot took longer than 120 s to draw {fmt}") from None
    except OSError as exc:
        raise ExportError(f"cannot run Graphviz dot ({program}): {exc.strerror}") from None
    if done.returncode != 0:
        message = done.stderr.decode("utf-8", "replace").strip().splitlines()
        raise ExportError(f"Graphviz dot failed: {message[0] if message else done.returncode}")
    return done.stdout
