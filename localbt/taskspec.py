"""Reading the options out of a task sentence.

"Make coffee with coffee machine in 5 phases" -> tool "coffee machine", 5 phases, and the core
verb-object phrase "Make coffee" that retrieval embeds (paper 3.3). "..., only use the following
verb: pick, drop" -> a verb whitelist (paper Table 4). The cleaned ``text`` (one line, single
spaces) is what goes into the prompt, so a task with newlines or its own "Phase 1." cannot add
lines to the prompt.

Tool detection is a heuristic: a trailing "with/using <phrase>" is a tool, so "Align wheel with
wheel hub" reads as core "Align wheel", tool "wheel hub". The full text still goes to the model.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from localbt.errors import LocalBTError, UsageError

#: Longer tasks are refused: a one-line task is what the method is for, and the prompt must fit.
MAX_TASK_CHARS = 300
MAX_PHASES = 12

_NUMBER_WORDS = {
    "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6,
    "seven": 7, "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12,
}
_SPACE_RE = re.compile(r"\s+")
_VERBS_RE = re.compile(
    r"[,;]?\s*(?:and\s+)?only\s+use\s+the\s+following\s+verbs?\s*:?\s*(?P<verbs>.*)$", re.I
)
_PHASES_RE = re.compile(
    r"[,;]?\s*\bin\s+(?P<n>\d+|" + "|".join(_NUMBER_WORDS) + r")\s+phases?\b", re.I
)
_TOOL_RE = re.compile(r"\s+(?:with|using)\s+(?:an?\s+|the\s+)?(?P<tool>[^,;]+?)\s*$", re.I)


@dataclass(frozen=True)
class TaskSpec:
    """A task sentence and the options it carries."""

    text: str
    core: str
    tool: str | None = None
    phases: int | None = None
    verbs: tuple[str, ...] | None = None


def clean(text: str) -> str:
    """One line, single spaces, no control characters."""
    text = "".join(ch if ch.isprintable() else " " for ch in text)
    return _SPACE_RE.sub(" ", text).strip()


def _phase_count(raw: str, text: str) -> int:
    n = int(raw) if raw.isdigit() else _NUMBER_WORDS.get(raw.lower(), -1)
    if not 1 <= n <= MAX_PHASES:
        raise UsageError(f"task {text!r}: phase count {raw!r} must be 1..{MAX_PHASES}")
    return n


def _split_verbs(raw: str) -> tuple[str, ...]:
    parts = re.split(r"\s*(?:,|;|\band\b|\bor\b)\s*", raw.strip().rstrip(".").lower())
    verbs = tuple(dict.fromkeys(p.strip() for p in parts if p.strip()))
    return verbs


def parse_task(text: str) -> TaskSpec:
    """Parse a one-line task; raises ``UsageError`` for a blank or over-long task."""
    if text is None or not clean(text):
        raise UsageError("the task is empty: give a one-line task such as 'Desktop assembly'")
    cleaned = clean(text)
    if len(cleaned) > MAX_TASK_CHARS:
        raise UsageError(
            f"the task is {len(cleaned)} characters long; the limit is {MAX_TASK_CHARS} "
            f"(a one-line task such as 'Make coffee with coffee machine in 5 phases')"
        )
    rest = cleaned
    verbs: tuple[str, ...] | None = None
    m = _VERBS_RE.search(rest)
    if m:
        verbs = _split_verbs(m.group("verbs"))
        if not verbs:
            raise UsageError(f"task {cleaned!r}: 'only use the following verb:' lists no verb")
        for v in verbs:
            if not re.fullmatch(r"[a-z][a-z-]*( [a-z][a-z-]*)*", v):
                raise UsageError(f"task {cleaned!r}: {v!r} is not a verb (letters only)")
        rest = rest[: m.start()]
    phases: int | None = None
    matches = list(_PHASES_RE.finditer(rest))
    m = matches[-1] if matches else None  # the last "in N phases" counts
    if m is not None:
        phases = _phase_count(m.group("n"), cleaned)
        rest = rest[: m.start()] + rest[m.end():]
    rest = rest.strip(" ,;")
    tool: str | None = None
    m = _TOOL_RE.search(rest)
    if m and m.start() > 0:
        tool = m.group("tool").strip(" .")
        rest = rest[: m.start()]
    core = rest.strip(" ,;.") or cleaned
    return TaskSpec(text=cleaned, core=core, tool=tool or None, phases=phases, verbs=verbs)


def retrieval_text(query: str) -> str:
    """The core phrase of a one-line task; long texts (summaries) are used as they are."""
    try:
        return parse_task(query).core
    except LocalBTError:
        return query.strip()
