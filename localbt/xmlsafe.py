"""A small, safe XML reader for untrusted BehaviorTree.CPP files.

Built on expat directly so that nothing the document asks for is ever honoured: a DOCTYPE (and so
every entity declaration, internal or external) is refused, external entity references are never
fetched, and size, depth and element count are bounded. It keeps what a tree importer needs and
the standard library's ElementTree drops: attributes in document order and each element's line
and column for error messages.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from xml.parsers import expat

from localbt.errors import XMLImportError
from localbt.tree import MAX_DEPTH as TREE_DEPTH

MAX_CHARS = 8 * 1024 * 1024
#: The tree levels every reader accepts, plus ``<root>`` and ``<BehaviorTree>``.
MAX_DEPTH = TREE_DEPTH + 2
MAX_ELEMENTS = 200_000


@dataclass
class Element:
    """One XML element: tag, attributes in document order, children, and where it started."""

    tag: str
    attrs: list[tuple[str, str]]
    line: int
    column: int
    children: list[Element] = field(default_factory=list)
    #: The character data directly inside the element (a port's description), stripped.
    text: str = ""

    def get(self, key: str, default: str | None = None) -> str | None:
        for k, v in self.attrs:
            if k == key:
                return v
        return default

    def where(self, source: str) -> str:
        return f"{source}:{self.line}:{self.column}"


class _Refused(Exception):
    pass


def parse(text: str, *, source: str = "<xml>") -> Element:
    """The root element of ``text``; ``XMLImportError`` names ``source`` and line:column."""
    if len(text) > MAX_CHARS:
        raise XMLImportError(f"{source}: {len(text)} characters exceeds the {MAX_CHARS} limit")
    parser = expat.ParserCreate(encoding="utf-8")
    parser.ordered_attributes = True
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    stack: list[Element] = []
    roots: list[Element] = []
    count = 0

    def refuse(what: str) -> None:
        raise _Refused(what)

    def start(tag: str, attrs: list[str]) -> None:
        nonlocal count
        count += 1
        if count > MAX_ELEMENTS:
            refuse(f"more than {MAX_ELEMENTS} elements")
        if len(stack) >= MAX_DEPTH:
            refuse(f"elements nested deeper than {MAX_DEPTH}")
        pairs = [(attrs[i], attrs[i + 1]) for i in range(0, len(attrs), 2)]
        el = Element(tag, pairs, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        (stack[-1].children if stack else roots).append(el)
        stack.append(el)

    def end(tag: str) -> None:
        el = stack.pop()
        el.text = el.text.strip()

    def chars(data: str) -> None:
        if stack:
            stack[-1].text += data

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.StartDoctypeDeclHandler = lambda *a: refuse(
        "a DOCTYPE (entity declarations are not allowed)"
    )
    parser.EntityDeclHandler = lambda *a: refuse("an entity declaration")
    parser.UnparsedEntityDeclHandler = lambda *a: refuse("an unparsed entity declaration")
    parser.ExternalEntityRefHandler = lambda *a: refuse(  # type: ignore[assignment,return-value]
        "an external entity reference"
    )
    parser.ProcessingInstructionHandler = lambda target, data: None
    try:
        # expat reads bytes; the declared encoding (if any) must agree with UTF-8.
        parser.Parse(_strip_declaration(text).encode("utf-8"), True)
    except _Refused as exc:
        raise XMLImportError(
            f"{source}:{parser.CurrentLineNumber}:{parser.CurrentColumnNumber + 1}: "
            f"refused: the document contains {exc}"
        ) from None
    except expat.ExpatError as exc:
        raise XMLImportError(
            f"{source}:{exc.lineno}:{exc.offset + 1}: not well-formed XML: "
            f"{expat.ErrorString(exc.code)}"
        ) from None
    if not roots:
        raise XMLImportError(f"{source}: no XML element found")
    return roots[0]


def _strip_declaration(text: str) -> str:
    """Drop a leading BOM and an ``<?xml ... encoding=...?>`` line: the text is already decoded.

    Replaced by spaces and a newline, not removed, so line and column numbers stay true.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    if text.startswith("<?xml"):
        end = text.find("?>")
        if end != -1:
            text = "".join(c if c == "\n" else " " for c in text[: end + 2]) + text[end + 2 :]
    return text
