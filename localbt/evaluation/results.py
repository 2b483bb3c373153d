"""What an evaluation run produces: one ``TreeResult`` per job, and the ``EvalReport`` of them all.

Both serialize to the ``localbt.eval/1`` JSON of ``results.json`` (and ``progress.jsonl``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from localbt.evaluation.paper import PAPER_TABLE4, PAPER_TABLE5
from localbt.tree import Node, TaskTree, step_texts


@dataclass
class TreeResult:
    """One generated tree and its measures (``tree`` is ``None`` when nothing parsed)."""

    model: str
    prompt: str
    task_id: str
    domain: str
    task: str
    parse_ok: bool
    tree: TaskTree | None
    measures: dict[str, Any]
    seconds: float
    calls: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        src = self.tree.source if self.tree is not None else None
        return {
            "model": self.model,
            "prompt": self.prompt,
            "task_id": self.task_id,
            "domain": self.domain,
            "task": self.task,
            "parse_ok": self.parse_ok,
            "source": None if src is None else {"id": src.id, "task": src.task,
                                                "score": src.score},
            "steps": None if self.tree is None else _phase_texts(self.tree.root),
            "measures": self.measures,
            "seconds": round(self.seconds, 3),
            "llm_calls": len(self.calls),
            "error": self.error,
        }


def _phase_texts(root: Node) -> list[list[str]] | list[str]:
    """The steps phase by phase for a 3-layer tree, one flat list for a 2-layer one."""
    if root.children and all(not c.is_leaf for c in root.children):
        return [step_texts(c) for c in root.children]
    return step_texts(root)


@dataclass
class EvalReport:
    """All trees of a run, their summaries, and the determinism check."""

    results: list[TreeResult]
    summary: list[dict[str, Any]]
    determinism: dict[str, dict[str, Any]]
    meta: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {
            "format": "localbt.eval/1",
            "meta": self.meta,
            "paper": {"table4": PAPER_TABLE4, "table5": PAPER_TABLE5},
            "summary": self.summary,
            "determinism": self.determinism,
            "trees": [r.to_json() for r in self.results],
        }
