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
from localbt.tree import CONDITION, Category, Node, TaskTree, validate

IMAGE_FORMATS = ("svg", "png")
_UNICODE = ("├── ", "└── ", "│   ", "    ")
_ASCII = ("|-- ", "`-- ", "|   ", "    ")
DOT_ENV = "LOCALBT_DOT"

_SYMBOL = {
    "Sequence": "->", "SequenceWithMemory": "->*", "ReactiveSequence": "->r",
    "Fallback": "?", "ReactiveFallback": "?r", "Parallel": "=>", "ParallelAll": "=>",
}

_STYLE = {  # shape, fill colour: the py_trees palette, so pictures look familiar
    "sequence": ("box", "#ffa500"),
    "fallback": ("octagon", "#00ffff"),
    "parallel": ("parallelogram", "#ffd700"),
    "control": ("box", "#d3d3d3"),
    "decorator": ("ellipse", "#ddddff"),
    "action": ("ellipse", "#e0e0e0"),
    "condition": ("ellipse", "#c0f0c0"),
}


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


def _style(node: Node) -> tuple[str, str]:
    if node.is_leaf:
        return _STYLE["condition" if node.type == CONDITION else "action"]
    if node.kind is Category.DECORATOR:
        return _STYLE["decorator"]
    low = node.type.lower()
    for key in ("sequence", "fallback", "parallel"):
        if key in low:
            return _STYLE[key]
    return _STYLE["control"]


def _dot_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _dot_label(node: Node) -> str:
    head = node.type if node.is_leaf else _SYMBOL.get(node.type, node.type)
    body = node.name if node.name != node.type else ""
    wrapped = textwrap.wrap(body, 28) if body else []
    return "\n".join([head, *wrapped])


def to_dot(tree: TaskTree | Node) -> str:
    """Graphviz dot text of the tree; children drawn left to right in execution order."""
    root = tree.root if isinstance(tree, TaskTree) else tree
    validate(root)
    title = tree.task if isinstance(tree, TaskTree) else root.name
    out = [
        f"digraph {_dot_string(title)} {{",
        '  graph [rankdir=TB, ordering=out, fontname="Helvetica"];',
        '  node [fontname="Helvetica", fontsize=11, style=filled];',
        "  edge [arrowhead=none];",
    ]
    counter = 0

    def visit(node: Node) -> str:
        nonlocal counter
        ident = f"n{counter}"
        counter += 1
        shape, fill = _style(node)
        label = _dot_string(_dot_label(node)).replace("\n", "\\n")
        out.append(f'  {ident} [label={label}, shape={shape}, fillcolor="{fill}"];')
        for child in node.children:
            child_id = visit(child)
            out.append(f"  {ident} -> {child_id};")
        return ident

    visit(root)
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
