"""Stub runs in the real BehaviorTree.CPP (``behaviortreepy``), one engine of ``formats.ticking``.

The tree is exported portable (``btcpp_write``), so a stock factory with only stub leaves and
stub decorators registered loads it. The stubs declare no ports (behaviortreepy registers
simple nodes only), so skill arguments travel as ``_p.<port>`` attributes in that file.
"""

from __future__ import annotations

from collections.abc import Callable

from localbt.construction.palette import Palette
from localbt.errors import ExportError, shown
from localbt.formats import StubTrace, TickLimits, TickResult, check_visits, tick_ready, tick_root
from localbt.formats.btcpp_nodes import BUILTIN_LEAVES, assign_ids, is_custom
from localbt.formats.btcpp_write import to_xml
from localbt.tree import CONDITION, Category, TaskTree, walk


def _first_line(exc: RuntimeError) -> str:
    """BehaviorTree.CPP's reason, without the multi-line detail it sometimes appends."""
    return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__


def run_stubs(
    tree: TaskTree,
    condition_status: str,
    limits: TickLimits,
    *,
    palette: Palette | None = None,
    decide: Callable[[str, str], str] | None = None,
) -> TickResult:
    """Load ``tree`` (portable v4 XML) into BehaviorTree.CPP with stub leaves and tick it.

    Actions succeed, Conditions return ``condition_status``, custom decorators pass their
    child's status through (see :func:`localbt.formats.ticking.tick`). With ``palette``, only
    the palette's skills are registered: a leaf no skill covers is refused, as on the robot.
    ``decide(name, status)``: the status a leaf returns instead of its fixed one (the stateful
    world of ``localbt.formats.world``).
    """
    status_name = condition_status.upper()
    if status_name not in ("SUCCESS", "FAILURE"):
        raise ExportError(f"condition status {condition_status!r} is not SUCCESS or FAILURE")
    try:
        import behaviortreepy as bt
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise ExportError(
            f"BehaviorTree.CPP bindings (behaviortreepy) missing: {exc};"
            " pip install 'localbt[btcpp]'"
        ) from None

    ready = TaskTree(task=tree.task, root=tick_ready(tree.root, limits.loop_limit))
    check_visits(ready.root, limits, shown(tree.task))
    xml = to_xml(ready, portable=True, palette=palette)
    ids = assign_ids(ready.root)
    trace = StubTrace(limits)
    factory = bt.BehaviorTreeFactory()
    cond = bt.NodeStatus.SUCCESS if status_name == "SUCCESS" else bt.NodeStatus.FAILURE
    registered: set[str] = set()

    def leaf_stub(status: object, label: str):  # type: ignore[no-untyped-def]
        def fn(node):  # type: ignore[no-untyped-def]
            if decide is not None:
                said = decide(node.name(), label)
                trace.append((node.name(), said))
                return bt.NodeStatus.SUCCESS if said == "SUCCESS" else bt.NodeStatus.FAILURE
            trace.append((node.name(), label))
            return status

        return fn

    def decorator_stub(child_status, node):  # type: ignore[no-untyped-def]
        return child_status

    for skill in palette.skills if palette is not None else ():
        registered.add(skill.id)
        if skill.kind == CONDITION:
            factory.register_simple_condition(skill.id, leaf_stub(cond, status_name))
        else:
            factory.register_simple_action(skill.id, leaf_stub(bt.NodeStatus.SUCCESS, "SUCCESS"))
    for _, node in walk(ready.root):
        if node.is_leaf and palette is not None:
            continue
        if node.is_leaf:
            ident = node.id if node.id is not None else ids[(node.type, node.name)]
            if ident in BUILTIN_LEAVES or ident in registered:
                continue
            registered.add(ident)
            if node.type == CONDITION:
                factory.register_simple_condition(ident, leaf_stub(cond, status_name))
            else:
                factory.register_simple_action(ident, leaf_stub(bt.NodeStatus.SUCCESS, "SUCCESS"))
        elif is_custom(node) and node.kind is Category.DECORATOR and node.type not in registered:
            registered.add(node.type)
            factory.register_simple_decorator(node.type, decorator_stub)
    try:
        engine_tree = factory.create_tree_from_text(xml)
    except RuntimeError as exc:
        raise ExportError(
            f"BehaviorTree.CPP refused the tree {tree.task!r}: {_first_line(exc)}"
        ) from None
    try:
        status, ticks = tick_root(
            lambda: engine_tree.tick_once().name,
            trace,
            limits,
            idle="IDLE",
            halt=engine_tree.halt_tree,
            pause=lambda: engine_tree.sleep(0),
        )
    except RuntimeError as exc:
        raise ExportError(
            f"BehaviorTree.CPP failed while ticking {tree.task!r}: {_first_line(exc)}"
        ) from None
    return TickResult("btcpp", status, trace, ticks, status != "RUNNING")
