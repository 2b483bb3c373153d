"""Constructed trees run: exported XML loads in the real BehaviorTree.CPP (behaviortreepy) and
ticks to SUCCESS with stub leaves, Conditions answering FAILURE so every Fallback falls through
to its Action; py_trees likewise. Fragments are real knowledge-base trees."""

from __future__ import annotations

import pytest

from localbt.construction.construct import construct
from localbt.formats.btcpp_write import to_xml
from localbt.formats.ticking import tick
from localbt.kb.store import load_kb
from localbt.llm.fake import FakeDecoder
from localbt.tree import CONDITION, FALLBACK, SEQUENCE, TaskTree, leaves, three_layer, walk

pytestmark = pytest.mark.encoder

FRAGMENT = TaskTree(
    "Desktop assembly",
    three_layer(
        "Desktop assembly",
        [
            ["Place desktop case on table", "Move robot arm to desired location"],
            ["Install CPU", "Install RAM", "Tighten clamps for stability"],
            ["Connect all cables and peripherals", "Power on the device"],
        ],
    ),
)


def _respond(prompt: str) -> str:
    """Answers every expansion with primitive steps, one of them with extra specification."""
    target = prompt.rsplit("Target Task: ", 1)[1].split(" in 1 phase", 1)[0]
    obj = target.split(" ", 1)[1] if " " in target else "part"
    return (
        f"Phase 1.\nStep 1. Pick the {obj};\nStep 2. Move the {obj} to the work area;\n"
        f"Step 3. Place the {obj}.\n"
    )


def _expected_trace(tree: TaskTree) -> list[tuple[str, str]]:
    return [(n.name, "FAILURE" if n.type == CONDITION else "SUCCESS") for n in leaves(tree.root)]


def _check_runs(tree: TaskTree) -> None:
    xml = to_xml(tree)
    assert "<Fallback" in xml and "BTCPP_format=\"4\"" in xml
    bt = tick(tree, engine="btcpp", condition_status="FAILURE")
    assert bt.status == "SUCCESS" and bt.complete
    py = tick(tree, engine="pytrees", condition_status="FAILURE")
    assert py.status == "SUCCESS"
    expected = _expected_trace(tree)
    assert [s for _, s in bt.trace] == [s for _, s in expected]
    assert [s for _, s in py.trace] == [s for _, s in expected]
    assert len(bt.trace) == len(expected)
    # With conditions answering SUCCESS every Fallback is skipped: no guarded Action runs.
    skip = tick(tree, engine="btcpp", condition_status="SUCCESS")
    # A guarded step may be a decomposed Sequence: all its leaves are skipped.
    falls = [(p, n) for p, n in walk(tree.root) if n.type == FALLBACK]
    outer = [n for p, n in falls if not any(p.startswith(q + "/") for q, _ in falls)]
    guarded = sum(len(leaves(n.children[1])) for n in outer)
    assert skip.status == "SUCCESS" and len(skip.trace) == len(expected) - guarded


@pytest.mark.parametrize("strategy", ["recursive", "verbs", "none"])
def test_constructed_desktop_tree_ticks_to_success(strategy: str, encoder) -> None:  # type: ignore[no-untyped-def]
    res = construct(FRAGMENT, source=FRAGMENT, decoder=FakeDecoder(_respond), strategy=strategy)
    tree = res.tree
    kinds = {n.type for _, n in walk(tree.root)}
    assert {FALLBACK, CONDITION}.issubset(kinds)
    if strategy != "none":
        assert any(n.type == SEQUENCE and n.name == "Install CPU" for _, n in walk(tree.root))
    _check_runs(tree)


@pytest.mark.parametrize("entry", ["wheel-assembly", "bathroom-cleaning", "bicycle-assembly"])
def test_constructed_kb_trees_tick_to_success(entry: str, encoder) -> None:  # type: ignore[no-untyped-def]
    kb = load_kb()
    src = kb.get(entry)
    frag = TaskTree(src.task, src.root)
    # A step with extra specification in every phase, so each tree has Fallbacks to fall through.
    root = frag.root.with_children(
        [p.with_children([*p.children, three_layer("x", [["Move the tool to the home position"]])
                          .children[0].children[0]]) for p in frag.root.children]
    )
    res = construct(TaskTree(src.task, root), source=src, decoder=FakeDecoder(_respond))
    _check_runs(res.tree)
