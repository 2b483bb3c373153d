"""Every outside form of the tree model: JSON, BehaviorTree.CPP XML, py_trees, pictures.

Submodules import their heavy engines (py_trees, behaviortreepy) inside functions only; this
package itself only defines what the engines share.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class TickResult:
    """The outcome of ticking a tree to completion with stub leaves.

    ``trace`` lists every stub tick in order as (node name, status), the same way for every
    engine, so traces from py_trees and BehaviorTree.CPP can be compared. ``ticks`` counts root
    ticks; ``complete`` is False when the tick budget ran out while the tree was still RUNNING.
    """

    engine: str
    status: str
    trace: list[tuple[str, str]] = field(default_factory=list)
    ticks: int = 0
    complete: bool = True

    def lines(self) -> list[str]:
        """The trace as text lines, then the final status (what ``localbt tick`` prints)."""
        out = [f"{status:<8} {name}" for name, status in self.trace]
        tail = "" if self.complete else " (tick budget exhausted)"
        out.append(f"{self.status} after {self.ticks} tick{'s' if self.ticks != 1 else ''}{tail}")
        return out
