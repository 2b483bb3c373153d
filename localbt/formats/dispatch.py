"""Format names to writers: the one table that turns a tree into the text or bytes of a format.

``localbt export --to``, ``localbt generate --format`` and a batch's job files all name formats
and get them here, so a format means the same bytes wherever it is asked for.
"""

from __future__ import annotations

from collections.abc import Callable

from localbt.construction.palette import Palette
from localbt.errors import ExportError
from localbt.formats.btcpp_write import to_xml
from localbt.formats.phasestep import render_tree
from localbt.formats.pytrees import ascii as pytrees_ascii
from localbt.formats.render import IMAGE_FORMATS, ascii_tree, render_image, to_dot
from localbt.formats.treejson import dumps
from localbt.tree import TaskTree

_TEXT: dict[str, Callable[[TaskTree], str]] = {
    "json": dumps,
    "txt": lambda tree: render_tree(tree.root),
    "ascii": ascii_tree,
    "pytrees": pytrees_ascii,
    "dot": to_dot,
}

#: Every format :func:`render` writes: ``ascii`` is localbt's drawing (node types, IDs, ports),
#: ``pytrees`` is py_trees' own; ``svg`` and ``png`` are bytes drawn by Graphviz.
FORMATS: tuple[str, ...] = ("json", "xml", "txt", "ascii", "pytrees", "dot", *IMAGE_FORMATS)


def render(
    tree: TaskTree,
    fmt: str,
    *,
    portable: bool = False,
    subtrees: str = "inline",
    palette: Palette | None = None,
) -> str | bytes:
    """``tree`` in format ``fmt``: bytes for a picture, else text (see :func:`render_text`)."""
    if fmt in IMAGE_FORMATS:
        return render_image(tree, fmt)
    return render_text(tree, fmt, portable=portable, subtrees=subtrees, palette=palette)


def render_text(
    tree: TaskTree,
    fmt: str,
    *,
    portable: bool = False,
    subtrees: str = "inline",
    palette: Palette | None = None,
) -> str:
    """``tree`` in a text format. ``portable``, ``subtrees`` and ``palette`` (whose skills the
    TreeNodesModel declares) apply to ``xml``: see ``btcpp_write``."""
    if fmt == "xml":
        return to_xml(tree, portable=portable, subtrees=subtrees, palette=palette)
    writer = _TEXT.get(fmt)
    if writer is None:
        raise ExportError(f"format {fmt!r} is not one of {', '.join(FORMATS)}")
    return writer(tree)
