"""Skill palettes: loading (YAML, JSON, TreeNodesModel XML, bad files), binding steps to skills
with ports, deterministic decomposition (no decoder call), export and ticking with only the
palette registered, in BehaviorTree.CPP and py_trees."""

from __future__ import annotations

import json
from pathlib import Path

import py_trees
import pytest

from localbt.cli import main
from localbt.construction.capabilities import load_profile
from localbt.construction.construct import construct
from localbt.construction.grounding import ground_step
from localbt.construction.palette import default_palette, load_palette
from localbt.construction.skills import (
    bind_action,
    bind_condition,
    decompose,
    sensing_condition,
    unbound_steps,
)
from localbt.errors import ExportError, FormatError
from localbt.formats import ticking
from localbt.formats.btcpp_write import to_xml
from localbt.formats.pytrees import to_pytrees
from localbt.formats.treejson import dumps, loads
from localbt.llm.fake import FakeDecoder
from localbt.tree import ACTION, CONDITION, SEQUENCE, TaskTree, action, leaves, three_layer, walk

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SOURCE = TaskTree("Wheel assembly", three_layer("Wheel assembly", [["Pick the wheel"]]), id="w")


# --- loading ----------------------------------------------------------------------------------


def test_default_palette_is_the_papers_primitives_with_ports() -> None:
    p = default_palette()
    # The paper's seven primitives, and Wait for "Wait until the toast pops up".
    assert [s.id for s in p.actions] == [
        "Pick",
        "Drop",
        "Place",
        "Move",
        "Push",
        "Pull",
        "Rotate",
        "Wait",
    ]
    assert [s.id for s in p.conditions] == ["IsAt", "IsHolding", "Check"]
    assert p.skill("Place").port_names == ("object", "target")
    assert len(p.skills) <= 12
    for verb in ("attach", "connect", "insert", "remove", "wipe", "pour", "stir", "tighten"):
        assert p.decomposition(verb), verb


def test_yaml_json_and_example_palettes_load(tmp_path: Path) -> None:
    data = {
        "name": "arm",
        "skills": [
            {"id": "Grab", "verbs": ["grab"], "ports": ["object"]},
            {"id": "IsHeld", "kind": "Condition", "ports": [{"name": "object", "direction": "in"}]},
        ],
        "decompositions": {"fetch": ["Grab"]},
    }
    f = tmp_path / "arm.json"
    f.write_text(json.dumps(data))
    p = load_palette(f)
    assert p.name == "arm" and p.skill("Grab").kind == ACTION and p.decomposition("fetch")
    assert load_profile(f).verbs == ("grab",)
    mobile = load_palette(EXAMPLES / "palette-mobile-manipulator.yaml")
    assert mobile.skill("NavigateTo").port_names == ("goal",)
    assert load_palette(EXAMPLES / "palette-kitchen.yaml").skill("Pour") is not None


def test_treenodesmodel_xml_is_a_palette() -> None:
    p = load_palette(EXAMPLES / "palette-treenodesmodel.xml")
    assert [s.id for s in p.skills] == ["Pick", "Place", "MoveArm", "IsHolding"]
    arm = p.skill("MoveArm")
    assert arm.verbs == ("move",)
    assert [(q.name, q.direction) for q in arm.ports] == [
        ("object", "in"),
        ("target", "in"),
        ("reached", "out"),
    ]
    assert arm.ports[0].description == "what to move"
    assert p.skill("Place").ports[1].default == "tray"  # BehaviorTree.CPP's default="..."
    assert load_profile(EXAMPLES / "palette-treenodesmodel.xml").verbs == ("pick", "place", "move")


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("a.yaml", "skills: [{id: Pick, kind: Gadget}]", "field 'skills[0].kind'"),
        ("b.yaml", "skills: [{id: 'not an id'}]", "field 'skills[0].id'"),
        (
            "c.yaml",
            "skills: [{id: P, ports: [{name: x, direction: sideways}]}]",
            "field 'skills[0].ports[0].direction'",
        ),
        (
            "d.yaml",
            "skills: [{id: P}]\ndecompositions: {attach: [Nope]}",
            "field 'decompositions.attach'",
        ),
        ("e.yaml", "skills: []", "field 'skills'"),
        ("f.yaml", "skills: [{id: P, phrase: 'Do {x}'}]", "field 'skills[0].phrase'"),
        ("g.json", "{bad json", "invalid JSON"),
        ("h.xml", "<root><TreeNodesModel><Action/></TreeNodesModel></root>", "has no ID"),
        ("i.xml", "<root><BehaviorTree ID='x'/></root>", "no <TreeNodesModel>"),
        (
            "j.xml",
            "<root><TreeNodesModel><Action ID='A'><port/></Action></TreeNodesModel></root>",
            "is not a port",
        ),
    ],
)
def test_bad_palette_files_give_one_line_naming_file_and_field(
    tmp_path: Path, name: str, text: str, message: str
) -> None:
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(FormatError) as err:
        load_palette(f)
    assert str(f) in str(err.value) and message in str(err.value)
    assert "\n" not in str(err.value)


# --- binding and decomposition --------------------------------------------------------------


def test_primitive_steps_bind_to_skills_with_ports() -> None:
    p = default_palette()
    cases = {
        "Pick up the CPU fan": ("Pick", (("object", "CPU fan"),)),
        "Place the CPU on the motherboard": (
            "Place",
            (("object", "CPU"), ("target", "motherboard")),
        ),
        "Move robot arm to desired location": (
            "Move",
            (("object", "robot arm"), ("target", "desired location")),
        ),
    }
    for step, (skill, ports) in cases.items():
        node = bind_action(action(step), ground_step(step), p)
        assert (node.id, node.skill, node.ports, node.name) == (skill, skill, ports, step)
    unbound = bind_action(action("Inspect the case"), ground_step("Inspect the case"), p)
    assert unbound.skill is None and unbound.id is None


def test_decomposition_works_over_the_steps_own_object_and_target() -> None:
    kids = decompose(ground_step("Attach the CPU fan to the motherboard"), default_palette())
    assert kids is not None
    assert [(k.id, dict(k.ports)) for k in kids] == [
        ("Pick", {"object": "CPU fan"}),
        ("Move", {"object": "CPU fan", "target": "motherboard"}),
        ("Place", {"object": "CPU fan", "target": "motherboard"}),
        ("Push", {"object": "CPU fan"}),
    ]
    assert kids[0].name == "Pick up the CPU fan"
    # No target: the skills that need one are left out, never filled with another part.
    secure = decompose(ground_step("Secure the CPU"), default_palette())
    assert secure is not None and [(k.id, dict(k.ports)) for k in secure] == [
        ("Push", {"object": "CPU"})
    ]


def _parts(step: str) -> list[tuple[str, dict[str, str]]]:
    kids = decompose(ground_step(step), default_palette())
    assert kids is not None, step
    return [(k.id or "", dict(k.ports)) for k in kids]


def test_the_tool_of_a_step_is_what_its_parts_handle() -> None:
    # The surface is never picked up, pushed or pulled: the cloth is ("Pick up the floor" was
    # what the LLM expansion wrote).
    assert _parts("Wipe the floor in the kitchen") == [
        ("Pick", {"object": "cloth"}),
        ("Move", {"object": "cloth", "target": "floor"}),
        ("Push", {"object": "cloth"}),
        ("Pull", {"object": "cloth"}),
        ("Drop", {"object": "cloth"}),
    ]
    assert _parts("Scrub the pan with a steel sponge")[0] == ("Pick", {"object": "steel sponge"})
    assert _parts("Secure the RAM with screws") == [
        ("Push", {"object": "RAM"}),
        ("Pick", {"object": "screws"}),
        ("Move", {"object": "screws", "target": "RAM"}),
        ("Rotate", {"object": "screws"}),
    ]
    assert _parts("Tighten the bolts using a wrench")[-1] == ("Rotate", {"object": "wrench"})
    assert _parts("Tighten the bolts") == [("Rotate", {"object": "bolts"})]
    assert _parts("Stir the soup until smooth")[:2] == [
        ("Pick", {"object": "spoon"}),
        ("Move", {"object": "spoon", "target": "soup"}),
    ]


@pytest.mark.parametrize(
    ("part", "message"),
    [
        ("Move(object=tool", "is not 'Skill' or 'Skill(port=role, ...)'"),
        ("Move(speed=tool)", "'speed' is not a port of Move"),
        ("Move(object=hammer)", "'hammer' is not a role (object, target, tool)"),
        ("Grab(object=tool)", "names 'Grab', which is not a skill"),
    ],
)
def test_bad_decomposition_parts_name_the_field(tmp_path: Path, part: str, message: str) -> None:
    f = tmp_path / "arm.yaml"
    f.write_text(
        "skills: [{id: Move, ports: [{name: object}, {name: target}]}]\n"
        f'decompositions: {{wipe: ["{part}"]}}\n'
    )
    with pytest.raises(FormatError) as err:
        load_palette(f)
    assert f"{f}: field 'decompositions.wipe'" in str(err.value) and message in str(err.value)


def test_conditions_bind_to_palette_conditions() -> None:
    g = ground_step("Move robot arm to desired location")
    node = bind_condition("if reaches desired location", g, default_palette())
    assert node.type == CONDITION and node.id == "IsAt"
    assert dict(node.ports) == {"object": "robot arm", "target": "desired location"}
    g2 = ground_step("Tighten the screws for stability")
    other = bind_condition("if stable", g2, default_palette())
    assert other.id == "Check" and dict(other.ports) == {"object": "screws", "state": "stable"}


def _construct_one_phase(task: str, steps: list[str]):  # type: ignore[no-untyped-def]
    """The default construction of a one-phase fragment, with a decoder that has no answer."""
    dec = FakeDecoder([])
    res = construct(TaskTree(task, three_layer(task, [steps])), source=SOURCE, decoder=dec)
    return res, dec


@pytest.mark.encoder
def test_construction_decomposes_without_calling_the_decoder() -> None:
    res, dec = _construct_one_phase(
        "Desktop assembly",
        [
            "Pick up the CPU fan",
            "Attach the CPU fan to the motherboard",
            "Move robot arm to desired location",
        ],
    )
    assert dec.calls == []
    ways = {r.step: r.way for r in res.steps}
    assert ways["Attach the CPU fan to the motherboard"] == "decomposed"
    assert ways["Pick up the CPU fan"] == "primitive"
    phase = res.tree.root.children[0]
    assert phase.children[1].type == SEQUENCE
    leaf_ids = [n.id for n in leaves(res.tree.root)]
    assert leaf_ids == ["Pick", "Pick", "Move", "Place", "Push", "IsAt", "Move"]
    assert all(n.ports for n in leaves(res.tree.root))
    assert res.summary()["decomposed"] == 1
    # tree.json /2 records skill and args; it reads back to the same tree; /1 still reads.
    text = dumps(res.tree)
    doc = json.loads(text)
    assert doc["format"] == "localbt.tree/2"
    first = doc["root"]["children"][0]["children"][0]
    assert first == {
        "type": "Action",
        "name": "Pick up the CPU fan",
        "skill": "Pick",
        "args": {"object": "CPU fan"},
    }
    assert loads(text) == res.tree
    assert json.loads(dumps(SOURCE))["format"] == "localbt.tree/1"

    # Export: palette nodes with ports, TreeNodesModel from the palette.
    xml = to_xml(res.tree)
    assert '<Pick name="Pick up the CPU fan" object="CPU fan"/>' in xml
    assert '<input_port name="target" default="its place">where to place it</input_port>' in xml
    assert "AttachTheCPUFan" not in xml

    # Real BehaviorTree.CPP with only the palette registered.
    result = ticking.tick(res.tree, engine="btcpp", palette=default_palette())
    assert result.status == "SUCCESS"
    assert [name for name, _ in result.trace][:2] == ["Pick up the CPU fan", "Pick up the CPU fan"]

    # py_trees with the user's behaviours for the palette's skills.
    seen: list[tuple[str, str | None]] = []

    class Skill(py_trees.behaviour.Behaviour):  # type: ignore[misc]
        def __init__(self, node) -> None:  # type: ignore[no-untyped-def]
            super().__init__(name=node.name)
            self.node = node

        def update(self) -> py_trees.common.Status:
            seen.append((self.node.id, self.node.port("object")))
            return py_trees.common.Status.SUCCESS

    mapping = {s.id: Skill for s in default_palette().skills}
    root = to_pytrees(res.tree, behaviours=mapping)
    py_trees.trees.BehaviourTree(root).tick()
    assert root.status == py_trees.common.Status.SUCCESS
    assert seen[:3] == [("Pick", "CPU fan"), ("Pick", "CPU fan"), ("Move", "CPU fan")]


def test_a_step_no_skill_covers_is_refused_by_the_palette_and_listed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tree = TaskTree("T", three_layer("T", [["Inspect the case"]]))
    root = tree.root
    with pytest.raises(ExportError, match="Node not recognized: InspectTheCase"):
        ticking.tick(tree, engine="btcpp", palette=default_palette())
    assert unbound_steps(root, default_palette()) == ["root/Phase 1/Step 1: Inspect the case"]
    f = tmp_path / "t.json"
    f.write_text(dumps(tree))
    pal = EXAMPLES / "palette-kitchen.yaml"
    assert main(["validate", str(f), "--profile", str(pal)]) == 0
    assert capsys.readouterr().out.splitlines()[1:] == [
        "1 leaf/leaves not covered by palette 'kitchen':",
        "  root/Phase 1/Step 1: Inspect the case",
    ]
    assert main(["tick", str(f), "--engine", "btcpp", "--profile", str(pal)]) != 0
    err = capsys.readouterr().err
    assert "Node not recognized" in err and len(err.strip().splitlines()) == 1


def test_every_leaf_of_a_bound_tree_is_a_palette_node() -> None:
    g = ground_step("Connect the RAM to the motherboard")
    kids = decompose(g, default_palette()) or []
    tree = TaskTree("T", three_layer("T", [[k.name for k in kids]]))
    ids = {s.id for s in default_palette().skills}
    bound = [
        bind_action(n, ground_step(n.name), default_palette())
        for _, n in walk(tree.root)
        if n.type == ACTION
    ]
    assert all(n.id in ids for n in bound)


def test_the_object_keeps_its_of_phrase_and_the_target_may_follow_it() -> None:
    p = default_palette()
    cases = {
        "Place two slices of butter on the board": (
            "Place",
            (("object", "two slices of butter"), ("target", "board")),
        ),
        "Place the box with the packing paper in the box": (
            "Place",
            (("object", "box"), ("target", "box")),
        ),
        "Press down on the seat": ("Push", (("object", "seat"),)),
    }
    for step, (skill, ports) in cases.items():
        node = bind_action(action(step), ground_step(step), p)
        assert (node.skill, node.ports) == (skill, ports), step


def test_waiting_steps_and_adverb_targets_bind_to_palette_skills() -> None:
    pal = default_palette()
    cases = {
        "Wait until the toast pops up": ("Wait", (("until", "the toast pops up"),)),
        "Wait for the kettle to boil": ("Wait", (("until", "the kettle to boil"),)),
        "Move the chairs aside": ("Move", (("object", "chairs"), ("target", "aside"))),
        # A port with a default takes it when the step has no value for it.
        "Place the cover bolts": ("Place", (("object", "cover bolts"), ("target", "its place"))),
    }
    for step, (skill, ports) in cases.items():
        node = bind_action(action(step), ground_step(step), pal)
        assert (node.skill, node.ports) == (skill, ports), step


def test_port_defaults_load_and_are_checked(tmp_path: Path) -> None:
    f = tmp_path / "p.yaml"
    f.write_text("skills:\n  - id: Go\n    ports: [{name: goal, default: home}]\n")
    assert load_palette(f).skill("Go").ports[0].default == "home"
    f.write_text("skills:\n  - id: Go\n    ports: [{name: goal, direction: out, default: home}]\n")
    with pytest.raises(FormatError, match=r"p.yaml.*skills\[0\].ports\[0\].default"):
        load_palette(f)


@pytest.mark.encoder
def test_a_sensing_step_is_a_palette_condition_that_ticks() -> None:
    res, dec = _construct_one_phase(
        "Boil water",
        [
            "Pick up the kettle",
            "Check that the kettle is unplugged and cool",
            "Make sure the lid is closed",
        ],
    )
    assert dec.calls == []
    checks = res.tree.root.children[0].children[1:]
    assert [(n.type, n.skill, n.ports) for n in checks] == [
        (CONDITION, "Check", (("object", "kettle"), ("state", "the kettle is unplugged and cool"))),
        (CONDITION, "Check", (("object", "lid"), ("state", "the lid is closed"))),
    ]
    assert {r.step: r.way for r in res.steps}["Make sure the lid is closed"] == "primitive"
    fish = sensing_condition(ground_step("Check that the fish swim normally"), default_palette())
    assert fish is not None and fish.ports == (
        ("object", "fish"),
        ("state", "the fish swim normally"),
    )
    # A failed check stops the procedure, as on the robot; with the checks passing it completes.
    failed = ticking.tick(res.tree, engine="btcpp", palette=default_palette())
    assert failed.status == "FAILURE"
    assert [name for name, _ in failed.trace][-1] == "Check that the kettle is unplugged and cool"
    passed = ticking.tick(
        res.tree, engine="btcpp", palette=default_palette(), condition_status="SUCCESS"
    )
    assert passed.status == "SUCCESS"
