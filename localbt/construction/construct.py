"""From the 3-layer fragment to a complete behavior tree (paper section 3.2).

Every Action of the fragment is grounded; non-primitive ones are expanded into Sequence
subtrees (``localbt.construction.expansion``), and steps with extra specification get a Fallback + Condition
above them (``localbt.construction.conditions``). The result keeps the fragment's task, source and extra
keys, adds ``extra["construction"]`` (strategy, profile, depth limit), and comes with one
``StepReport`` per step and sub-step, in tree order.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field, replace
from typing import Any

from localbt.config import DEFAULT_EXPAND_DEPTH
from localbt.construction.capabilities import RobotProfile, default_profile
from localbt.construction.conditions import is_guarded
from localbt.construction.expansion import Expander, StepReport
from localbt.construction.palette import Palette
from localbt.llm.base import Decoder
from localbt.tree import ACTION, Node, TaskTree, child_segment, validate, walk


@dataclass(frozen=True)
class ConstructionResult:
    """The complete tree and what was decided for each step."""

    tree: TaskTree
    steps: list[StepReport] = field(default_factory=list)
    #: The skills the leaves are bound to: the XML writer declares them with their ports.
    palette: Palette | None = None

    @property
    def final_leaves(self) -> list[StepReport]:
        """Reports of the Actions of the complete tree (steps not replaced by a subtree)."""
        return [r for r in self.steps if r.is_final_leaf]

    @property
    def primitive_rate(self) -> float:
        leaves = self.final_leaves
        return sum(r.primitive for r in leaves) / len(leaves) if leaves else 1.0

    @property
    def depth_counts(self) -> dict[int, int]:
        """How many final leaves sit at each expansion depth."""
        return dict(sorted(Counter(r.depth for r in self.final_leaves).items()))

    def summary(self) -> dict[str, Any]:
        leaves = self.final_leaves
        return {
            "steps": len(self.steps),
            "final_leaves": len(leaves),
            "primitive_leaves": sum(r.primitive for r in leaves),
            "primitive_rate": round(self.primitive_rate, 4),
            "expanded": sum(r.how in ("expanded", "verbs") for r in self.steps),
            "decomposed": sum(r.how == "decomposed" for r in self.steps),
            "bound_leaves": sum(r.skill is not None for r in leaves),
            "kept_non_primitive": sum(not r.primitive for r in leaves),
            "conditions": sum(r.condition is not None for r in self.steps),
            "depth_counts": {str(k): v for k, v in self.depth_counts.items()},
        }

    def to_json(self) -> dict[str, Any]:
        return {"summary": self.summary(), "steps": [r.to_json() for r in self.steps]}


def construct(
    fragment: TaskTree,
    *,
    source: TaskTree,
    decoder: Decoder,
    profile: RobotProfile | None = None,
    strategy: str = "recursive",
    depth_limit: int = DEFAULT_EXPAND_DEPTH,
    steps: tuple[int, int] = (2, 6),
    settings: Any = None,
    palette: Palette | None = None,
) -> ConstructionResult:
    """The complete tree of ``fragment``: every Action grounded, non-primitive ones expanded by
    ``strategy`` ("recursive", "verbs" or "none") with ``source`` in the prompt, conditions added.

    ``steps`` bounds the sub-steps of one expansion; ``settings`` is passed to the decoder call
    (``localbt.generation.settings.GenerationSettings``); ``palette`` (default: the profile's)
    binds leaves to skills and decomposes composite verbs without a decoder call.
    """
    profile = profile or default_profile()
    expander = Expander(
        decoder,
        source,
        profile,
        strategy=strategy,
        depth_limit=depth_limit,
        steps=steps,
        settings=settings,
        palette=palette,
    )

    def rebuild(node: Node, path: str, guarded: bool) -> Node:
        if node.type == ACTION:
            return expander.expand(node.name, path, guarded=guarded)
        if not node.children:
            return node
        inner = is_guarded(node)
        kids = [
            rebuild(c, f"{path}/{child_segment(c, i)}", inner)
            for i, c in enumerate(node.children, 1)
        ]
        return node.with_children(kids)

    expander.prime([n.name for _, n in walk(fragment.root) if n.type == ACTION])
    root = rebuild(fragment.root, "root", False)
    validate(root)
    extra = dict(fragment.extra)
    extra["construction"] = {
        "strategy": strategy,
        "depth_limit": depth_limit,
        "profile": profile.to_json(),
    }
    if palette is not None:
        extra["construction"]["profile"]["palette"] = palette.name
    return ConstructionResult(
        tree=replace(fragment, root=root, extra=extra),
        steps=expander.reports,
        palette=palette or profile.skills,
    )
