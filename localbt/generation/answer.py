"""Reading a Phase-Step answer back into phases of steps.

The grammar writes the numbering, so reading back cannot fail on a constrained decode; what it
must get right is a cut answer (the token budget ran out), whose complete prefix is kept.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from localbt.errors import DecodeError
from localbt.llm.base import Completion

_PHASE_RE = re.compile(r"^Phase\s+(\d+)\s*[.:]?$")
_STEP_RE = re.compile(r"^Step\s+(\d+)\s*[.:]\s*(?P<text>.*?)\s*(?P<end>[;.])?$")


@dataclass(frozen=True)
class DecodedAnswer:
    """The phases read from one answer, and whether the answer was cut short."""

    phases: list[list[str]]
    truncated: bool
    completion: Completion
    prompt: str = ""
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: Steps the decode-time guard sent back, each with its reason.
    refused: tuple[str, ...] = field(default_factory=tuple)


def read_answer(text: str, *, source: str = "<answer>") -> tuple[list[list[str]], bool]:
    """Read Phase-Step text as the grammar writes it; returns (phases, complete).

    Only finished steps are kept (a step ends with ``;`` or ``.``); a phase without steps is
    dropped. Text before the first "Phase"/"Step" line or an unreadable line raises
    ``DecodeError`` naming the line (that cannot come from a grammar-constrained decode).
    """
    phases: list[list[str]] = []
    current: list[str] | None = None
    complete = True
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line:
            continue
        m = _PHASE_RE.match(line)
        if m:
            if current:
                phases.append(current)
            current = []
            continue
        m = _STEP_RE.match(line)
        if m:
            if current is None:  # an answer of steps with no "Phase 1." is one phase
                current = []
            body = m.group("text").strip()
            if m.group("end") is None:
                complete = False  # cut inside a step: keep only the finished ones
                continue
            if body:
                current.append(body)
            continue
        if lineno == len(lines) and _is_cut_header(line):
            complete = False  # the budget ran out inside "Phase N." or "Step N."
            continue
        raise DecodeError(f"{source}:{lineno}: not a Phase-Step line: {line[:60]!r}")
    if current:
        phases.append(current)
    if text and not text.endswith("\n") and not text.rstrip().endswith("."):
        complete = False
    return phases, complete


def _is_cut_header(line: str) -> bool:
    """A line that is the start of a "Phase N." or "Step N." header (a cut answer's tail)."""
    head = re.sub(r"\d+", "1", line)
    return any(full.startswith(head) for full in ("Phase 1.", "Step 1. "))


def drop_repeats(phases: list[list[str]]) -> tuple[list[list[str]], int]:
    """Remove steps equal (case and spacing aside) to an earlier step; each phase keeps one."""
    seen: set[str] = set()
    out: list[list[str]] = []
    dropped = 0
    for steps in phases:
        kept: list[str] = []
        for step in steps:
            key = " ".join(step.lower().split())
            if key in seen:
                dropped += 1
                continue
            seen.add(key)
            kept.append(step)
        if not kept:  # a phase of repeats only: keep its first step so the phase count holds
            kept = [steps[0]]
            dropped -= 1
        out.append(kept)
    return out, dropped
