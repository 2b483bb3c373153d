"""Stub runs: tick a tree in py_trees or in the real BehaviorTree.CPP, the same way in both.

This is what ``localbt tick --engine`` and the evaluation's load-and-tick check call; the
engines themselves are ``formats.pytrees`` and ``formats.btcpp_run``.
"""

from __future__ import annotations

from collections.abc import Callable

from localbt.construction.palette import Palette
from localbt.errors import ExportError
from localbt.formats import TickLimits, TickResult, btcpp_run, pytrees
from localbt.tree import TaskTree

_ENGINES: dict[str, Callable[..., TickResult]] = {
    "pytrees": pytrees.run_stubs,
    "btcpp": btcpp_run.run_stubs,
}

#: Engine names, the CLI's default first.
ENGINES: tuple[str, ...] = tuple(_ENGINES)


def tick(
    tree: TaskTree,
    *,
    engine: str,
    condition_status: str = "FAILURE",
    max_ticks: int = 100,
    loop_limit: int = 3,
    max_trace: int = 10_000,
    palette: Palette | None = None,
    decide: Callable[[str, str], str] | None = None,
) -> TickResult:
    """Tick ``tree`` with stub leaves in ``engine`` ("pytrees" or "btcpp") until it stops.

    Actions succeed, Conditions return ``condition_status``, custom decorators pass their
    child's status through. Root ticks stop when the tree is no longer RUNNING or after
    ``max_ticks`` or once ``max_trace`` stub ticks are recorded (a tree that keeps running,
    e.g. under ``KeepRunningUntilFailure``, is reported with ``complete=False``). Loops are
    bounded by ``loop_limit`` and delays set to zero (see :func:`localbt.formats.tick_ready`).
    ``palette`` (btcpp only): register only the palette's skills, as the robot's program would.
    ``decide(name, status)``: what a stub leaf returns instead (``localbt.formats.world``).
    """
    run = _ENGINES.get(engine)
    if run is None:
        raise ExportError(f"engine {engine!r} is not one of {', '.join(ENGINES)}")
    limits = TickLimits(max_ticks, loop_limit, max_trace)
    if palette is not None:
        if engine != "btcpp":
            raise ExportError(
                f"a palette registers nodes in BehaviorTree.CPP: use engine btcpp, not {engine}"
            )
        return btcpp_run.run_stubs(tree, condition_status, limits, palette=palette, decide=decide)
    return run(tree, condition_status, limits, decide=decide)
