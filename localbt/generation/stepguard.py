"""Refusing bad steps while the answer is decoded: repeats, source copies, off-target steps,
steps that restate the whole task.

Why: greedy tiny models loop ("Install the projector on the wall" eight times) and copy the
source task's steps word for word. Penalties either do nothing (0.2) or break words (1.0), and a
grammar that bans the source's steps is slow and cannot know the answer's own earlier steps. A
guard sees each step as soon as its line is finished; when it refuses the step, the decoder rolls
the model back to the start of that step, forbids the first token it chose there, and decodes
again, so the greedy answer continues with the next-best way to start the step. Everything stays
deterministic (the same refusals happen in the same places on every run).

A refused line costs the tokens decoded for it, so the guard also looks at the unfinished line
(``refuse_early``): once the words written so far make the refusal certain, whatever the rest of
the line says ("Attach the legs to ..." after "Attach the legs"; a word of the source's subject),
the line goes back at once. That changes no answer (the same first token is banned at the same
place), only the tokens spent on it (4 % of them on the held-out tasks: docs/benchmarks.md).
``answer_retries`` bounds the refusals of one answer, for when time counts more than content:
the refusals are where a looping model's better steps come from (fewer of them cost coverage).

The decoder side (``localbt.llm.fastdecode``, going back with ``localbt.llm.rollback``) knows
nothing of Phase-Step: it asks the guard where a step begins (``checkpoint``) and whether a
finished line may stay (``refuse``). Steps are compared with ``localbt.text``'s rules only.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from localbt.encoder import Encoder
from localbt.text import (
    COPY_THRESHOLD,
    finished_words,
    near_repeat,
    restates,
    step_parts,
    step_similarity,
    step_words,
)

#: Where a step's text begins: right after the grammar's "Step N." (the space before the first
#: word is usually part of the word's token).
_CHECKPOINT_RE = re.compile(r"(?:^|\n)Step \d+\. ?$")
_STEP_LINE_RE = re.compile(r"^Step \d+\. (?P<text>.+?)[;.]$")
#: The step line being written: the answer's last line, not finished yet.
_OPEN_STEP_RE = re.compile(r"(?:^|\n)Step \d+\. (?P<text>[^\n]*)$")


@dataclass
class StepGuard:
    """Refuses a just-finished step that repeats an earlier step of the same answer, copies a
    step of ``source_steps``, or (with ``off_target``) is closer to the source task than to the
    target. ``retries`` bounds the refusals at one step: after that the step is kept (the
    answer must still finish), and ``drop_repeated_steps`` deals with it afterwards;
    ``answer_retries`` (None: no bound) bounds them over the whole answer."""

    source_steps: Sequence[str] = ()
    threshold: float = COPY_THRESHOLD
    retries: int = 3
    answer_retries: int | None = None
    check_repeats: bool = True
    #: ``off_target(step) -> True`` when the step belongs to the source task, not the target.
    off_target: Callable[[str], bool] | None = None
    #: Words naming the source task's own subject that the target lacks ("wheel" when a wheel
    #: assembly is adapted to a desktop): a step that names one is the source's, not the target's.
    foreign_words: frozenset[str] = frozenset()
    #: Task lines (the target's, the source's) a step must not say again: "Empty the trash
    #: bins" as the first step of "Empty the trash bins" is the whole task, not a step of it,
    #: and a model that opens with it tends to lose the source's first phase.
    task_lines: Sequence[str] = ()
    refused: list[str] = field(default_factory=list)

    def checkpoint(self, text: str) -> bool:
        """True when ``text`` (the answer so far) ends where a step's own text begins."""
        return _CHECKPOINT_RE.search(text) is not None

    def refuse(self, text: str) -> bool:
        """``text`` ends with a newline; True when its last line is a step that must go."""
        lines = text.rstrip("\n").split("\n")
        m = _STEP_LINE_RE.match(lines[-1].strip())
        if m is None or self._spent():
            return False
        step = m.group("text").strip()
        why = self.reason(step, _earlier_steps(lines[:-1]))
        if why:
            self.refused.append(f"{step} ({why})")
        return why is not None

    def refuse_early(self, text: str) -> bool:
        """``text`` ends inside a step line; True when the words it has finished already make
        ``refuse`` certain to send the line back, whatever the rest of it says."""
        m = _OPEN_STEP_RE.search(text)
        if m is None or self._spent():
            return False
        written = finished_words(m.group("text"))
        if not written:
            return False
        why = self.early_reason(written, _earlier_steps(text[: m.start()].split("\n")))
        if why:
            self.refused.append(f"{written} ... ({why})")
        return why is not None

    def _spent(self) -> bool:
        return self.answer_retries is not None and len(self.refused) >= self.answer_retries

    def reason(self, step: str, earlier: Sequence[str]) -> str | None:
        """Why ``step`` is refused after ``earlier`` steps, or None when it may stay."""
        if self.check_repeats and any(
            near_repeat(step, e, threshold=self.threshold) for e in earlier
        ):
            return "repeats an earlier step"
        if any(restates(step, t, threshold=self.threshold) for t in self.task_lines):
            return "restates the task"
        if any(step_similarity(step, s) >= self.threshold for s in self.source_steps):
            return "copies a source step"
        if self.foreign_words and not self.foreign_words.isdisjoint(step_words(step)):
            return "names the source task's subject"
        if self.off_target is not None and self.off_target(step):
            return "closer to the source task than to the target"
        return None

    def early_reason(self, written: str, earlier: Sequence[str]) -> str | None:
        """Why every step beginning with the finished words ``written`` is refused after
        ``earlier`` steps, or None when the rest of the line may still save it. Certain are: a
        word of the source's subject, and the verb and object of an earlier step that has no
        place, the object closed by a preposition ("Attach the legs to" after "Attach the
        legs": ``near_repeat``'s same verb on the same object, one of them without a place)."""
        if self.foreign_words and not self.foreign_words.isdisjoint(step_words(written)):
            return "names the source task's subject"
        if not self.check_repeats:
            return None
        now = step_parts(written)
        if not (now.object and now.complement):
            return None
        for step in earlier:
            then = step_parts(step)
            if then.verb == now.verb and then.object == now.object and not then.complement:
                return "repeats an earlier step"
        return None


def _earlier_steps(lines: Sequence[str]) -> list[str]:
    """The step texts of the finished ``lines`` of an answer."""
    return [m.group("text").strip() for m in map(_STEP_LINE_RE.match, lines) if m]


def affinity_judge(
    target: str, source_task: str, encoder: Callable[[], Encoder]
) -> Callable[[str], bool]:
    """``judge(step) -> True`` when ``step``'s embedding is closer to ``source_task`` than to
    ``target`` (the measure of ``localbt.evaluation.measures.target_affinity``, one step at a time).

    ``encoder()`` gives the sentence encoder; it is called at the first judgement only, so a
    decoder that never finishes a step (a scripted one) never loads it."""
    anchors: list[Any] = []  # the encoder, then the target's and the source task's vectors

    def judge(step: str) -> bool:
        if not anchors:
            enc = encoder()
            anchors.extend([enc, *enc.encode([target, source_task])])
        enc, t, s = anchors
        v = enc.encode([step])[0]
        return float(v @ s) >= float(v @ t)

    return judge
