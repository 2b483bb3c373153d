"""What an evaluation runs: the target tasks (read from a file) and the prompts to try on them.

A prompt name says where the Phase-Step source comes from: ``ps-none`` has none (free text),
``ps-wheel`` / ``ps-desktop`` fix the paper's KB entry, ``auto`` is the retrieved source and
``auto-kN`` the best of the top N retrieved ones.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from localbt.errors import FormatError, UsageError
from localbt.text import slug

PAPER_PROMPTS: tuple[str, ...] = ("ps-none", "ps-wheel", "ps-desktop")
PROMPTS: tuple[str, ...] = (*PAPER_PROMPTS, "auto")
FIXED_SOURCES: Mapping[str, str] = {"ps-wheel": "wheel-assembly", "ps-desktop": "desktop-assembly"}
DOMAINS: tuple[str, ...] = ("assembly", "packaging", "cooking", "cleaning")
AUTO_K = re.compile(r"^auto-k([1-9][0-9]?)$")
DEFAULT_TASKS_FILE = Path(__file__).resolve().parent.parent / "data" / "eval_tasks.txt"


@dataclass(frozen=True)
class EvalTask:
    """One evaluation target: ``id`` is ``NN-slug`` from its position in the file."""

    id: str
    domain: str
    task: str
    line: int


def _slug(text: str) -> str:
    """Lowercase words joined by "-", cut at 40 characters (accented letters split words)."""
    return slug(text.lower(), 40, whole_words=False, fold_accents=False, empty="task")


def parse_tasks(text: str, *, source: str = "<tasks>") -> list[EvalTask]:
    """``<domain><TAB><task>`` lines (``#`` comments and blank lines skipped).

    A line without a tab is a task of domain ``other``. Unknown domains are kept (they are only
    labels), but the paper's Table 5 counts the ``assembly`` ones.
    """
    tasks: list[EvalTask] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if "\t" in line:
            domain, _, task = line.partition("\t")
            domain, task = domain.strip().lower(), task.strip()
        else:
            domain, task = "other", line
        if not task:
            raise FormatError(f"{source}:{lineno}: a domain but no task")
        if not re.fullmatch(r"[a-z][a-z0-9_-]*", domain):
            raise FormatError(f"{source}:{lineno}: domain {domain!r} is not a lowercase slug")
        tasks.append(EvalTask(f"{len(tasks) + 1:02d}-{_slug(task)}", domain, task, lineno))
    if not tasks:
        raise FormatError(f"{source}: no tasks in the file")
    return tasks


def read_tasks(path: str | Path | None = None) -> list[EvalTask]:
    """The shipped 30 targets, or a tasks file of the same format."""
    p = Path(path) if path is not None else DEFAULT_TASKS_FILE
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise FormatError(f"{p}: cannot read the tasks file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise FormatError(f"{p}: the tasks file is not UTF-8") from None
    return parse_tasks(text, source=str(p))


def spread(tasks: Sequence[EvalTask], n: int) -> list[EvalTask]:
    """``n`` tasks evenly spread over ``tasks`` (deterministic; all of them if ``n`` >= len)."""
    if n >= len(tasks):
        return list(tasks)
    return [tasks[(i * len(tasks)) // n] for i in range(n)]


def parse_prompts(text: str) -> tuple[str, ...]:
    """``ps-none,ps-wheel,...`` -> a checked tuple (``auto-kN`` allowed, N in 1..99)."""
    names = tuple(dict.fromkeys(p.strip().lower() for p in text.split(",") if p.strip()))
    if not names:
        raise UsageError("--prompts lists no prompt")
    for name in names:
        if name not in PROMPTS and not AUTO_K.match(name):
            raise UsageError(
                f"unknown prompt {name!r}: choose from {', '.join(PROMPTS)} or auto-kN (best of N)"
            )
    return names


def best_of_for(prompt: str) -> int:
    """How many retrieved sources the prompt decodes: N for ``auto-kN``, else 1."""
    m = AUTO_K.match(prompt)
    return int(m.group(1)) if m else 1
