"""Domain errors. Library code raises these; only ``cli.py`` turns them into exit codes.

Every message is meant to be shown to a user as one line: it names the offending input
(file, line, node path, model name, ...) and says what is wrong with it.
"""

from __future__ import annotations

import reprlib

#: The longest rendering of a user's value inside an error message.
SHOWN_LIMIT = 80

_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = SHOWN_LIMIT
_REPR.maxother = SHOWN_LIMIT
_REPR.maxlong = 40
for _name in ("maxlist", "maxtuple", "maxdict", "maxset", "maxfrozenset"):
    setattr(_REPR, _name, 6)


def shown(value: object, limit: int = SHOWN_LIMIT) -> str:
    """A user's value for an error message, at most ``limit`` characters.

    Bounded however big the value is: a YAML alias bomb is not expanded, a 5000-digit number
    is not converted, a lone surrogate is escaped, so a message can always be printed.
    """
    try:
        text = _REPR.repr(value)
    except (ValueError, RecursionError):
        text = f"<{type(value).__name__}>"
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return text


def one_line(text: str) -> str:
    """``text`` with its line breaks and other control characters escaped (``\\n``): a node
    name or a file's text inside a message must not break the one-line error contract."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() or ch == " " else repr(ch)[1:-1] for ch in text)


class LocalBTError(Exception):
    """Base class of every error localbt reports to a user."""

    exit_code = 1


class UsageError(LocalBTError):
    """Arguments that contradict each other or are out of range."""

    exit_code = 2


class ParseError(LocalBTError):
    """Text that does not follow a format; carries the position when known."""

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        column: int | None = None,
    ) -> None:
        self.source = source
        self.line = line
        self.column = column
        where = ""
        if source:
            where += source
        if line is not None:
            where += f"{':' if where else 'line '}{line}"
            if column is not None:
                where += f":{column}"
        super().__init__(f"{where}: {message}" if where else message)
        self.reason = message


class ValidationError(LocalBTError):
    """A tree that breaks a structural rule; the message names the node by its path."""

    def __init__(self, message: str, *, path: str | None = None) -> None:
        self.path = path
        super().__init__(f"{one_line(path)}: {message}" if path else message)


class FormatError(LocalBTError):
    """A document that parses but does not follow a localbt schema (JSON, jobs, profiles)."""


class XMLImportError(LocalBTError):
    """BehaviorTree.CPP XML that is malformed, unsafe or not a tree."""


class ModelError(LocalBTError):
    """A model that cannot be found, verified or loaded."""


class DecodeError(LocalBTError):
    """A language-model call that failed or produced nothing usable."""


class KBError(LocalBTError):
    """A knowledge base that is broken, empty or inconsistent."""


class ExportError(LocalBTError):
    """A tree that cannot be written in the asked-for format (e.g. Graphviz missing)."""
