"""A stateful stub run (``localbt tick --world``): the stubs honour the skills' declared semantics.

The plain stub run answers SUCCESS for every Action, so a Place with nothing in the gripper
passes. Here each leaf asks one shared :class:`localbt.construction.semantics.World`: an Action
whose ``requires`` do not hold FAILS (and says which fact was missing), one that runs applies
its ``effects``; a Condition that reads facts answers from the world. Neutral leaves keep the
plain run's answers, except that a neutral Condition outside a Fallback's guard succeeds (a
check the procedure expects to pass), so a tree that makes physical sense ticks to SUCCESS.
When a Fallback's Action succeeds (a leaf outside the Fallback ticks next), its guarding
Conditions hold, as the checker assumes (``localbt.construction.plan_check``). Works in both engines through their ``decide`` hook.

Ports that name a blackboard entry (``{screws_pick_location}``) follow BehaviorTree.CPP's data
flow: an Action that succeeds writes its ``out`` ports' entries, and a leaf that reads an entry
nothing has written FAILS (in BehaviorTree.CPP its ``getInput`` would), so a put-back Place
whose Pick does not write the location is caught here.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

from localbt.construction.palette import Palette, Skill
from localbt.construction.plan_check import is_fallback, port_values, semantic_skill, shown_node
from localbt.construction.semantics import Fact, World
from localbt.formats import TickResult
from localbt.formats.ticking import tick
from localbt.tree import CONDITION, Category, Node, TaskTree, child_segment


@dataclass(frozen=True)
class WorldRun:
    """The tick, with the original step names in its trace, and the Actions that failed."""

    result: TickResult
    failures: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        return [*self.result.lines(), *(f"world: {f}" for f in self.failures)]


#: A port value that names a blackboard entry, as BehaviorTree.CPP reads it: ``{key}``.
_ENTRY = re.compile(r"^\{([^{}]+)\}$")


def _entries(node: Node, skill: Skill | None) -> tuple[list[str], list[str]]:
    """The blackboard entries a leaf reads and those it writes (its ``out`` ports)."""
    outs = {p.name for p in skill.ports if p.direction == "out"} if skill is not None else set()
    reads: list[str] = []
    writes: list[str] = []
    for port, value in node.ports:
        m = _ENTRY.match(value.strip())
        if m is not None:
            (writes if port in outs else reads).append(m.group(1))
    return reads, writes


@dataclass
class _Leaf:
    node: Node
    path: str
    guards: int | None = None  # the Fallback (index) whose Action this Condition guards


@dataclass(frozen=True)
class _Guarded:
    """A Fallback's guard facts and the leaves of its guards and Action: once a leaf outside
    them ticks, the Action has succeeded and the facts hold."""

    facts: tuple[tuple[Fact, dict[str, str]], ...]
    inside: frozenset[str]


def _labelled(root: Node, leaves: dict[str, _Leaf]) -> Node:
    """``root`` with every leaf's name made unique (``name #k``), recorded in ``leaves``; the
    engines then tell two leaves of the same text apart."""

    def label(node: Node, path: str) -> Node:
        if node.is_leaf:
            name = f"{node.name} #{len(leaves) + 1}"
            leaves[name] = _Leaf(node, path)
            return replace(node, name=name)
        kids = [label(c, f"{path}/{child_segment(c, i)}") for i, c in enumerate(node.children, 1)]
        return node.with_children(kids)

    return label(root, "root")


def _leaf_names(node: Node) -> set[str]:
    out, stack = set(), [node]
    while stack:
        n = stack.pop()
        if n.is_leaf:
            out.add(n.name)
        stack.extend(n.children)
    return out


def _mark_guards(root: Node, leaves: dict[str, _Leaf], palette: Palette) -> list[_Guarded]:
    """The Conditions that guard a Fallback's Action (those before it; in a Fallback of
    Conditions only, all but the last), and what each Fallback makes true."""
    out: list[_Guarded] = []
    stack = [root]
    while stack:
        node = stack.pop()
        stack.extend(node.children)
        if node.is_leaf or node.kind is not Category.CONTROL or not is_fallback(node):
            continue
        kids = list(node.children)
        act = next((i for i, c in enumerate(kids) if c.type != CONDITION), len(kids) - 1)
        facts: list[tuple[Fact, dict[str, str]]] = []
        for child in kids[:act]:
            leaves[child.name].guards = len(out)
            skill = semantic_skill(child, palette)
            if skill is not None:
                values = port_values(child, skill)
                facts.extend((f, values) for f in skill.requires)
        inside = frozenset().union(*(_leaf_names(c) for c in kids[: act + 1]))
        out.append(_Guarded(tuple(facts), inside))
    return out


def world_tick(
    tree: TaskTree,
    *,
    engine: str,
    palette: Palette,
    condition_status: str = "FAILURE",
    max_ticks: int = 100,
) -> WorldRun:
    """Tick ``tree`` in ``engine`` against stubs that honour ``palette``'s semantics.
    ``condition_status``: what a neutral Condition guarding a Fallback answers."""
    leaves: dict[str, _Leaf] = {}
    root = _labelled(tree.root, leaves)
    fallbacks = _mark_guards(root, leaves, palette)
    world = World(palette.capacity)
    board: set[str] = set()  # the blackboard entries written so far
    failures: list[str] = []
    pending: dict[int, _Guarded] = {}  # Fallbacks whose Action is running

    def settle(name: str) -> None:
        """A leaf outside a running Fallback ticks: that Fallback's Action succeeded."""
        for k in [k for k, g in pending.items() if name not in g.inside]:
            for fact, values in pending.pop(k).facts:
                world.apply(fact, values)

    def decide(name: str, default: str) -> str:
        leaf = leaves.get(name)
        if leaf is None:
            return default
        settle(name)
        skill = semantic_skill(leaf.node, palette)
        if leaf.node.type == CONDITION:
            if skill is None:
                said = condition_status if leaf.guards is not None else "SUCCESS"
            else:
                values = port_values(leaf.node, skill)
                holds = all(world.holds(f, values) for f in skill.requires)
                said = "SUCCESS" if holds else "FAILURE"
            if leaf.guards is not None and said == "FAILURE":
                pending[leaf.guards] = fallbacks[leaf.guards]
            elif leaf.guards is not None:  # a guard holds: the Fallback succeeds without acting
                pending.pop(leaf.guards, None)
            return said
        reads, writes = _entries(leaf.node, palette.skill(leaf.node.skill or leaf.node.id or ""))
        unwritten = [k for k in reads if k not in board]
        if unwritten:
            failures.append(
                f"{leaf.path}: {shown_node(leaf.node, skill)} failed: reads the blackboard "
                f"entry {{{unwritten[0]}}}, which no node has written"
            )
            return "FAILURE"
        if skill is not None:
            values = port_values(leaf.node, skill)
            missing = [f for f in skill.requires if not world.holds(f, values)]
            if missing:
                failures.append(
                    f"{leaf.path}: {shown_node(leaf.node, skill)} failed: needs "
                    f"{world.describe(missing[0], values)}"
                )
                return "FAILURE"
            for fact in skill.effects:
                world.apply(fact, values)
        board.update(writes)  # the Action succeeded: its output ports are written
        return "SUCCESS"

    ran = tick(
        TaskTree(tree.task, root),
        engine=engine,
        condition_status=condition_status,
        max_ticks=max_ticks,
        decide=decide,
    )
    trace = [(leaves[n].node.name if n in leaves else n, s) for n, s in ran.trace]
    return WorldRun(replace(ran, trace=trace), failures)
