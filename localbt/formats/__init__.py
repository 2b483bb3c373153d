"""Every outside form of the tree model: JSON, BehaviorTree.CPP XML, py_trees, pictures.

Submodules import their heavy engines (py_trees, behaviortreepy) inside functions only; this
package itself only defines what the engines share: the result of a stub run, its limits, the
bounded tree both engines tick and the tick loop, so that both give the same trace.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sized
from dataclasses import dataclass, field

from localbt.errors import ExportError
from localbt.tree import Node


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


@dataclass(frozen=True)
class TickLimits:
    """How far a stub run goes: root ticks, loop iterations, recorded stub ticks, node visits
    inside one root tick (loops multiply: 16 nested ``Repeat`` would visit 3**16 nodes) and
    wall-clock seconds."""

    max_ticks: int = 100
    loop_limit: int = 3
    max_trace: int = 10_000
    max_visits: int = 1_000_000
    max_seconds: float = 30.0


class StubTrace(list[tuple[str, str]]):
    """The stubs' trace: records stop at ``max_trace`` or at the deadline, inside a tick too."""

    def __init__(self, limits: TickLimits) -> None:
        super().__init__()
        self.cap = limits.max_trace
        self.deadline = time.monotonic() + limits.max_seconds

    def append(self, item: tuple[str, str]) -> None:
        if len(self) < self.cap and time.monotonic() <= self.deadline:
            super().append(item)


def check_visits(root: Node, limits: TickLimits, label: str) -> None:
    """Refuse a tick-ready tree whose one root tick could visit more than ``max_visits`` nodes.

    The bound is static (a loop of n cycles visits its child n times), so it holds whatever
    the engine does inside a tick, where no callback can stop it.
    """
    cap = limits.max_visits
    done: dict[int, int] = {}
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:  # post-order without recursion
        node, expanded = stack.pop()
        if not expanded:
            stack.append((node, True))
            stack.extend((c, False) for c in node.children)
            continue
        inner = sum(done[id(c)] for c in node.children)
        key = _LOOP_PORTS.get(node.type)
        if key is not None:
            cycles = next((v for k, v in node.ports if k == key), "1")
            inner *= (
                max(1, int(cycles)) if cycles.strip().lstrip("-").isdigit() else limits.loop_limit
            )
        done[id(node)] = min(1 + inner, cap + 1)
    if done[id(root)] > cap:
        raise ExportError(
            f"tree {label}: one tick could visit more than {cap} nodes (loops nested inside loops): not ticked"
        )


#: Ports of built-in nodes that a stub run must be able to read without a real blackboard.
_LOOP_PORTS = {"Repeat": "num_cycles", "RetryUntilSuccessful": "num_attempts"}


def tick_ready(node: Node, loop_limit: int) -> Node:
    """The tree a stub run ticks: loops bounded, delays zero, unreadable timeouts made readable.

    A stub run checks that the engine accepts and runs the structure; waiting out a
    ``Delay delay_msec="3000"`` or looping ``Repeat num_cycles="-1"`` forever would check nothing.
    """
    ports = list(node.ports)
    if node.type in _LOOP_PORTS:
        key = _LOOP_PORTS[node.type]
        new = []
        for k, v in ports:
            if k == key:
                try:
                    n = int(v)
                    v = str(loop_limit if n < 0 or n > loop_limit else n)
                except ValueError:
                    v = str(loop_limit)
            new.append((k, v))
        ports = new
    elif node.type == "Delay":
        ports = [(k, "0" if k == "delay_msec" else v) for k, v in ports]
    elif node.type == "Timeout":
        ports = [(k, v if k != "msec" or v.strip().isdigit() else "60000") for k, v in ports]
    elif node.type == "Sleep":
        ports = [(k, "0" if k == "msec" else v) for k, v in ports]
    elif node.type == "Parallel":
        ports = [(k, v) for k, v in ports if v.strip().lstrip("-").isdigit()]
    children = tuple(tick_ready(c, loop_limit) for c in node.children)
    return Node(node.type, node.name, children, node.id, tuple(ports), node.category)


def tick_root(
    tick_once: Callable[[], str],
    trace: Sized,
    limits: TickLimits,
    *,
    idle: str,
    halt: Callable[[], object],
    pause: Callable[[], object] = lambda: None,
) -> tuple[str, int]:
    """Tick the root until it is no longer RUNNING or a limit is hit: (last status, root ticks).

    ``tick_once`` ticks the engine's root and names its status; ``trace`` is the list the stubs
    append to; ``idle`` is the engine's name for "not ticked yet". A tree still RUNNING at the end
    is halted; ``pause`` runs between two ticks.
    """
    ticks = 0
    status = idle
    deadline = time.monotonic() + limits.max_seconds
    try:
        while ticks < limits.max_ticks:
            status = tick_once()
            ticks += 1
            if status != "RUNNING" or len(trace) >= limits.max_trace or time.monotonic() > deadline:
                break
            pause()
    finally:
        if status == "RUNNING":
            halt()
    return status, ticks
