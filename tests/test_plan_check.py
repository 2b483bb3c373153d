"""Trees that make physical sense (issue 25): declared skill semantics, the success-path check,
repair, and the stateful stub world in BehaviorTree.CPP and py_trees."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from localbt.cli import main
from localbt.construction.palette import default_palette, load_palette
from localbt.construction.plan_check import check, repair, review
from localbt.errors import FormatError
from localbt.formats.dispatch import render_text
from localbt.formats.treejson import dumps, parse_tree, read_tree
from localbt.formats.world import world_tick
from localbt.tree import ACTION, CONDITION, Node, TaskTree, fallback, leaves, sequence

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
PALETTE = default_palette()
ENGINES = ("btcpp", "pytrees")


def leaf(skill: str, *values: str, kind: str = ACTION) -> Node:
    names = {
        "IsAt": ("object", "target"),
        "Place": ("object", "target"),
        "Move": ("object", "target"),
    }
    ports = tuple(zip(names.get(skill, ("object",)), values))
    return Node(kind, f"{skill} {' '.join(values)}", id=skill, skill=skill, ports=ports)


def cond(skill: str, *values: str) -> Node:
    return leaf(skill, *values, kind=CONDITION)


def skills(root: Node) -> list[str]:
    return [f"{n.id}({', '.join(v for _, v in n.ports)})" for n in leaves(root)]


#: The issue's "Pack online orders into shipping boxes", as make demo's tree.xml had it.
PACK = sequence(
    "Pack online orders into shipping boxes",
    [
        sequence(
            "Phase 1",
            [
                leaf("Pick", "shipping boxes"),
                leaf("Drop", "shipping boxes"),
                leaf("Place", "shipping boxes", "online orders"),
            ],
        ),
        sequence("Phase 2", [leaf("Pick", "tape"), leaf("Place", "lid", "box")]),
    ],
)


# --- the rules, one hand-built tree each -------------------------------------------------------


def test_place_with_nothing_held_gets_its_pick() -> None:
    (v,) = check(PACK.children[0], PALETTE)
    assert (v.path, v.node, v.missing) == (
        "root/Step 3",
        "Place(shipping boxes, online orders)",
        "holding(shipping boxes)",
    )
    fixed = repair(PACK.children[0], PALETTE)
    assert skills(fixed.root) == [
        "Pick(shipping boxes)",
        "Drop(shipping boxes)",
        "Pick(shipping boxes)",
        "Place(shipping boxes, online orders)",
    ]
    assert [c.change for c in fixed.changes] == ["inserted"] and not fixed.remaining
    assert fixed.root.children[2].name == "Pick up the shipping boxes"


def test_full_gripper_places_what_it_holds_first() -> None:
    (v,) = check(PACK.children[1], PALETTE)
    assert v.missing == "holding(lid)"
    fixed = repair(PACK.children[1], PALETTE)
    assert skills(fixed.root) == [
        "Pick(tape, {tape_pick_location})",
        "Place(tape, {tape_pick_location})",
        "Pick(lid)",
        "Place(lid, box)",
    ]
    assert fixed.root.children[1].name == "Put the tape back at the pick location"
    assert [(c.change, c.node, c.path) for c in fixed.changes] == [
        ("changed", "Pick(tape)", "root/Step 1"),
        ("inserted", "Place(tape, {tape_pick_location})", "root/Step 2"),
        ("inserted", "Pick(lid)", "root/Step 2"),
    ]
    assert check(fixed.root, PALETTE) == []


def test_put_back_reads_the_location_its_pick_writes() -> None:
    """The put-back's target is a blackboard entry the robot's Pick writes, not a phrase."""
    fixed = repair(PACK.children[1], PALETTE).root
    xml = render_text(TaskTree("t", fixed), "xml")
    assert '<Pick name="Pick tape" object="tape" pick_location="{tape_pick_location}"/>' in xml
    assert 'object="tape" target="{tape_pick_location}"/>' in xml
    assert '<output_port name="pick_location">' in xml
    unwritten = fixed.with_children([replace(fixed.children[0], ports=(("object", "tape"),))])
    unwritten = fixed.with_children([*unwritten.children, *fixed.children[1:]])
    for engine in ENGINES:
        assert world_tick(TaskTree("t", fixed), engine=engine, palette=PALETTE).failures == []
        run = world_tick(TaskTree("t", unwritten), engine=engine, palette=PALETTE)
        assert run.result.status == "FAILURE"
        assert run.failures == [
            "root/Step 2: Place(tape, {tape_pick_location}) failed: reads the blackboard entry "
            "{tape_pick_location}, which no node has written"
        ]


def test_an_inserted_pick_writes_the_location_of_its_own_put_back() -> None:
    root = sequence("s", [cond("IsHolding", "Coffee Cup"), leaf("Pick", "plate")])
    fixed = repair(root, PALETTE)
    assert skills(fixed.root) == [
        "Pick(Coffee Cup, {coffee_cup_pick_location})",
        "IsHolding(Coffee Cup)",
        "Place(Coffee Cup, {coffee_cup_pick_location})",
        "Pick(plate)",
    ]
    assert [c.change for c in fixed.changes] == ["inserted", "inserted"]  # no "changed"


def test_a_pick_that_already_writes_its_location_is_read_as_it_is() -> None:
    mine = replace(leaf("Pick", "fork"), ports=(("object", "fork"), ("pick_location", "{bin}")))
    fixed = repair(sequence("s", [mine, leaf("Pick", "knife")]), PALETTE)
    assert skills(fixed.root) == ["Pick(fork, {bin})", "Place(fork, {bin})", "Pick(knife)"]
    assert fixed.root.children[0] is mine and [c.change for c in fixed.changes] == ["inserted"]


def test_a_palette_whose_pick_writes_nothing_puts_back_at_the_default(tmp_path: Path) -> None:
    p = tmp_path / "p.yaml"
    p.write_text(
        "skills:\n"
        "  - {id: Pick, ports: [object], requires: [free], effects: [holding(object)]}\n"
        "  - id: Place\n"
        "    ports: [object, {name: target, default: tray}]\n"
        "    requires: [holding(object)]\n"
        "    effects: ['at(object, target)', 'not holding(object)']\n",
        "utf-8",
    )
    root = sequence("s", [leaf("Pick", "fork"), leaf("Pick", "knife")])
    fixed = repair(root, load_palette(p))
    assert skills(fixed.root) == ["Pick(fork)", "Place(fork, tray)", "Pick(knife)"]


def test_drop_of_nothing_is_removed_and_pick_of_what_is_held_too() -> None:
    root = sequence(
        "s",
        [
            leaf("Drop", "cup"),
            leaf("Pick", "cup"),
            leaf("Pick", "cup"),
            leaf("Place", "cup", "shelf"),
        ],
    )
    found = check(root, PALETTE)
    assert [(v.path, v.missing) for v in found] == [
        ("root/Step 1", "holding(cup)"),
        ("root/Step 3", "a free gripper (it holds cup)"),
    ]
    fixed = repair(root, PALETTE)
    assert skills(fixed.root) == ["Pick(cup)", "Place(cup, shelf)"]
    assert [(c.change, c.node, c.path) for c in fixed.changes] == [
        ("removed", "Drop(cup)", "root/Step 1"),
        ("removed", "Pick(cup)", "root/Step 3"),
    ]


def test_pick_into_a_full_gripper_and_capacity(tmp_path: Path) -> None:
    root = sequence("s", [leaf("Pick", "fork"), leaf("Pick", "knife")])
    (v,) = check(root, PALETTE)
    assert v.missing == "a free gripper (it holds fork)"
    assert skills(repair(root, PALETTE).root) == [
        "Pick(fork, {fork_pick_location})",
        "Place(fork, {fork_pick_location})",
        "Pick(knife)",
    ]
    two = tmp_path / "two.yaml"
    two.write_text(
        "capacity: 2\nskills:\n  - {id: Pick, ports: [object], requires: [free], "
        "effects: [holding(object)]}\n",
        "utf-8",
    )
    assert check(root, load_palette(two)) == []


def test_fallback_condition_holding_already_skips_its_action() -> None:
    root = sequence(
        "s", [leaf("Pick", "cup"), fallback("f", [cond("IsHolding", "cup"), leaf("Drop", "plate")])]
    )
    assert check(root, PALETTE) == []  # the Drop never runs: the cup is held
    assert repair(root, PALETTE).root is root


def test_fallback_action_makes_its_condition_true() -> None:
    guarded = fallback("f", [cond("IsHolding", "cup"), leaf("Pick", "cup")])
    root = sequence("s", [guarded, leaf("Place", "cup", "shelf")])
    assert check(root, PALETTE) == []
    # A guard the Action does not establish is assumed made true by it (its success).
    moved = fallback("g", [cond("IsAt", "arm", "table"), leaf("Push", "arm")])
    assert check(sequence("s", [moved, cond("IsAt", "arm", "table")]), PALETTE) == []


def test_a_guard_made_true_can_overfill_the_gripper_and_repair_empties_it() -> None:
    root = sequence(
        "s",
        [
            leaf("Pick", "paper"),
            fallback("f", [cond("IsHolding", "sneakers"), leaf("Move", "paper", "shoe")]),
            leaf("Pick", "insoles"),
        ],
    )
    (v,) = check(root, PALETTE)
    assert v.missing == "a free gripper (it holds paper, sneakers)"
    fixed = repair(root, PALETTE)
    assert skills(fixed.root)[-3:] == [
        "Place(paper, {paper_pick_location})",
        "Place(sneakers, its place)",  # held by a guard, not by a Pick: no location written
        "Pick(insoles)",
    ]
    assert fixed.remaining == () and check(fixed.root, PALETTE) == []
    for engine in ENGINES:
        run = world_tick(TaskTree("t", fixed.root), engine=engine, palette=PALETTE)
        assert run.result.status == "SUCCESS"


def test_fallback_of_conditions_only_needs_its_last() -> None:
    sensed = fallback(
        "f", [cond("IsAt", "lid", "jar"), Node(CONDITION, "Check the lid", id="Check")]
    )
    assert check(sequence("s", [sensed]), PALETTE) == []
    for engine in ENGINES:
        run = world_tick(TaskTree("t", sequence("s", [sensed])), engine=engine, palette=PALETTE)
        assert run.result.status == "SUCCESS"
    held = fallback("g", [cond("Check", "lid"), cond("IsHolding", "lid")])
    (v,) = check(held, PALETTE)
    assert v.missing == "holding(lid)"
    assert skills(repair(held, PALETTE).root) == ["Check(lid)", "Pick(lid)", "IsHolding(lid)"]


def test_guarded_drop_of_nothing_goes_with_its_guard() -> None:
    root = sequence(
        "s",
        [
            leaf("Pick", "cup"),
            fallback("f", [cond("Check", "plate"), leaf("Drop", "plate")]),
            leaf("Place", "cup", "tray"),
        ],
    )
    fixed = repair(root, PALETTE)
    assert [n.type for n in fixed.root.children] == [ACTION, ACTION]
    assert [c.change for c in fixed.changes] == ["removed"]


def test_condition_in_a_sequence_must_hold_and_is_achieved() -> None:
    root = sequence("s", [cond("IsAt", "cup", "shelf"), leaf("Push", "cup")])
    (v,) = check(root, PALETTE)
    assert (v.node, v.missing) == ("IsAt(cup, shelf)", "at(cup, shelf)")
    assert skills(repair(root, PALETTE).root) == [
        "Pick(cup)",
        "Place(cup, shelf)",
        "IsAt(cup, shelf)",
        "Push(cup)",
    ]


def test_decorator_child_gets_a_sequence_and_subtrees_are_followed() -> None:
    root = Node("Inverter", "inv", (leaf("Place", "cup", "shelf"),))
    fixed = repair(root, PALETTE)
    assert fixed.root.type == "Inverter" and fixed.root.children[0].type == "Sequence"
    xml = """<root BTCPP_format="4" main_tree_to_execute="Main">
      <BehaviorTree ID="Main"><Sequence><Pick object="cup"/><SubTree ID="Put"/></Sequence>
      </BehaviorTree>
      <BehaviorTree ID="Put"><Sequence><Drop object="cup"/><Place object="cup" target="tray"/>
      </Sequence></BehaviorTree></root>"""
    tree = parse_tree(xml, source="t.xml")
    (v,) = check(tree.root, PALETTE)
    assert v.node == "Place(cup, tray)" and v.path.startswith("root/")


def test_unknown_and_undeclared_skills_are_neutral() -> None:
    root = sequence(
        "s",
        [
            Node(ACTION, "Open the door", id="OpenDoor"),
            Node(ACTION, "Wave"),
            leaf("Push", "cup"),
            Node(CONDITION, "if ready"),
        ],
    )
    assert check(root, PALETTE) == []
    assert repair(root, PALETTE).root is root


# --- palettes: declared semantics, user palettes, overlays, errors ------------------------------


def test_default_palette_declares_the_issue_semantics() -> None:
    got = {
        s.id: ([str(f) for f in s.requires], [str(f) for f in s.effects])
        for s in PALETTE.skills
        if s.requires or s.effects
    }
    assert got["Pick"] == (["free"], ["holding(object)"])
    assert got["Place"] == (["holding(object)"], ["at(object, target)", "not holding(object)"])
    assert got["Drop"] == (["holding(object)"], ["not holding(object)"])
    assert got["IsHolding"] == (["holding(object)"], []) and got["IsAt"][0] == [
        "at(object, target)"
    ]
    assert PALETTE.capacity == 1


def test_user_palette_uses_its_own_semantics() -> None:
    kitchen = load_palette(EXAMPLES / "palette-kitchen.yaml")
    root = sequence(
        "serve",
        [
            leaf("Grasp", "pan"),
            Node(
                ACTION,
                "Place the pan",
                id="Place",
                skill="Place",
                ports=(("object", "pan"), ("target", "stove")),
            ),
            leaf("Release", "pan"),
            leaf("Release", "pan"),
        ],
    )
    found = check(root, kitchen)  # its Place keeps hold: only the second Release is wrong
    assert [(v.path, v.node) for v in found] == [("root/Step 4", "Release(pan)")]
    fixed = repair(root, kitchen)
    assert skills(fixed.root) == ["Grasp(pan)", "Place(pan, stove)", "Release(pan)"]
    needs = sequence("s", [leaf("Grasp", "cup"), leaf("Grasp", "lid")])
    assert skills(repair(needs, kitchen).root) == ["Grasp(cup)", "Release(cup)", "Grasp(lid)"]


def test_treenodesmodel_gets_semantics_from_an_overlay(tmp_path: Path) -> None:
    bare = load_palette(EXAMPLES / "palette-treenodesmodel.xml")
    assert all(not s.requires and not s.effects for s in bare.skills)
    pal = load_palette(EXAMPLES / "palette-treenodesmodel-semantics.yaml")
    assert [str(f) for f in pal.skill("Place").requires] == ["holding(object)"]
    root = sequence("s", [Node(ACTION, "put", id="Place", ports=(("object", "bolt"),))])
    assert skills(repair(root, pal).root) == ["Pick(bolt)", "Place(bolt)"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        f"treenodesmodel: {EXAMPLES / 'palette-treenodesmodel.xml'}\n"
        "semantics: {Fly: {effects: [free]}}\n",
        "utf-8",
    )
    with pytest.raises(FormatError, match=r"semantics.Fly.*not a skill"):
        load_palette(bad)


@pytest.mark.parametrize(
    "skill, message",
    [
        (
            "{id: Pick, ports: [object], requires: ['at(object, target)']}",
            r"'target' is not a port",
        ),
        (
            "{id: Pick, ports: [object], effects: [hold(object)]}",
            r"skills\[0\]\.effects\[0\].*'hold'",
        ),
        ("{id: Pick, ports: [object], effects: [at(object, object]}", r"quote a fact"),
        (
            "{id: IsIt, kind: Condition, ports: [object], effects: [holding(object)]}",
            r"for Actions",
        ),
    ],
)
def test_bad_semantics_name_the_field(tmp_path: Path, skill: str, message: str) -> None:
    p = tmp_path / "p.yaml"
    p.write_text(f"skills:\n  - {skill}\n", "utf-8")
    with pytest.raises(FormatError, match=message):
        load_palette(p)


# --- byte identity ------------------------------------------------------------------------------


def test_tree_without_violations_is_left_byte_identical() -> None:
    root = sequence(
        "s", [leaf("Pick", "cup"), leaf("Move", "cup", "shelf"), leaf("Place", "cup", "shelf")]
    )
    tree = TaskTree("t", root)
    fixed = repair(root, PALETTE)
    assert fixed.root is root and not fixed.changes
    assert dumps(TaskTree("t", fixed.root)) == dumps(tree)


GOLDEN_JOBS = sorted(p.name for p in GOLDEN.iterdir() if p.is_dir())
REGENERATE = "nice -n 19 .venv/bin/python -m tests.golden --write"


@pytest.mark.parametrize("job", GOLDEN_JOBS)
def test_golden_trees_read_back_and_get_plan_figures(job: str) -> None:
    text = (GOLDEN / job / "tree.json").read_text("utf-8")
    tree = read_tree(GOLDEN / job / "tree.json")
    assert render_text(tree, "json") == text
    plan = review(tree.root, PALETTE)
    with_plan = replace(tree, root=plan.root, extra={**tree.extra, "plan": plan.figures(PALETTE)})
    figures = json.loads(render_text(with_plan, "json"))["plan"]
    assert figures["after_repair"] == 0 and figures["violations"] == len(figures["found"])


@pytest.mark.parametrize("job", GOLDEN_JOBS)
def test_golden_trees_unchanged_by_repair(job: str) -> None:
    """THE ONE EXPECTED FAILURE until the golden batch is regenerated: repair by default
    changes a golden tree that has violations (tests/test_output_bytes.py, a model test, then
    differs in that job's tree.json and tree.xml; every tree.json also gains its "plan"
    figures). Regenerate with ``nice -n 19 .venv/bin/python -m tests.golden --write``."""
    tree = read_tree(GOLDEN / job / "tree.json")
    if "plan" in tree.extra:  # regenerated since: the golden tree is the repaired one
        assert check(tree.root, PALETTE) == []
        return
    plan = review(tree.root, PALETTE)
    changes = "; ".join(c.line() for c in plan.changes)
    assert not plan.changes, f"repair changes golden {job}: {changes}; run {REGENERATE}"


# --- the stateful world ---------------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_world_fails_the_raw_tree_where_it_cannot_run_and_the_repaired_one_succeeds(
    engine: str,
) -> None:
    raw = world_tick(TaskTree("pack", PACK), engine=engine, palette=PALETTE)
    assert raw.result.status == "FAILURE"
    assert raw.failures == [
        "root/Phase 1/Step 3: Place(shipping boxes, online orders) failed: "
        "needs holding(shipping boxes)"
    ]
    assert raw.result.trace[-1] == ("Place shipping boxes online orders", "FAILURE")
    fixed = world_tick(TaskTree("pack", repair(PACK, PALETTE).root), engine=engine, palette=PALETTE)
    assert fixed.result.status == "SUCCESS" and fixed.failures == []


def test_world_agrees_in_both_engines_with_fallbacks_and_checks() -> None:
    root = sequence(
        "s",
        [
            fallback("f", [cond("IsHolding", "cup"), leaf("Pick", "cup")]),
            Node(CONDITION, "Check the cup", id="Check", skill="Check", ports=(("object", "cup"),)),
            fallback("g", [cond("IsAt", "cup", "shelf"), leaf("Place", "cup", "shelf")]),
            cond("IsAt", "cup", "shelf"),
        ],
    )
    runs = [world_tick(TaskTree("t", root), engine=e, palette=PALETTE).result for e in ENGINES]
    assert {r.status for r in runs} == {"SUCCESS"}
    assert runs[0].trace == runs[1].trace
    assert [s for _, s in runs[0].trace] == [
        "FAILURE",
        "SUCCESS",
        "SUCCESS",
        "FAILURE",
        "SUCCESS",
        "SUCCESS",
    ]


# --- the command line -------------------------------------------------------------------------------


def test_validate_plan_and_tick_world_on_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "pack.json"
    path.write_text(dumps(TaskTree("pack", PACK)), "utf-8")
    assert main(["validate", str(path)]) == 0
    capsys.readouterr()
    assert main(["validate", "--plan", str(path)]) == 1
    out = capsys.readouterr().out
    assert "2 violation(s) of the semantics of palette 'default'" in out
    assert "root/Phase 2/Step 2: Place(lid, box) needs holding(lid)" in out
    assert main(["validate", "--plan", "--format", "json", str(path)]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is False and report["violations"][0]["missing"] == "holding(shipping boxes)"
    for engine in ENGINES:
        assert main(["tick", "--world", "--engine", engine, str(path)]) == 0
        out = capsys.readouterr().out
        assert "FAILURE after 1 tick" in out and "world: root/Phase 1/Step 3" in out
    fixed = tmp_path / "fixed.json"
    fixed.write_text(dumps(TaskTree("pack", repair(PACK, PALETTE).root)), "utf-8")
    assert main(["validate", "--plan", str(fixed)]) == 0
    assert "0 violation(s)" in capsys.readouterr().out
    assert main(["tick", "--world", "--format", "json", str(fixed)]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "SUCCESS"


# --- a generated tree -----------------------------------------------------------------------------

PACK_ANSWER = (
    "Phase 1.\nStep 1. Pick up the shipping boxes;\nStep 2. Drop the shipping boxes;\n"
    "Step 3. Place the shipping boxes on the online orders.\n"
    "Phase 2.\nStep 1. Place the lid on the box.\n"
)


@pytest.mark.parametrize("repaired", [True, False])
def test_generated_tree_is_repaired_and_says_so(encoder, repaired: bool) -> None:  # type: ignore[no-untyped-def]
    from localbt.batch.runner import plan_lines, render_job_files
    from localbt.llm.fake import FakeDecoder
    from localbt.pipeline import Pipeline

    pipe = Pipeline(decoder=FakeDecoder([PACK_ANSWER]))
    result = pipe.generate(
        "Pack online orders into shipping boxes",
        source="desktop-assembly",
        repair=None if repaired else False,
    )
    figures = json.loads(render_job_files(result)["tree.json"])["plan"]
    assert figures["violations"] == 2
    assert [v["missing"] for v in figures["found"]] == ["holding(shipping boxes)", "holding(lid)"]
    lines = plan_lines(result.plan)
    if repaired:
        assert figures["after_repair"] == 0
        assert [c["node"] for c in figures["changes"]] == ["Pick(shipping boxes)", "Pick(lid)"]
        assert lines[0].startswith("repair: inserted Pick(shipping boxes) before root/Phase 1/")
        assert check(result.tree.root, PALETTE) == []
        status = {world_tick(result.tree, engine=e, palette=PALETTE).result.status for e in ENGINES}
        assert status == {"SUCCESS"}
    else:
        assert figures["repair"] is False and figures["changes"] == []
        assert len(check(result.tree.root, PALETTE)) == 2 and len(lines) == 2
