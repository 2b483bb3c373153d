"""Reading the options out of a task sentence.

"Make coffee with coffee machine in 5 phases" -> tool "coffee machine", 5 phases, and the core
verb-object phrase "Make coffee" that retrieval embeds (paper 3.3). "..., only use the following
verb: pick, drop" -> a verb whitelist (paper Table 4). The cleaned ``text`` (one line, single
spaces) is what goes into the prompt, so a task with newlines or its own "Phase 1." cannot add
lines to the prompt.

Tool detection is a heuristic: a trailing "with/using <phrase>" is a tool, so "Align wheel with
wheel hub" reads as core "Align wheel", tool "wheel hub". The full text still goes to the model.

A task is parsed once, where it comes in (``localbt generate``, ``Pipeline.generate``), and the
``TaskSpec`` is what every later stage is handed: its ``key`` (``localbt.text.task_key`` of the
core) is what "the same task" means everywhere, so no stage parses the text again to compare.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from localbt.errors import LocalBTError, UsageError
from localbt.text import task_key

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


#: What a task does, in one word order (``localbt.text.task_key``): equal keys, same task.
TaskKey = tuple[str, ...]


@dataclass(frozen=True)
class TaskSpec:
    """A task sentence, the options it carries, and its ``key`` (derived from ``core``)."""

    text: str
    core: str
    tool: str | None = None
    phases: int | None = None
    verbs: tuple[str, ...] | None = None
    key: TaskKey = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "key", task_key(self.core))


def clean(text: str) -> str:
    """One line, single spaces, no control characters."""
    if not text.isprintable():  # the character loop only where there is something to replace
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
    cleaned = clean(text) if text is not None else ""
    if not cleaned:
        raise UsageError("the task is empty: give a one-line task such as 'Desktop assembly'")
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


def task_key_of(text: str) -> TaskKey | None:
    """The key of a task text, None for a text that is no task line (an imported summary):
    what a knowledge base computes once per entry when it loads."""
    try:
        return parse_task(text).key
    except LocalBTError:
        return None


def same_task(a: str, b: str) -> bool:
    """Two task texts name the same task once normalized (case, articles, punctuation, options
    such as "in N phases"), whichever way each is phrased ("Nightstand assembly" is "Assemble a
    nightstand": ``task_key``). Both texts are parsed: where one side is already a ``TaskSpec``
    or a KB entry, compare keys instead (``TaskSpec.key``, ``KnowledgeBase.entries_of``)."""
    key = task_key_of(a)
    return key is not None and key == task_key_of(b)
