"""BehaviorTree.CPP XML: v4 export, v3/v4 import, safety, byte-stable round trips, ticking.

Every XML exported here is loaded into the real BehaviorTree.CPP (behaviortreepy).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from typing import Any

import pytest
from btcpp_helpers import load_in_btcpp, needs_portable
from hypothesis import given, settings
from tree_strategies import XML_TEXT, task_trees

from localbt.errors import ExportError, ValidationError, XMLImportError
from localbt.formats import TickResult, btcpp_read, ticking, treejson
from localbt.formats.btcpp_nodes import assign_ids, derive_id
from localbt.formats.btcpp_read import from_xml
from localbt.formats.btcpp_write import to_xml
from localbt.tree import (
    ACTION,
    Category,
    Node,
    TaskTree,
    action,
    condition,
    fallback,
    sequence,
    three_layer,
    walk,
)

DESK = TaskTree(
    "Desktop assembly",
    sequence("Desktop assembly", [
        sequence("Phase 1", [
            action("Place the desktop on a flat surface"),
            fallback("Reach", [condition("if reaches desired location"),
                               action("Move robot arm to desired location")]),
        ]),
        sequence("Phase 2", [action("Pick the screw"), action("Insert the screw"),
                             action("Pick the screw")]),
    ]),
)


def tick(tree: TaskTree, **options: Any) -> TickResult:
    """A stub run in the real BehaviorTree.CPP, the engine these tests are about."""
    return ticking.tick(tree, engine="btcpp", **options)


def _models(xml: str) -> dict[str, str]:
    doc = ET.fromstring(xml)
    return {d.get("ID"): d.tag for d in doc.find("TreeNodesModel") or []}


# --- export ---------------------------------------------------------------------------------


def test_v4_export_layout_and_model() -> None:
    xml = to_xml(DESK)
    doc = ET.fromstring(xml)
    assert doc.tag == "root" and doc.get("BTCPP_format") == "4"
    assert doc.get("main_tree_to_execute") == "DesktopAssembly"
    assert [t.get("ID") for t in doc.findall("BehaviorTree")] == ["DesktopAssembly"]
    assert _models(xml) == {
        "PlaceTheDesktopOnAFlatSurface": "Action", "MoveRobotArmToDesiredLocation": "Action",
        "PickTheScrew": "Action", "InsertTheScrew": "Action",
        "IfReachesDesiredLocation": "Condition",
    }
    leaves = [e for e in doc.iter() if e.tag in _models(xml) and e.get("name")]
    assert [e.get("name") for e in leaves][:2] == [
        "Place the desktop on a flat surface", "if reaches desired location"
    ]
    assert xml.endswith("</root>\n")
    assert load_in_btcpp(xml) == "SUCCESS"
    assert load_in_btcpp(xml, condition="SUCCESS") == "SUCCESS"


def test_export_is_deterministic_and_escapes_text() -> None:
    tree = TaskTree("T", sequence("T", [action('Say "hi" & <wave>\nthen\tstop')]))
    xml = to_xml(tree)
    assert xml == to_xml(tree)
    assert 'name="Say &quot;hi&quot; &amp; &lt;wave&gt;&#10;then&#9;stop"' in xml
    assert from_xml(xml).root.children[0].name == 'Say "hi" & <wave>\nthen\tstop'
    assert load_in_btcpp(xml) == "SUCCESS"


@pytest.mark.parametrize(
    ("text", "ident"),
    [
        ("Put car at a conveyor", "PutCarAtAConveyor"),
        ("Align wheel with wheel-hub (M8)", "AlignWheelWithWheelHubM8"),
        ("Café crème öffnen", "CafeCremeOffnen"),
        ("3 screws in", "N3ScrewsIn"),
        ("!!!", "Node"),
        ("ComputePathToPose", "ComputePathToPose"),
    ],
)
def test_derive_id(text: str, ident: str) -> None:
    assert derive_id(text) == ident


@given(XML_TEXT)
def test_derive_id_is_idempotent_and_valid(text: str) -> None:
    ident = derive_id(text)
    assert ident.isascii() and ident.replace("_", "").isalnum() and not ident[0].isdigit()
    assert derive_id(ident) == ident


def test_ids_are_unique_per_text_and_avoid_builtins() -> None:
    root = sequence("T", [
        action("Pick the cup"), action("pick the cup"), action("Pick the cup"),
        condition("Pick the cup"), action("Delay"), action("Pick-the cup"),
        action("Explicit", id="PickTheCup_2"),
    ])
    ids = assign_ids(root)
    assert ids[("Action", "Pick the cup")] == "PickTheCup"
    assert ids[("Action", "pick the cup")] == "PickTheCup_3"  # _2 is taken explicitly
    assert ids[("Condition", "Pick the cup")] == "PickTheCup_4"
    assert ids[("Action", "Delay")] == "Delay_2"  # Delay is a built-in decorator
    assert len(set(ids.values())) == len(ids)
    xml = to_xml(TaskTree("T", root))
    assert load_in_btcpp(xml) == "FAILURE"  # the Condition fails, so the Sequence does


def test_conflicting_explicit_ids_are_refused() -> None:
    root = sequence("T", [action("a", id="Same"), condition("b", id="Same")])
    # Refused by validate (which to_xml runs first), so that validate and export agree.
    with pytest.raises(ValidationError, match="'Same' is used both as Action and as Condition"):
        to_xml(TaskTree("T", root))


# --- import ---------------------------------------------------------------------------------

V3 = """<?xml version="1.0"?>
<!-- a v3 file as Groot 1 writes them -->
<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <SequenceStar name="main">
      <Action ID="Approach" target="{goal}"/>
      <!-- inline comment -->
      <SubTree ID="Grasp" obj="{goal}" force="5"/>
      <RetryUntilSuccesful num_attempts="3">
        <Condition ID="IsGrasped"/>
      </RetryUntilSuccesful>
      <Parallel threshold="2">
        <Action ID="Wave"/><Action ID="Speak" text="hello"/><Action ID="Blink"/>
      </Parallel>
      <Decorator ID="RateController" hz="2"><Action ID="Wave"/></Decorator>
    </SequenceStar>
  </BehaviorTree>
  <BehaviorTree ID="Grasp">
    <Sequence>
      <Action ID="OpenGripper" width="{obj}"/>
      <CloseGripper force="{force}" keep="{private}"/>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <Action ID="Approach"><input_port name="target"/></Action>
    <Condition ID="IsGrasped"/>
    <Decorator ID="RateController"><input_port name="hz"/></Decorator>
  </TreeNodesModel>
</root>
"""


def test_v3_import() -> None:
    tree = from_xml(V3, source="v3.xml")
    root = tree.root
    assert tree.task == "main"
    assert root.type == "SequenceWithMemory"  # v3 SequenceStar
    approach, grasp, retry, parallel, rate = root.children
    assert approach == Node("Action", "Approach", (), "Approach", (("target", "{goal}"),))
    # The SubTree is inlined, its ports remapped onto the parent's blackboard.
    assert grasp.type == "Sequence"
    assert grasp.children[0].ports == (("width", "{goal}"),)
    assert grasp.children[1].ports == (("force", "5"), ("keep", "{private}"))
    assert retry.type == "RetryUntilSuccessful"
    assert retry.children[0].type == "Condition"
    assert parallel.ports == (("success_count", "2"), ("failure_count", "2"))
    assert rate.type == "RateController" and rate.category is Category.DECORATOR
    xml = to_xml(tree, portable=True)
    assert load_in_btcpp(xml, tick=False) == "LOADED"
    failing = tick(tree)  # the condition fails three times under RetryUntilSuccessful
    assert failing.status == "FAILURE"
    assert [n for n, _ in failing.trace] == [
        "Approach", "OpenGripper", "CloseGripper", "IsGrasped", "IsGrasped", "IsGrasped"]
    assert tick(tree, condition_status="SUCCESS").status == "SUCCESS"


def test_v4_import_with_model_and_tag_form_leaves() -> None:
    v4 = """<root BTCPP_format="4" main_tree_to_execute="Patrol">
      <BehaviorTree ID="Patrol">
        <ReactiveFallback name="patrol">
          <BatteryOK/>
          <GoTo goal="{dock}" _skipIf="busy"/>
        </ReactiveFallback>
      </BehaviorTree>
      <TreeNodesModel><Condition ID="BatteryOK"/><Action ID="GoTo"/></TreeNodesModel>
    </root>"""
    tree = from_xml(v4)
    ok, go = tree.root.children
    assert ok.type == "Condition" and ok.id == "BatteryOK"
    assert go.ports == (("goal", "{dock}"), ("_skipIf", "busy"))


def test_leaf_kind_without_a_model_follows_the_name() -> None:
    tree = from_xml('<root main_tree_to_execute="M"><BehaviorTree ID="M"><Sequence>'
                    "<IsDoorOpen/><GoalUpdated/><OpenDoor/></Sequence></BehaviorTree></root>")
    assert [c.type for c in tree.root.children] == ["Condition", "Condition", "Action"]


def test_subtree_cycle_is_refused() -> None:
    xml = """<root main_tree_to_execute="A">
      <BehaviorTree ID="A"><Sequence><SubTree ID="B"/></Sequence></BehaviorTree>
      <BehaviorTree ID="B"><Sequence><Action ID="x"/><SubTree ID="A"/></Sequence></BehaviorTree>
    </root>"""
    with pytest.raises(XMLImportError, match=r"c.xml:3:\d+: SubTree cycle A -> B -> A"):
        from_xml(xml, source="c.xml")


def test_subtree_fan_out_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(btcpp_read, "MAX_NODES", 5000)
    body = "".join(f'<BehaviorTree ID="T{i}"><Sequence>' + f'<SubTree ID="T{i + 1}"/>' * 10
                   + "</Sequence></BehaviorTree>" for i in range(8))
    xml = f'<root main_tree_to_execute="T0">{body}<BehaviorTree ID="T8"><A/></BehaviorTree></root>'
    with pytest.raises(XMLImportError, match="more than 5000 nodes"):
        from_xml(xml)


@pytest.mark.parametrize(
    ("xml", "needle"),
    [
        ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>'
         '<root><BehaviorTree ID="M"><A n="&b;"/></BehaviorTree></root>', "refused: the document"
         " contains a DOCTYPE"),
        ('<!DOCTYPE root SYSTEM "http://example.com/x.dtd"><root/>', "refused"),
        ('<root><BehaviorTree ID="M"><A n="&ext;"/></BehaviorTree></root>', "not well-formed"),
        ("<root><BehaviorTree ID='M'><Sequence></BehaviorTree></root>", "x.xml:1:40: not well"),
        ("<tree/>", "document element is <tree>, not <root>"),
        ('<root BTCPP_format="5"/>', "BTCPP_format='5' is not 3 or 4"),
        ("<root/>", "no <BehaviorTree>"),
        ('<root><BehaviorTree ID="A"><X/></BehaviorTree><BehaviorTree ID="B"><Y/></BehaviorTree>'
         "</root>", "2 trees, no main_tree_to_execute and 2 uncalled trees: choose one with "
         "--tree (A, B)"),
        ('<root><BehaviorTree ID="M"><Sequence><Action ID="a"><B/></Action></Sequence>'
         "</BehaviorTree></root>", "'a' is a Action (a leaf) but has 1 children"),
        ('<root><BehaviorTree ID="M"><A/><B/></BehaviorTree></root>', "exactly one root node"),
        ('<root><Foo/><BehaviorTree ID="M"><A/></BehaviorTree></root>', "unexpected <Foo>"),
        ("<root><BehaviorTree ID='M'>" + "<Inverter>" * 300 + "<A/>" + "</Inverter>" * 300
         + "</BehaviorTree></root>", "nested deeper than 258"),
        ("<root>" + " " * (9 * 1024 * 1024) + "</root>", "exceeds the"),
    ],
)
def test_untrusted_xml_is_refused_clearly(xml: str, needle: str) -> None:
    with pytest.raises(XMLImportError) as info:
        from_xml(xml, source="x.xml")
    message = str(info.value)
    assert needle in message
    assert message.startswith("x.xml")
    assert "\n" not in message


# --- round trips ----------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(task_trees())
def test_export_import_export_is_byte_stable(tree: TaskTree) -> None:
    xml = to_xml(tree)
    assert to_xml(from_xml(xml)) == xml
    portable = to_xml(tree, portable=True)
    back = from_xml(portable)
    assert to_xml(back, portable=True) == portable
    assert to_xml(back) == xml  # the portable file reads back to the same tree
    assert load_in_btcpp(portable, tick=False) == "LOADED"
    # The faithful file loads into a stock factory exactly when nothing in it needs the robot.
    try:
        load_in_btcpp(xml, tick=False)
        refused = False
    except RuntimeError:
        refused = True
    assert refused == needs_portable(tree.root)


@settings(max_examples=40, deadline=None)
@given(task_trees(imported=False))
def test_generated_trees_keep_their_structure_and_load(tree: TaskTree) -> None:
    xml = to_xml(tree)
    back = from_xml(xml)
    pairs = zip(walk(tree.root), walk(back.root), strict=True)
    assert all((a.type, a.name) == (b.type, b.name) for (_, a), (_, b) in pairs)
    assert load_in_btcpp(xml) in ("SUCCESS", "FAILURE")


def test_faithful_export_needs_the_robots_nodes_portable_does_not() -> None:
    """Why the portable mode exists: a stock factory refuses undeclared ports and custom nodes."""
    tree = from_xml(V3)
    faithful = to_xml(tree)
    with pytest.raises(RuntimeError, match="port with name"):
        load_in_btcpp(faithful, tick=False)
    portable = to_xml(tree, portable=True)
    assert 'Parallel success_count="2" failure_count="2"' in portable
    assert '_p.target="{goal}"' in portable
    assert load_in_btcpp(portable, tick=False) == "LOADED"


def test_portable_maps_custom_controls_and_keeps_the_type() -> None:
    root = Node("PipelineSequence", "Navigate", (
        Node("RecoveryNode", "RecoveryNode", (action("Go"), action("Clear")),
             ports=(("number_of_retries", "6"),)),
        Node("RoundRobin", "RR", (action("a"), action("b"))),
    ))
    xml = to_xml(TaskTree("nav", root), portable=True)
    assert '<Sequence name="Navigate" _localbt_type="PipelineSequence">' in xml
    assert '<Fallback _localbt_type="RecoveryNode" _p.number_of_retries="6">' in xml
    assert '<Fallback name="RR" _localbt_type="RoundRobin">' in xml
    back = from_xml(xml)
    assert back.root.children[0].type == "RecoveryNode"
    assert back.root.children[0].ports == (("number_of_retries", "6"),)
    assert load_in_btcpp(xml) == "SUCCESS"


# --- ticking --------------------------------------------------------------------------------


def test_tick_trace_with_failing_and_succeeding_conditions() -> None:
    failing = tick(DESK)
    assert failing.status == "SUCCESS" and failing.complete
    assert failing.trace == [
        ("Place the desktop on a flat surface", "SUCCESS"),
        ("if reaches desired location", "FAILURE"),
        ("Move robot arm to desired location", "SUCCESS"),
        ("Pick the screw", "SUCCESS"), ("Insert the screw", "SUCCESS"),
        ("Pick the screw", "SUCCESS"),
    ]
    passing = tick(DESK, condition_status="SUCCESS")
    assert ("Move robot arm to desired location", "SUCCESS") not in passing.trace
    assert len(passing.trace) == 5


def test_tick_of_a_failing_sequence_stops_at_the_condition() -> None:
    tree = TaskTree("T", three_layer("T", [["a", "b"]]).with_children(
        [sequence("P", [condition("is ready"), action("go")])]))
    result = tick(tree)
    assert result.status == "FAILURE"
    assert result.trace == [("is ready", "FAILURE")]


def test_tick_bounds_trees_that_keep_running() -> None:
    root = Node("KeepRunningUntilFailure", "forever", (action("patrol"),))
    result = tick(TaskTree("T", root), max_ticks=7)
    assert result.status == "RUNNING" and not result.complete and result.ticks == 7
    assert result.trace == [("patrol", "SUCCESS")] * 7
    loop = Node("Repeat", "r", (action("step"),), ports=(("num_cycles", "-1"),))
    bounded = tick(TaskTree("T", loop), loop_limit=4)
    assert bounded.status == "SUCCESS" and len(bounded.trace) == 4


def test_tick_refuses_a_bad_condition_status() -> None:
    with pytest.raises(ExportError, match="'MAYBE' is not SUCCESS or FAILURE"):
        tick(DESK, condition_status="MAYBE")


@pytest.mark.parametrize("status", ["SUCCESS", "FAILURE"])
def test_inverter_and_force_nodes_tick_in_the_engine(status: str) -> None:
    root = sequence("T", [
        Node("Inverter", "not", (condition("is blocked"),)),
        Node("ForceSuccess", "try", (fallback("F", [condition("is open"), action("open")]),)),
    ])
    result = tick(TaskTree("T", root), condition_status=status)
    assert result.status == ("SUCCESS" if status == "FAILURE" else "FAILURE")


def test_portable_stand_ins_for_ports_read_at_creation() -> None:
    root = sequence("T", [
        Node("Repeat", "Repeat", (action("step"),), ports=(("num_cycles", "{n}"),)),
        Node("Timeout", "Timeout", (action("wait"),), ports=(("msec", ""),)),
        Node("Parallel", "Parallel", (action("a"), action("b")),
             ports=(("success_count", "{k}"),)),
    ])
    tree = TaskTree("T", root)
    portable = to_xml(tree, portable=True)
    assert '<Repeat num_cycles="1" _p.num_cycles="{n}">' in portable
    assert '<Timeout msec="60000" _p.msec="">' in portable
    assert '<Parallel _p.success_count="{k}">' in portable
    assert load_in_btcpp(portable) == "SUCCESS"
    assert from_xml(portable).root == from_xml(to_xml(tree)).root
    assert [n.ports for n in from_xml(portable).root.children] == [n.ports for n in root.children]


@pytest.mark.parametrize(
    ("xml", "note", "check"),
    [
        ('<root main_tree_to_execute="M"><BehaviorTree ID="M"></BehaviorTree></root>',
         "BehaviorTree 'M' is empty: imported as AlwaysSuccess",
         lambda t: t.root.id == "AlwaysSuccess"),
        ('<root main_tree_to_execute="M"><BehaviorTree ID="M"><ForceSuccess/></BehaviorTree>'
         "</root>", "ForceSuccess has no child: AlwaysSuccess added",
         lambda t: t.root.children[0].id == "AlwaysSuccess"),
        ('<root main_tree_to_execute="M"><BehaviorTree ID="M"><Inverter><A/><B/></Inverter>'
         "</BehaviorTree></root>", "decorator Inverter has 2 children: wrapped in a Sequence",
         lambda t: t.root.children[0].type == "Sequence"),
        ('<root main_tree_to_execute="M"><BehaviourTree ID="M"><A/></BehaviourTree></root>',
         "<BehaviourTree> read as <BehaviorTree>", lambda t: t.root.id == "A"),
        ('<root main_tree_to_execute="MainTree"><BehaviorTree ID="Top"><SubTree ID="Sub"/>'
         '</BehaviorTree><BehaviorTree ID="Sub"><A/></BehaviorTree></root>',
         "main_tree_to_execute='MainTree' names no BehaviorTree: ran 'Top'",
         lambda t: t.root.id == "A"),
        ('<root main_tree_to_execute="M"><include path="sub.xml"/><BehaviorTree ID="M">'
         '<Sequence><SubTree ID="Sub" goal="{g}"/></Sequence></BehaviorTree></root>',
         "SubTree 'Sub' is not defined in this file; the file includes sub.xml: kept as an Action",
         lambda t: t.root.children[0] == Node("Action", "Sub", (), "Sub", (("goal", "{g}"),))),
    ],
)
def test_real_world_breakage_is_repaired_and_noted(
    xml: str, note: str, check: Callable[[TaskTree], bool]
) -> None:
    tree = from_xml(xml)
    notes = tree.extra["import_notes"]
    assert any(note in n for n in notes), notes
    assert check(tree)
    assert load_in_btcpp(to_xml(tree, portable=True)) in ("SUCCESS", "FAILURE")


@pytest.mark.parametrize(
    ("node", "message"),
    [
        (Node(ACTION, "Move", (), "move to"), "root/Step 1: node ID 'move to' holds ' '"),
        (Node(ACTION, "Spin", (), "nav2.Spin"), "node ID 'nav2.Spin' holds '.'"),
        (Node(ACTION, "Go", (), "Go", (("goal.x", "1"),)), "port name 'goal.x' holds '.'"),
        (Node("My:Control", "c", (Node(ACTION, "a"), Node(ACTION, "b")), category=Category.CONTROL),
         "root: node type 'My:Control' holds ':'"),
    ],
)
def test_export_refuses_what_btcpp_forbids_in_ids(node: Node, message: str) -> None:
    root = node if not node.is_leaf else Node("Sequence", "Task", (node,))
    with pytest.raises(ExportError, match="which BehaviorTree.CPP forbids in IDs and port names") as info:
        to_xml(TaskTree("Task", root))
    assert message in str(info.value)
    # Generated IDs never hold one: derived from any text, they load.
    generated = TaskTree("T", Node("Sequence", "T", (Node(ACTION, "move to. the:shelf / now?"),)))
    assert load_in_btcpp(to_xml(generated)) == "SUCCESS"


def test_subtrees_kept_on_export_load_in_btcpp() -> None:
    tree = from_xml(V3, source="v3.xml")
    grasp = tree.root.children[1]
    assert grasp.extra == {"subtree": "Grasp"}  # the boundary is remembered, also in JSON
    assert treejson.loads(treejson.dumps(tree)) == tree
    kept = to_xml(tree, subtrees="keep")
    doc = ET.fromstring(kept)
    assert [t.get("ID") for t in doc.findall("BehaviorTree")] == ["Main", "Grasp"]
    (call,) = doc.iter("SubTree")
    assert call.attrib == {"ID": "Grasp", "_autoremap": "true"}
    # The inlined ports already name the parent's keys: the block reads the same blackboard.
    assert [c.attrib for c in doc.findall("BehaviorTree")[1][0]] == [
        {"width": "{goal}"}, {"force": "5", "keep": "{private}"}]
    assert from_xml(kept) == tree and to_xml(from_xml(kept), subtrees="keep") == kept
    assert to_xml(tree) == to_xml(from_xml(kept))  # inlining is still the default
    portable = to_xml(tree, portable=True, subtrees="keep")
    for status in ("FAILURE", "SUCCESS"):
        assert load_in_btcpp(portable, condition=status, subtrees=True) == status


def test_subtree_calls_share_a_block_unless_their_ports_differ() -> None:
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main"><Sequence>
        <SubTree ID="Go" target="{a}"/><SubTree ID="Go" target="{a}"/><SubTree ID="Go" target="{b}"/>
      </Sequence></BehaviorTree>
      <BehaviorTree ID="Go"><Sequence><Walk to="{target}"/><Stop/></Sequence></BehaviorTree>
    </root>"""
    kept = to_xml(from_xml(xml), subtrees="keep", portable=True)
    doc = ET.fromstring(kept)
    assert [t.get("ID") for t in doc.findall("BehaviorTree")] == ["Main", "Go", "Go_2"]
    assert [c.get("ID") for c in doc.iter("SubTree")] == ["Go", "Go", "Go_2"]
    assert load_in_btcpp(kept, subtrees=True) == "SUCCESS"
    assert from_xml(kept).root.children[2].children[0].ports == (("to", "{b}"),)
