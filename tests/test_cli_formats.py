"""``localbt export``, ``tick`` and ``validate`` through ``localbt.cli.main`` and a real process."""

from __future__ import annotations

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from btcpp_helpers import load_in_btcpp

from localbt.cli import main
from localbt.formats.phasestep import parse
from localbt.formats.treejson import loads, write_tree
from localbt.tree import TaskTree, action, condition, fallback, sequence

REPO = Path(__file__).resolve().parents[1]

TREE = TaskTree("Desktop assembly", sequence("Desktop assembly", [
    sequence("Phase 1", [action("Place the desktop on a flat surface"),
                         fallback("Reach", [condition("if reaches desired location"),
                                            action("Move robot arm to desired location")])]),
    sequence("Phase 2", [action("Pick the screw")]),
]))

NAV2 = """<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <PipelineSequence name="NavigateWithReplanning">
      <RateController hz="1.0">
        <ComputePathToPose goal="{goal}" path="{path}" planner_id="GridBased"/>
      </RateController>
      <FollowPath path="{path}" controller_id="FollowPath"/>
    </PipelineSequence>
  </BehaviorTree>
</root>
"""


@pytest.fixture()
def files(tmp_path: Path) -> dict[str, Path]:
    tree_json = write_tree(tmp_path / "tree.json", TREE)
    nav = tmp_path / "nav.xml"
    nav.write_text(NAV2)
    return {"json": tree_json, "nav": nav, "dir": tmp_path}


def test_export_every_text_format_to_stdout(files, capsys) -> None:  # type: ignore[no-untyped-def]
    for fmt in ("json", "xml", "txt", "ascii", "dot"):
        assert main(["export", str(files["json"]), "--to", fmt]) == 0
        out = capsys.readouterr().out
        if fmt == "json":
            assert loads(out) == TREE
        elif fmt == "xml":
            assert load_in_btcpp(out) == "SUCCESS"
        elif fmt == "txt":
            assert parse(out) == [["Place the desktop on a flat surface",
                                   "Move robot arm to desired location"], ["Pick the screw"]]
        elif fmt == "ascii":
            assert "Condition: if reaches desired location" in out
        else:
            assert out.startswith('digraph "Desktop assembly"')


def test_xml_to_json_and_portable(files, capsys) -> None:  # type: ignore[no-untyped-def]
    out_json = files["dir"] / "nav.json"
    assert main(["export", str(files["nav"]), "-o", str(out_json)]) == 0
    doc = json.loads(out_json.read_text())
    assert doc["root"]["type"] == "PipelineSequence"
    assert main(["export", str(out_json), "--to", "xml", "--portable"]) == 0
    portable = capsys.readouterr().out
    assert '_localbt_type="PipelineSequence"' in portable
    assert load_in_btcpp(portable) == "SUCCESS"


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_export_pictures_to_files(files) -> None:  # type: ignore[no-untyped-def]
    svg, png = files["dir"] / "t.svg", files["dir"] / "t.png"
    assert main(["export", str(files["json"]), "-o", str(svg)]) == 0
    assert main(["export", str(files["json"]), "--to", "png", "-o", str(png)]) == 0
    assert b"<svg" in svg.read_bytes()
    assert png.read_bytes().startswith(b"\x89PNG")


def test_export_usage_errors(files, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["export", str(files["json"])]) == 2
    assert "say which format with --to" in capsys.readouterr().err
    assert main(["export", str(files["json"]), "--to", "txt", "--portable"]) == 2
    assert "--portable only applies to --to xml" in capsys.readouterr().err


@pytest.mark.parametrize("engine", ["pytrees", "btcpp"])
def test_tick_prints_the_trace(files, capsys, engine: str) -> None:  # type: ignore[no-untyped-def]
    assert main(["tick", str(files["json"]), "--engine", engine]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [
        "SUCCESS  Place the desktop on a flat surface",
        "FAILURE  if reaches desired location",
        "SUCCESS  Move robot arm to desired location",
        "SUCCESS  Pick the screw",
        "SUCCESS after 1 tick",
    ]
    assert main(["tick", str(files["nav"]), "--engine", engine, "--conditions", "success"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "SUCCESS after 1 tick"


def test_validate_ok_and_errors_are_one_line(files, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["validate", str(files["json"])]) == 0
    out = capsys.readouterr().out
    assert out == f"{files['json']}: OK (localbt.tree/1, 8 nodes, depth 4)\n"
    assert main(["validate", str(files["nav"])]) == 0
    assert "OK (BehaviorTree.CPP XML, 4 nodes, depth 3)" in capsys.readouterr().out
    broken = files["dir"] / "broken.xml"
    broken.write_text(NAV2.replace("</PipelineSequence>", ""))
    assert main(["validate", str(broken)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"localbt: error: {broken}:9:")
    assert err.count("\n") == 1
    bad_json = files["dir"] / "bad.json"
    bad_json.write_text('{"format": "localbt.tree/1", "task": "x", "root": {"type": "Sequence",'
                        ' "name": "x", "children": []}}')
    assert main(["validate", str(bad_json)]) == 1
    assert "root: Sequence has no children" in capsys.readouterr().err


def test_real_process(files) -> None:  # type: ignore[no-untyped-def]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run(
        [sys.executable, "-m", "localbt", "export", str(files["nav"]), "--to", "txt"],
        capture_output=True, text=True, env=env, cwd=files["dir"], timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "Phase 1.\nStep 1. ComputePathToPose.\nPhase 2.\nStep 1. FollowPath.\n"
    missing = subprocess.run(
        [sys.executable, "-m", "localbt", "validate", "nothere.json"],
        capture_output=True, text=True, env=env, cwd=files["dir"], timeout=120,
    )
    assert missing.returncode == 1
    assert missing.stderr == "localbt: error: nothere.json: no such file\n"
    assert "Traceback" not in missing.stderr


TWO_TREES = """<root BTCPP_format="4">
  <BehaviorTree ID="GraspObject">
    <Sequence>
      <OpenGripper/>
      <CloseGripper/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="Main">
    <Sequence>
      <ApproachObject/>
      <SubTree ID="GraspObject"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def _stdin(monkeypatch: pytest.MonkeyPatch, text: str) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(text.encode("utf-8"))))


def test_dash_reads_stdin_and_writes_stdout(files, capsys, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    _stdin(monkeypatch, files["json"].read_text())
    assert main(["export", "-", "--to", "xml", "-o", "-"]) == 0
    xml = capsys.readouterr().out
    assert load_in_btcpp(xml) == "SUCCESS"
    _stdin(monkeypatch, xml)  # XML told apart from JSON by content
    assert main(["validate", "-"]) == 0
    assert capsys.readouterr().out == "<stdin>: OK (BehaviorTree.CPP XML, 8 nodes, depth 4)\n"
    _stdin(monkeypatch, xml)
    assert main(["tick", "-"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "SUCCESS after 1 tick"
    _stdin(monkeypatch, "{not json")
    assert main(["validate", "-"]) == 1
    assert capsys.readouterr().err.startswith("localbt: error: <stdin>:1:")


def test_validate_and_tick_as_json(files, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["validate", str(files["nav"]), "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out) == {
        "file": str(files["nav"]), "ok": True, "format": "BehaviorTree.CPP XML", "nodes": 4,
        "depth": 3, "repairs": []}
    assert main(["tick", str(files["json"]), "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["engine"], doc["status"], doc["ticks"], doc["complete"]) == ("pytrees", "SUCCESS", 1, True)
    assert doc["trace"][1] == {"node": "if reaches desired location", "status": "FAILURE"}
    assert len(doc["trace"]) == 4


def test_several_trees_without_main(files, capsys) -> None:  # type: ignore[no-untyped-def]
    two = files["dir"] / "two.xml"
    two.write_text(TWO_TREES)
    # No main_tree_to_execute: the tree that no other tree calls.
    assert main(["tick", str(two)]) == 0
    assert capsys.readouterr().out.splitlines()[:3] == [
        "SUCCESS  ApproachObject", "SUCCESS  OpenGripper", "SUCCESS  CloseGripper"]
    assert main(["validate", str(two), "--tree", "GraspObject"]) == 0
    assert capsys.readouterr().out == f"{two}: OK (BehaviorTree.CPP XML, 3 nodes, depth 2)\n"
    assert main(["export", str(two), "--tree", "GraspObject", "--to", "ascii"]) == 0
    assert "ApproachObject" not in capsys.readouterr().out
    assert main(["validate", str(two), "--tree", "Nope"]) == 1
    assert capsys.readouterr().err == (
        f"localbt: error: {two}: no BehaviorTree 'Nope' (trees: GraspObject, Main)\n")
    both = files["dir"] / "both.xml"
    both.write_text(TWO_TREES.replace('<SubTree ID="GraspObject"/>', "<CloseGripper/>"))
    assert main(["validate", str(both)]) == 1
    assert capsys.readouterr().err == (
        f"localbt: error: {both}: 2 trees, no main_tree_to_execute and 2 uncalled trees: "
        "choose one with --tree (GraspObject, Main)\n")
    assert main(["validate", str(files["json"]), "--tree", "Main"]) == 1
    assert "--tree 'Main' only applies to BehaviorTree.CPP XML" in capsys.readouterr().err


def test_export_keeps_subtrees(files, capsys) -> None:  # type: ignore[no-untyped-def]
    two = files["dir"] / "two.xml"
    two.write_text(TWO_TREES)
    assert main(["export", str(two), "--to", "xml", "--subtrees", "keep"]) == 0
    kept = capsys.readouterr().out
    assert '<SubTree ID="GraspObject" _autoremap="true"/>' in kept
    assert load_in_btcpp(kept, subtrees=True) == "SUCCESS"
    assert main(["export", str(two), "--to", "xml"]) == 0
    assert "<SubTree" not in capsys.readouterr().out
    assert main(["export", str(two), "--to", "txt", "--subtrees", "keep"]) == 2
    assert "--subtrees keep only applies to --to xml" in capsys.readouterr().err


def test_bare_localbt_prints_usage(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main([]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("Usage: localbt [OPTIONS] [COMMAND]")
    assert "generate" in captured.out and captured.err == ""


def test_models_list_as_json(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["models", "list", "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["default"] for r in rows].count(True) == 1
    assert {"gemma-3-270m", "smollm2-135m"} <= {r["name"] for r in rows if r["preset"]}
    assert main(["models", "list"]) == 0
    table = capsys.readouterr().out
    assert all(r["name"] in table for r in rows)


def test_pipe_between_real_processes(files) -> None:  # type: ignore[no-untyped-def]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    first = subprocess.run([sys.executable, "-m", "localbt", "export", str(files["nav"]), "--to", "json"],
                           capture_output=True, env=env, timeout=120, check=True)
    second = subprocess.run([sys.executable, "-m", "localbt", "export", "-", "--to", "xml"],
                            input=first.stdout, capture_output=True, env=env, timeout=120,
                            check=False)
    assert second.returncode == 0, second.stderr
    assert b"<PipelineSequence" in second.stdout and b"ComputePathToPose" in second.stdout


def test_export_writes_each_phase_as_a_subtree(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    desktop = Path(__file__).parent / "data" / "golden" / "002-desktop-assembly" / "tree.json"
    tree = loads(desktop.read_text(encoding="utf-8"))
    assert main(["export", str(desktop), "--to", "xml", "--subtrees", "phases", "--portable"]) == 0
    phased = capsys.readouterr().out
    phases = range(1, len(tree.root.children) + 1)
    calls = [f'<SubTree ID="Phase{i}" _autoremap="true"/>' for i in phases]
    assert all(call in phased for call in calls)
    assert phased.count("<BehaviorTree ID=") == 1 + len(tree.root.children)
    assert load_in_btcpp(phased, subtrees=True) == "SUCCESS"
    # Read back, the phases are inlined again: the same tree as the file it came from.
    out = tmp_path / "phased.xml"
    out.write_text(phased, encoding="utf-8")
    assert main(["export", str(out), "--to", "txt"]) == 0
    again = capsys.readouterr().out
    assert main(["export", str(desktop), "--to", "txt"]) == 0
    assert again == capsys.readouterr().out
