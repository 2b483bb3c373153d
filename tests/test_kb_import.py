"""BehaviorTree.CPP import: deep trees become 3-layer Phase-Step sources, bad files are reported."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from localbt.errors import KBError
from localbt.kb.importer import import_paths, import_xml, slugify, summarize_phases
from localbt.kb.store import load_kb, save_entry
from localbt.tree import Node, action, condition, is_three_layer, phases_of, sequence, validate


def _btgenbot(path: Path, n: int) -> list[dict]:
    return json.loads(path.read_text(encoding="utf-8"))[:n]


def test_real_tree_becomes_a_usable_source(btgenbot_path: Path, tmp_path: Path) -> None:
    row = _btgenbot(btgenbot_path, 1)[0]
    entry = import_xml(row["output"], entry_id="nav-replan", source="bt_dataset.json[0]")
    assert is_three_layer(entry.root)
    steps = [s for p in phases_of(entry.root) for s in p]
    assert steps == ["Compute path to pose", "Follow path"]
    assert entry.task == "Navigate with replanning"
    assert entry.description and "replans the global path" in entry.description
    assert entry.extra["btcpp_xml"] == row["output"]
    save_entry(tmp_path, entry)
    loaded = load_kb(tmp_path).get("nav-replan")
    assert loaded.extra["btcpp_xml"] == row["output"]
    assert phases_of(loaded.root) == phases_of(entry.root)


def test_many_real_trees_import_and_validate(btgenbot_path: Path) -> None:
    done = 0
    for i, row in enumerate(_btgenbot(btgenbot_path, 120)):
        try:
            entry = import_xml(row["output"], entry_id=f"bt-{i}", source=f"row {i}")
        except Exception as exc:  # noqa: BLE001 - malformed rows exist in the data set
            assert "row" in str(exc)
            continue
        validate(entry.root)
        phases = phases_of(entry.root)
        assert 1 <= len(phases) <= 5 and all(1 <= len(p) <= 4 for p in phases)
        done += 1
    assert done >= 100


def test_summary_rules() -> None:
    leaves = [action(f"DoThing{i}") for i in range(6)]
    deep = Node("Repeat", "Repeat", (sequence("Main", [
        condition("IsReady"), action("StartUp"),
        sequence("Work", leaves),
        Node("Fallback", "Recover", (action("DoThing0"), action("CallHelp"))),
    ]),), ports=(("num_cycles", "3"),))
    phases = summarize_phases(deep)
    assert phases[0] == ["Check is ready", "Start up"]
    # 6 leaves split 3 + 3; the repeated DoThing0 is dropped and the lone "Call help" joins
    assert phases[1:] == [["Do thing0", "Do thing1", "Do thing2"],
                          ["Do thing3", "Do thing4", "Do thing5", "Call help"]]
    pairs = [sequence(f"S{i}", [action(f"A{i}x"), action(f"B{i}x")]) for i in range(8)]
    many = sequence("Main", pairs)
    rechunked = summarize_phases(many)
    assert len(rechunked) == 5 and sum(map(len, rechunked)) == 16
    assert max(map(len, rechunked)) - min(map(len, rechunked)) <= 1


def test_bad_files_are_reported_and_the_rest_imported(btgenbot_path: Path, tmp_path: Path) -> None:
    rows = _btgenbot(btgenbot_path, 3)
    src = tmp_path / "xml"
    src.mkdir()
    (src / "GoodOne.xml").write_text(rows[0]["output"], encoding="utf-8")
    (src / "good_two.xml").write_text(rows[1]["output"], encoding="utf-8")
    (src / "broken.xml").write_text("<root><BehaviorTree ID='x'><Sequence>", encoding="utf-8")
    (src / "empty-root.xml").write_text("<root BTCPP_format='4'/>", encoding="utf-8")
    report = import_paths([src, tmp_path / "missing.xml"], taken={"good-two"})
    assert [e.id for e in report.entries] == ["good-one"]
    reasons = dict(report.errors)
    assert set(reasons) == {str(src / "broken.xml"), str(src / "empty-root.xml"),
                            str(src / "good_two.xml"), str(tmp_path / "missing.xml")}
    assert "already taken" in reasons[str(src / "good_two.xml")]
    assert "no such file" in reasons[str(tmp_path / "missing.xml")]
    assert "BehaviorTree" in reasons[str(src / "empty-root.xml")]


def test_slugify_and_bad_id() -> None:
    assert slugify("Nav2_Replan v2") == "nav2-replan-v2"
    assert slugify("ComputePathToPose") == "compute-path-to-pose"
    with pytest.raises(KBError, match="slug"):
        import_xml("<root/>", entry_id="Bad Id")


def test_a_file_with_several_trees_imports_the_one_asked_for(tmp_path: Path) -> None:
    from localbt.kb.embedding import full_root

    xml = ('<root BTCPP_format="4"><BehaviorTree ID="Fetch"><Sequence><GoToShelf/><PickBox/>'
           '</Sequence></BehaviorTree><BehaviorTree ID="Deliver"><Sequence><GoToDock/><DropBox/>'
           "</Sequence></BehaviorTree></root>")
    (tmp_path / "two.xml").write_text(xml, encoding="utf-8")
    assert "choose one with --tree (Fetch, Deliver)" in import_paths([tmp_path]).errors[0][1]
    (entry,) = import_paths([tmp_path], tree="Deliver").entries
    assert [s for p in phases_of(entry.root) for s in p] == ["Go to dock", "Drop box"]
    assert entry.extra["btcpp_tree"] == "Deliver"
    assert [leaf.name for leaf in full_root(entry)[0].children] == ["GoToDock", "DropBox"]
    from localbt.cli import main

    kb = tmp_path / "kb"
    assert main(["kb", "import", str(tmp_path / "two.xml"), "--kb", str(kb), "--tree", "Fetch"]) == 0
    assert json.loads((kb / "two.json").read_text(encoding="utf-8"))["btcpp_tree"] == "Fetch"
