"""Files in and out: atomic writes (a file is absent or complete, never half-written), and
reading a text file a person named, with one-line errors instead of tracebacks.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from localbt.errors import FormatError, LocalBTError


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, fsync it, then rename it into place."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        # mkstemp makes the file 0600; a written artifact gets the usual mode under the umask.
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """UTF-8, ``\\n`` line endings on every platform (same bytes everywhere)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


@dataclass(frozen=True)
class TextFileKind:
    """One kind of input file: its size limit and what the errors say when it cannot be read.

    The messages are ``str.format`` templates over ``path``, ``reason`` (the system's words),
    ``size``, and for a bad UTF-8 byte its ``offset``, ``line`` and value ``byte``. A file that
    cannot be read raises ``error``; one whose content is refused raises ``content_error``.
    """

    max_bytes: int | None = None
    missing: str = "{path}: no such file"
    directory: str = "{path}: is a directory"
    unreadable: str = "{path}: cannot read: {reason}"
    too_large: str = "{path}: {size} bytes is too large"
    not_utf8: str = "{path}: not UTF-8 text (byte {offset})"
    error: type[LocalBTError] = FormatError
    content_error: type[LocalBTError] = FormatError


#: Any text file, with the plain messages.
TEXT_FILE = TextFileKind()


def read_text_file(path: str | os.PathLike[str], kind: TextFileKind = TEXT_FILE) -> str:
    """A UTF-8 file's text (a byte-order mark is dropped); errors name the file, one line each."""
    p = Path(path)
    try:
        if kind.max_bytes is not None:
            size = p.stat().st_size
            if size > kind.max_bytes:
                raise kind.content_error(kind.too_large.format(path=p, size=size))
        data = p.read_bytes()
    except FileNotFoundError:
        raise kind.error(kind.missing.format(path=p)) from None
    except IsADirectoryError:
        raise kind.error(kind.directory.format(path=p)) from None
    except OSError as exc:
        raise kind.error(kind.unreadable.format(path=p, reason=exc.strerror)) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        message = kind.not_utf8.format(path=p, offset=exc.start, line=line, byte=data[exc.start])
        raise kind.content_error(message) from None


def yaml_error(exc: Exception, source: str | os.PathLike[str], text: str) -> str:
    """One line for a YAML error: ``source:line:column: invalid YAML: problem``.

    PyYAML's own ``str()`` spans several lines (the problem, then ``in "<unicode string>",
    line ...``), a reader error (a control character) has no mark, only a character offset, and
    an escape past U+10FFFF raises a bare ``ValueError``.
    """
    mark = getattr(exc, "problem_mark", None)
    where = str(source)
    if mark is not None:
        where += f":{mark.line + 1}:{mark.column + 1}"
    elif isinstance(getattr(exc, "position", None), int):
        offset = exc.position  # type: ignore[attr-defined]
        line = text.count("\n", 0, offset) + 1
        where += f":{line}:{offset - (text.rfind(chr(10), 0, offset) + 1) + 1}"
    problem = getattr(exc, "problem", None) or str(exc).split("\n", 1)[0]
    if isinstance(exc, ValueError):  # PyYAML's scanner on "\U0F035BD2": no such character
        problem = f"an escape is not a Unicode character ({problem})"
    return f"{where}: invalid YAML: {problem}"
