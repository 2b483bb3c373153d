"""Phase-Step text, the paper's textual form of a 3-layer behavior tree (section 3.1, Table 1).

::

    Phase 1.
    Step 1. Put car at a conveyor;
    Step 2. Lift the car.
    Phase 2.
    Step 1. Pick the wheel.

Steps inside a phase end with ``;``, the last step of a phase with ``.``. :func:`render` writes
exactly this form; :func:`parse` reads it back and forgives what a language model or a person
commonly gets wrong without changing meaning (blank lines, CRLF, stray spaces, ``.`` and ``;``
swapped or missing, a step wrapped over two lines, several steps on one line, no ``Phase 1.``
header). Numbering is checked, because a skipped number means the text was cut or garbled.
``render -> parse`` is the identity on every tree that :func:`render` accepts.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from localbt.errors import ParseError, ValidationError
from localbt.tree import ACTION, Node

#: Text that would read back as a header if it appeared inside a step.
_HEADER_INSIDE = re.compile(r"(?i)\b(?:phase|step)\s*\d+\s*[.:)]")

#: A header at the start of a segment: ``Phase 2.`` / ``Step 3.`` (``:`` and ``)`` forgiven).
_PHASE = re.compile(r"(?i)phase\s*(\d+)\s*(?:[.:]\s*|$)")
_STEP = re.compile(r"(?i)step\s*(\d+)\s*[.:)]\s*")

#: Where one line holds several items: a terminator, spaces, then a header.
_SPLIT = re.compile(r"(?<=[;.])[ \t]+(?=(?i:phase|step)\s*\d+\s*[.:)])")

_PREAMBLE = re.compile(r"(?i)procedures\s*:")


def check_step_text(text: str, *, where: str = "step") -> None:
    """Refuse a step text that would not read back unchanged (raises ``ValidationError``)."""
    if not text or not text.strip():
        raise ValidationError("step text is empty", path=where)
    if "\n" in text or "\r" in text:
        raise ValidationError(f"step text {text!r} contains a line break", path=where)
    if ";" in text:
        raise ValidationError(f"step text {text!r} contains ';' (the step separator)", path=where)
    if " ".join(text.split()) != text:
        raise ValidationError(
            f"step text {text!r} has leading, trailing, doubled or non-space whitespace",
            path=where,
        )
    if _HEADER_INSIDE.search(text):
        raise ValidationError(
            f"step text {text!r} contains a 'Phase N.' or 'Step N.' header", path=where
        )


def render(phases: Sequence[Sequence[str]], *, task: str | None = None) -> str:
    """The Phase-Step text of ``phases`` (one list of step texts per phase), ending in a newline.

    ``task`` only names the tree in error messages; the prompt builder writes the
    ``Source Task:``/``Procedures:`` lines itself.
    """
    label = task or "root"
    if not phases:
        raise ValidationError("a Phase-Step text needs at least one phase", path=label)
    out: list[str] = []
    for i, steps in enumerate(phases, 1):
        if not steps:
            raise ValidationError(f"Phase {i} has no steps", path=f"{label}/Phase {i}")
        out.append(f"Phase {i}.")
        for j, text in enumerate(steps, 1):
            if not isinstance(text, str):
                raise ValidationError(
                    f"step is {type(text).__name__}, not text", path=f"{label}/Phase {i}/Step {j}"
                )
            check_step_text(text, where=f"{label}/Phase {i}/Step {j}")
            out.append(f"Step {j}. {text}{'.' if j == len(steps) else ';'}")
    return "\n".join(out) + "\n"


def _phase_steps(node: Node) -> list[str]:
    """The Action texts under a second-layer node, depth first (Conditions guard, not act)."""
    if node.type == ACTION:
        return [node.name]
    found: list[str] = []
    for child in node.children:
        found.extend(_phase_steps(child))
    return found


def render_tree(root: Node) -> str:
    """Phase-Step text of a tree: one phase per child of the root, its Action leaves in order.

    On a 3-layer tree this is exact (``parse`` gives back its phases). On a deeper tree (after
    expansion and condition insertion) it lists each phase's Actions in execution order and
    leaves out Conditions, which is how the paper writes an expanded tree as text.
    """
    if not root.children:
        raise ValidationError(f"{root.type} has no children to write as phases", path="root")
    phases = [_phase_steps(child) for child in root.children]
    return render(phases, task=root.name)


# --- parsing ----------------------------------------------------------------------------------


def _segments(text: str) -> list[tuple[int, int, str]]:
    """(line, column, text) of every non-blank item; a line holding several items is split."""
    out: list[tuple[int, int, str]] = []
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    for lineno, raw in enumerate(lines, 1):
        line = raw.replace("\ufeff", "") if lineno == 1 else raw
        start = 0
        pieces: list[tuple[int, str]] = []
        for m in _SPLIT.finditer(line):
            pieces.append((start, line[start : m.start()]))
            start = m.end()
        pieces.append((start, line[start:]))
        for offset, piece in pieces:
            stripped = piece.strip()
            if not stripped:
                continue
            column = offset + (len(piece) - len(piece.lstrip())) + 1
            out.append((lineno, column, stripped))
    return out


class _Step:
    __slots__ = ("words", "closed", "line", "column")

    def __init__(self, line: int, column: int) -> None:
        self.words: list[str] = []
        self.closed = False
        self.line = line
        self.column = column


def parse(text: str, *, source: str = "<text>") -> list[list[str]]:
    """The phases (lists of step texts) of a Phase-Step text; ``ParseError`` names line:column."""

    def fail(message: str, line: int, column: int) -> ParseError:
        return ParseError(message, source=source, line=line, column=column)

    phases: list[list[_Step]] = []
    current: list[_Step] | None = None
    step: _Step | None = None
    seen_any = False
    phase_line: dict[int, tuple[int, int]] = {}  # phase number -> where its header was

    def add_text(piece: str, line: int, column: int) -> None:
        assert step is not None
        body = piece
        closed = False
        if body.endswith(";") or body.endswith("."):
            body = body[:-1].rstrip()
            closed = True
        if ";" in body:
            raise fail(
                "';' inside a step: write one step per 'Step N.' item", line,
                column + piece.index(";"),
            )
        m = _HEADER_INSIDE.search(body)
        if m:
            raise fail(
                f"header {m.group(0)!r} inside a step: put it at the start of a line",
                line, column + m.start(),
            )
        step.words.extend(body.split())
        step.closed = closed

    for line, column, item in _segments(text):
        m_phase = _PHASE.match(item)
        m_step = _STEP.match(item)
        if m_phase:
            number = int(m_phase.group(1))
            expected = len(phases) + 1
            if number != expected:
                raise fail(f"expected 'Phase {expected}.', found 'Phase {number}'", line, column)
            if step is not None and not step.words:
                raise fail("step has no text", step.line, step.column)
            if current is not None and not current:
                raise fail(f"Phase {len(phases)} has no steps", *phase_line[len(phases)])
            current = []
            phases.append(current)
            phase_line[len(phases)] = (line, column)
            step = None
            seen_any = True
            rest = item[m_phase.end():]
            if rest and _STEP.match(rest):
                item = rest
                column += m_phase.end()
                m_step = _STEP.match(item)
            else:
                # "Phase 1: Preparation": a phase title has no place in the tree; it is dropped.
                continue
        if m_step:
            number = int(m_step.group(1))
            if current is None:
                # Steps with no "Phase 1." header: the answer is one phase.
                current = []
                phases.append(current)
                phase_line[1] = (line, column)
            expected = len(current) + 1
            if number != expected:
                where = f"in Phase {len(phases)}"
                raise fail(f"expected 'Step {expected}.' {where}, found 'Step {number}'",
                           line, column)
            if step is not None and not step.words:
                raise fail("step has no text", step.line, step.column)
            step = _Step(line, column)
            current.append(step)
            seen_any = True
            rest = item[m_step.end():]
            if rest:
                add_text(rest, line, column + m_step.end())
            continue
        # Not a header: the preamble, or the continuation of a step wrapped over two lines.
        if not seen_any and _PREAMBLE.fullmatch(item):
            continue
        if step is None:
            what = "a 'Step 1.' line" if current is not None else "'Phase 1.' or 'Step 1.'"
            raise fail(f"expected {what}, found {item[:40]!r}", line, column)
        if step.closed:
            raise fail(f"text after the end of Step {len(current or [])}: {item[:40]!r}",
                       line, column)
        add_text(item, line, column)

    if not phases:
        raise fail("no 'Phase 1.' or 'Step 1.' found", 1, 1)
    if step is not None and not step.words:
        raise fail("step has no text", step.line, step.column)
    if not phases[-1]:
        raise fail(f"Phase {len(phases)} has no steps", *phase_line[len(phases)])
    return [[" ".join(s.words) for s in phase] for phase in phases]
