"""py_trees: build a py_trees tree from ours, tick it with stub behaviours, print it.

BehaviorTree.CPP and py_trees differ in one place that matters: py_trees composites take an
explicit ``memory`` flag. BehaviorTree.CPP's Sequence and Fallback resume at a RUNNING child
(``memory=True``); the Reactive variants re-tick from the first child (``memory=False``). Node
types py_trees lacks get the nearest equivalent (table in docs/formats.md); the mapping is the
same one the portable BehaviorTree.CPP export uses for custom controls, and loops and delays are
bounded the same way as in BehaviorTree.CPP (``localbt.formats.tick_ready``), so both engines
give the same trace on the trees localbt generates (``localbt.formats.ticking.tick``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from localbt.errors import ExportError, shown
from localbt.formats import StubTrace, TickLimits, TickResult, check_visits, tick_ready, tick_root
from localbt.tree import (
    BUILTIN_CONTROLS,
    CONDITION,
    Category,
    Node,
    TaskTree,
    portable_control,
    validate,
)

if TYPE_CHECKING:  # pragma: no cover
    import py_trees

_MEMORY_SEQUENCES = {"Sequence": True, "SequenceWithMemory": True, "AsyncSequence": True,
                     "ReactiveSequence": False}
_MEMORY_SELECTORS = {"Fallback": True, "AsyncFallback": True, "ReactiveFallback": False,
                     "ManualSelector": True}

#: BehaviorTree.CPP built-in leaves: their fixed result (they are not stubs, so not traced).
_BUILTIN_RESULTS = {
    "AlwaysSuccess": "SUCCESS", "AlwaysFailure": "FAILURE", "SetBlackboard": "SUCCESS",
    "UnsetBlackboard": "SUCCESS", "Script": "SUCCESS", "Sleep": "SUCCESS",
    "ScriptCondition": "SUCCESS", "WasEntryUpdated": "SUCCESS",
}


def _int_port(node: Node, key: str, default: int) -> int:
    raw = node.port(key)
    try:
        return int(raw) if raw is not None else default
    except ValueError:
        return default


def to_pytrees(
    tree: TaskTree | Node,
    *,
    condition_status: str = "FAILURE",
    trace: list[tuple[str, str]] | None = None,
    behaviours: Mapping[str, Callable[[Node], Any]] | None = None,
    decide: Callable[[str, str], str] | None = None,
) -> py_trees.behaviour.Behaviour:
    """The py_trees tree of ``tree``; stub leaves append (name, status) to ``trace`` when ticked.

    ``behaviours`` maps a skill (leaf node ID, "Pick") to the user's factory: it receives the
    leaf (its ``name`` sentence and ``ports``, e.g. ``node.port("object")``) and returns a
    py_trees behaviour. Leaves whose ID is not in the mapping get stubs. ``decide(name,
    status)``: the status a stub returns instead of its fixed one (``localbt.formats.world``).
    """
    import py_trees
    from py_trees.common import Status

    root = tree.root if isinstance(tree, TaskTree) else tree
    validate(root)
    status_of = {"SUCCESS": Status.SUCCESS, "FAILURE": Status.FAILURE}
    cond = condition_status.upper()
    if cond not in status_of:
        raise ExportError(f"condition status {condition_status!r} is not SUCCESS or FAILURE")
    log = trace if trace is not None else []

    class Stub(py_trees.behaviour.Behaviour):  # type: ignore[misc]
        """A leaf that always returns one status and records each tick."""

        def __init__(self, name: str, result: str, traced: bool) -> None:
            super().__init__(name=name)
            self.result = result
            self.traced = traced

        def update(self) -> Status:
            result = self.result
            if self.traced and decide is not None:
                result = decide(self.name, result)
            if self.traced:
                log.append((self.name, result))
            return status_of[result]

    def build(node: Node) -> Any:
        name = node.name
        if node.is_leaf:
            ident = node.id or ""
            if behaviours and ident in behaviours:
                return behaviours[ident](node)
            if ident in _BUILTIN_RESULTS:
                return Stub(name, _BUILTIN_RESULTS[ident], traced=False)
            return Stub(name, cond if node.type == CONDITION else "SUCCESS", traced=True)
        kids = [build(c) for c in node.children]
        if node.kind is Category.DECORATOR:
            return _decorator(py_trees, node, kids[0])
        type_ = node.type if node.type in BUILTIN_CONTROLS else portable_control(node.type)
        if type_ in _MEMORY_SEQUENCES:
            memory = _MEMORY_SEQUENCES[type_]
            return py_trees.composites.Sequence(name, memory=memory, children=kids)
        if type_ in _MEMORY_SELECTORS:
            memory = _MEMORY_SELECTORS[type_]
            return py_trees.composites.Selector(name, memory=memory, children=kids)
        if type_ in ("Parallel", "ParallelAll"):
            need = _int_port(node, "success_count", -1) if type_ == "Parallel" else -1
            policy = (py_trees.common.ParallelPolicy.SuccessOnOne() if need == 1
                      else py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True))
            return py_trees.composites.Parallel(name, policy=policy, children=kids)
        if type_ in ("IfThenElse", "WhileDoElse"):
            # if c then a else b  ~  Selector[Sequence[c, a], b]
            memory = type_ == "IfThenElse"
            branch = py_trees.composites.Sequence(f"{name}/then", memory=memory, children=kids[:2])
            return py_trees.composites.Selector(name, memory=memory, children=[branch, *kids[2:]])
        # SwitchN with no variable set runs its default case, the last child.
        return py_trees.composites.Selector(name, memory=True, children=kids[-1:])

    return build(root)


def _decorator(py_trees: Any, node: Node, child: Any) -> Any:
    d = py_trees.decorators
    name = node.name
    t = node.type
    if t == "Inverter":
        return d.Inverter(name, child)
    if t == "ForceSuccess":
        return d.FailureIsSuccess(name, child)
    if t == "ForceFailure":
        return d.SuccessIsFailure(name, child)
    if t == "KeepRunningUntilFailure":
        return d.SuccessIsRunning(name, child)
    if t == "Repeat":
        return d.Repeat(name, child, num_success=_int_port(node, "num_cycles", 1))
    if t == "RetryUntilSuccessful":
        return d.Retry(name, child, num_failures=_int_port(node, "num_attempts", 1))
    if t == "Timeout":
        return d.Timeout(name, child, duration=_int_port(node, "msec", 60000) / 1000.0)
    return d.PassThrough(name, child)


def run_stubs(
    tree: TaskTree,
    condition_status: str,
    limits: TickLimits,
    *,
    decide: Callable[[str, str], str] | None = None,
) -> TickResult:
    """Tick the py_trees build of ``tree`` until it stops RUNNING (see ``formats.ticking.tick``)."""
    import py_trees

    ready = tick_ready(tree.root, limits.loop_limit)
    check_visits(ready, limits, shown(tree.task))
    trace = StubTrace(limits)
    root = to_pytrees(ready, condition_status=condition_status, trace=trace, decide=decide)
    engine = py_trees.trees.BehaviourTree(root)

    def tick_once() -> str:
        engine.tick()
        return root.status.name

    status, ticks = tick_root(
        tick_once,
        trace,
        limits,
        idle="INVALID",
        halt=lambda: root.stop(py_trees.common.Status.INVALID),
    )
    return TickResult("pytrees", status, trace, ticks, status != "RUNNING")


def ascii(tree: TaskTree | Node, *, unicode: bool = False) -> str:
    """py_trees' own text drawing of the tree.

    ``unicode=True`` asks for py_trees' unicode symbols, which py_trees gives only where the
    console can show them (ASCII otherwise).
    """
    import py_trees

    root = to_pytrees(tree)
    text = py_trees.display.unicode_tree(root) if unicode else py_trees.display.ascii_tree(root)
    return text if text.endswith("\n") else text + "\n"


