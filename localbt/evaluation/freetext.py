"""Reading a free-text (PS-none) answer leniently as a tree, so the paper's baseline is measured.

The PS-none prompt is decoded without a grammar, so the answer is whatever the model writes:
numbered or bulleted lists, phase headers, sometimes XML. ``parse_free_text`` keeps what reads as
steps and leaves the rest.
"""

from __future__ import annotations

import re

from localbt.tree import Node, action, sequence

_HEADER = re.compile(
    r"^(?:#+\s*|\*\*)?(?:phase|stage|part|section|step group)\s*(\d+|[ivx]+)\b[\s.:)\-*]*(.*)$",
    re.I,
)
_MD_HEADER = re.compile(r"^#{1,6}\s+(.+)$")
_ITEM = re.compile(
    r"^(?:(?:step\s*)?\d+(?:\.\d+)*[.):]|[-*\u2022+]|\(\w\)|[a-z][.)])\s+(.+)$", re.I
)
_XML_NAME = re.compile(r"<\s*(?:Action|Condition)\b[^>]*\bname\s*=\s*\"([^\"]+)\"", re.I)
_MAX_STEP_CHARS = 120


def _clean_step(text: str) -> str:
    text = re.sub(r"[*_`]+", "", text).strip()
    text = re.sub(r"\s+", " ", text)
    text = text.strip(" :;.,-")
    return text[:_MAX_STEP_CHARS].rstrip()


def parse_free_text(text: str, task: str) -> Node | None:
    """Read a free-text answer into a tree, leniently; ``None`` when it has no steps at all.

    Numbered ("1.", "1)", "Step 1:") and bulleted ("-", "*", "•") lines are steps. A header line
    ("Phase 1: Preparation", "## Gather parts") or a list item followed by more-indented items
    opens a phase; with phases the tree has 3 layers, without them the steps hang straight
    under the root (a 2-layer tree, N_min = 0). XML-looking answers give their leaf names.
    """
    lines = [ln.rstrip() for ln in text.replace("\r\n", "\n").split("\n")]
    xml_names = [_clean_step(n) for n in _XML_NAME.findall(text)]
    if xml_names and not any(_ITEM.match(ln.strip()) for ln in lines):
        steps = [s for s in xml_names if s]
        return sequence(task, [action(s) for s in steps]) if steps else None

    items: list[tuple[int, str, bool]] = []  # (indent, text, is_header)
    for ln in lines:
        stripped = ln.strip()
        if not stripped:
            continue
        indent = len(ln) - len(ln.lstrip())
        m = _HEADER.match(stripped)
        if m:
            items.append((indent, _clean_step(m.group(2)) or f"Phase {m.group(1)}", True))
            continue
        m = _MD_HEADER.match(stripped)
        if m:
            items.append((indent, _clean_step(m.group(1)), True))
            continue
        m = _ITEM.match(stripped)
        if m:
            items.append((indent, _clean_step(m.group(1)), False))
    # A list item followed by a more-indented item is a phase header too.
    marked: list[tuple[str, bool]] = []
    for i, (indent, body, header) in enumerate(items):
        nxt = items[i + 1] if i + 1 < len(items) else None
        nested = nxt is not None and not header and not nxt[2] and nxt[0] > indent
        marked.append((body, header or nested))
    if not any(body for body, header in marked if not header):
        # No list at all: one step per non-empty sentence-like line (still a 2-layer tree).
        plain = [_clean_step(ln) for ln in lines if ln.strip()]
        plain = [p for p in plain if p and not p.lower().startswith("generate a")]
        return sequence(task, [action(p) for p in plain]) if plain else None
    if not any(header for _, header in marked):
        return sequence(task, [action(body) for body, _ in marked if body])
    return _phased(task, marked)


def _phased(task: str, marked: list[tuple[str, bool]]) -> Node | None:
    """The 3-layer tree of (text, is_header) items; steps before the first header stay loose."""
    phases: list[Node] = []
    current: list[Node] = []
    title: str | None = None
    loose: list[Node] = []

    def close() -> None:
        if title is not None and current:
            phases.append(sequence(title, current))

    for body, header in marked:
        if header:
            close()
            title, current = body or f"Phase {len(phases) + 1}", []
        elif body:
            (current if title is not None else loose).append(action(body))
    close()
    children: list[Node] = [*loose, *phases]
    return sequence(task, children) if children else None
