"""Measures that need more than the tree: the robot's verbs (grounding) and BehaviorTree.CPP.

They are kept apart from the pure form measures (``localbt.evaluation.measures``), which the
best-of-k selector imports, so that choosing a candidate never loads construction or formats.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from localbt.construction.grounding import ground_step, is_primitive
from localbt.errors import LocalBTError
from localbt.formats.ticking import tick
from localbt.tree import Node, TaskTree, step_texts

if TYPE_CHECKING:
    from localbt.construction.capabilities import RobotProfile


def primitive_rate(
    tree: Node | TaskTree,
    profile: RobotProfile | None = None,
    *,
    judge: Callable[[str], bool] | None = None,
) -> float:
    """Share of Actions whose verb the robot can do directly (paper 3.2).

    ``judge(step_text) -> bool`` is the seam: by default it is the grounding
    (``localbt.construction.grounding.ground_step`` + ``is_primitive`` against ``profile``, the
    default profile when ``None``).
    """
    steps = step_texts(tree)
    if not steps:
        return 0.0
    if judge is None:
        judge = primitive_judge(profile)
    return sum(1 for s in steps if judge(s)) / len(steps)


def primitive_judge(profile: RobotProfile | None = None) -> Callable[[str], bool]:
    """The default ``judge`` of ``primitive_rate``: ground the step, test its verb."""

    def judge(step: str) -> bool:
        ok, _score = is_primitive(ground_step(step).verb, profile)
        return bool(ok)

    return judge


def btcpp_tick_ok(tree: TaskTree) -> bool:
    """True when real BehaviorTree.CPP loads the exported XML and a tick ends in SUCCESS.

    Leaves are stubs (actions succeed, conditions fail so every Fallback falls through to its
    action); any load or tick error (missing bindings included) counts as not OK.
    """
    try:
        result = tick(tree, engine="btcpp")
    except LocalBTError:
        return False
    return str(result.status).upper().endswith("SUCCESS")
