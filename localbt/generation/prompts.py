"""The prompts of the paper, as text: Phase-Step (Table 1, laid out as Table 3), PS-none, and the
target descriptions used by expansion ("<step> in 1 phase") and verb-restricted expansion.

A prompt is plain continuation text. Instruct (chat) models get it as the user message, wrapped in
their chat template by the decoder, with ``CHAT_INSTRUCTION`` in front so that they know what to do
with it; base models simply continue it after ``Procedures:``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from localbt.tree import Node, TaskTree, is_three_layer, walk

#: Put before the Phase-Step text for chat models (they answer questions; they do not continue).
CHAT_INSTRUCTION = (
    "Write the procedure of the target task in the same Phase-Step form as the source task. "
    "Write new steps that fit the target task; do not copy the source task's steps."
)

_SPACE_RE = re.compile(r"\s+")


def one_line(text: str) -> str:
    """Collapse whitespace (newlines included) so no text can add lines to a prompt."""
    return _SPACE_RE.sub(" ", text).strip()


def step_text(text: str) -> str:
    """A step as written in a prompt: one line, without its own trailing ``;``/``.``."""
    return one_line(text).rstrip(" ;.")


def source_phases(root: Node) -> list[list[str]]:
    """The phases of a source tree; deeper (imported) trees give each phase's Action leaves."""
    if is_three_layer(root):
        return [[s.name for s in p.children] for p in root.children]
    phases: list[list[str]] = []
    loose: list[str] = []
    for child in root.children:
        if child.is_leaf:
            if child.type == "Action":
                loose.append(child.name)
            continue
        names = [n.name for _, n in walk(child) if n.type == "Action"]
        if names:
            phases.append(names)
    if loose:
        phases.insert(0, loose)
    if not phases and root.is_leaf:
        phases = [[root.name]]
    return phases


def render_phases(phases: Sequence[Sequence[str]]) -> str:
    """``Phase i.`` / ``Step j. ...;`` lines, the last step of a phase ending with ``.``."""
    lines: list[str] = []
    for i, steps in enumerate(phases, 1):
        lines.append(f"Phase {i}.")
        for j, step in enumerate(steps, 1):
            end = "." if j == len(steps) else ";"
            lines.append(f"Step {j}. {step_text(step)}{end}")
    return "".join(line + "\n" for line in lines)


def source_block(source: TaskTree) -> str:
    steps = render_phases(source_phases(source.root))
    return f"Source Task: {one_line(source.task)}\nProcedures:\n{steps}"


def phase_step_prompt(source: TaskTree, target: str, *, instruction: str | None = None) -> str:
    """The Phase-Step prompt: the source task's procedure, a blank line, the target, "Procedures:".

    The model's answer starts right after the final newline.
    """
    head = f"{instruction.strip()}\n\n" if instruction else ""
    return f"{head}{source_block(source)}\nTarget Task: {one_line(target)}\nProcedures:\n"


def ps_none_prompt(target: str) -> str:
    """The ablation's non-Phase-Step prompt: "Generate a [...] task in behavior tree"."""
    text = one_line(target)
    if len(text) > 1 and text[0].isupper() and text[1].islower():
        text = text[0].lower() + text[1:]
    return f"Generate a {text} task in behavior tree\n"


def expansion_target(step: str) -> str:
    """Target of the recursive expansion of a non-primitive step (paper 3.2)."""
    return f"{step_text(step)} in 1 phase"


def verb_restricted_target(step: str, verbs: Sequence[str]) -> str:
    """Target of the verb-restricted expansion (paper Table 4)."""
    return f"{step_text(step)} in 1 phase, only use the following verb: {', '.join(verbs)}"
