"""Every failure the fuzzer (tests/test_fuzz_inputs.py) found, as a named regression test."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fuzz_strategies import cli
from test_batch import ScriptedGenerator, run

from localbt.batch.jobs import Job
from localbt.tree import Node, SourceRef, TaskTree

REPO = Path(__file__).resolve().parents[1]


class _Unwritable(ScriptedGenerator):
    """A result whose tree no XML can carry (a control character in a step)."""

    def generate(self, task: str, **options: object) -> object:
        result = super().generate(task, **options)
        root = Node("Sequence", task, (Node("Action", "Pick the \x1b cup"),))
        result.tree = TaskTree(task, root, SourceRef("wheel-assembly", "Wheel assembly", 0.5))
        return result


def test_a_job_whose_files_cannot_be_rendered_leaves_no_partial_folder(tmp_path: Path) -> None:
    """Found as the jobs.txt line '\\x1b': the export failed after the partial folder was made."""
    out = tmp_path / "out"
    report = run([Job("a", "Pack boxes", 1)], out, _Unwritable())
    assert report.outcomes[0].status == "error"
    assert "XML cannot carry" in (report.outcomes[0].error or "")
    assert sorted(p.name for p in out.iterdir()) == [
        ".localbt.lock",
        "manifest.json",
        "summary.json",
    ]


@pytest.mark.parametrize(
    ("name", "argv"),
    [
        ("jobs.yaml", ["run", "{path}", "--out", "{dir}/out"]),
        ("palette.yaml", ["validate", "{dir}/tree.json", "--profile", "{path}"]),
    ],
    ids=["jobs", "palette"],
)
def test_a_yaml_file_with_a_control_character_is_one_line(
    tmp_path: Path, name: str, argv: list[str]
) -> None:
    """Found as the jobs file '\\x1f]': PyYAML's reader error spans two lines and has no mark."""
    path = tmp_path / name
    path.write_text("skills:\n  - \x1f]\n", encoding="utf-8")
    (tmp_path / "tree.json").write_text(
        '{"format": "localbt.tree/1", "task": "t", "root": {"type": "Action", "name": "Pick"}}',
        encoding="utf-8",
    )
    ran = cli([a.format(path=path, dir=tmp_path) for a in argv])
    assert ran.code == 1
    assert ran.err == (
        f"localbt: error: {path}:2:5: invalid YAML: unacceptable character #x001f: "
        "special characters are not allowed\n"
    )


@pytest.mark.parametrize(
    "text",
    [
        "skills: null\n0: null\nA: null\n",
        "skills: [{id: Pick, 1: x, kind: Action}]\n",
        "skills: [{id: Pick, ports: [{name: object, 2: x}]}]\n",
    ],
    ids=["palette", "skill", "port"],
)
def test_a_palette_key_that_is_not_a_string_is_one_line(tmp_path: Path, text: str) -> None:
    """Found as the palette 'skills: null / 0: null / A: null': YAML keys may be numbers, and
    sorting or joining them with the string keys raised TypeError."""
    palette = tmp_path / "palette.yaml"
    palette.write_text(text, encoding="utf-8")
    ran = cli(["export", str(palette), "--to", "xml", "--profile", str(palette)])
    assert ran.code == 1 and "unknown" in ran.err and ran.err.count("\n") == 1


def test_a_robot_profile_key_that_is_not_a_string_is_one_line(tmp_path: Path) -> None:
    from localbt.construction.capabilities import load_profile
    from localbt.errors import FormatError

    profile = tmp_path / "robot.yaml"
    profile.write_text("verbs: [pick]\n7: x\nz: y\n", encoding="utf-8")
    with pytest.raises(FormatError, match=r"unknown field\(s\) 7, z"):
        load_profile(profile)


def _tree_file(tmp_path: Path, root: dict[str, object], task: str = "t") -> Path:
    path = tmp_path / "tree.json"
    path.write_text(
        json.dumps({"format": "localbt.tree/1", "task": task, "root": root}), encoding="utf-8"
    )
    return path


@pytest.mark.parametrize("port", ["0", "a b", "x\n", "name"])
def test_validate_refuses_a_port_name_export_cannot_write(tmp_path: Path, port: str) -> None:
    """Found as a RoundRobin with the port "0": validate said OK, export --to xml refused it."""
    root = {"type": "Action", "name": "Pick the cup", "ports": {port: "1"}}
    path = _tree_file(tmp_path, root)
    for argv in (
        ["validate", str(path)],
        ["export", str(path), "--to", "xml"],
        ["tick", str(path)],
    ):
        ran = cli(argv)
        assert ran.code == 1 and "port name" in ran.err and ran.err.count("\n") == 1, ran


def test_an_xml_attribute_that_is_no_port_name_is_refused_on_reading(tmp_path: Path) -> None:
    """Found as <Sequence Àame="0">: a valid XML name that the writer cannot write as a port."""
    path = tmp_path / "tree.xml"
    path.write_text(
        '<root BTCPP_format="4"><BehaviorTree ID="M"><Sequence \u00c0ame="0">'
        '<Action ID="Pick"/></Sequence></BehaviorTree></root>',
        encoding="utf-8",
    )
    for argv in (["validate", str(path)], ["export", str(path), "--to", "xml"]):
        ran = cli(argv)
        assert ran.code == 1 and "port name '\u00c0ame'" in ran.err, ran


def test_a_node_name_with_a_line_break_stays_on_one_error_line(tmp_path: Path) -> None:
    """Found as a root named "0\\n" whose phase had no steps: the error spanned two lines."""
    root = {
        "type": "Sequence",
        "name": "0\n",
        "children": [
            {
                "type": "Sequence",
                "name": "Phase 1",
                "children": [{"type": "Condition", "name": "Is it there"}],
            }
        ],
    }
    ran = cli(["export", str(_tree_file(tmp_path, root)), "--to", "txt"])
    assert ran.code == 1 and ran.err == "localbt: error: 0\\n/Phase 1: Phase 1 has no steps\n"


def test_a_kb_id_with_a_final_line_break_is_refused(tmp_path: Path) -> None:
    """``re.match`` with ``$`` accepts "tea\\n": the entry would be written as "tea\\n.json"."""
    kb = tmp_path / "kb"
    kb.mkdir()
    doc = json.loads((REPO / "kb" / "iced-tea-making.json").read_text(encoding="utf-8"))
    doc["id"] = "tea\n"
    entry = tmp_path / "entry.json"
    entry.write_text(json.dumps(doc), encoding="utf-8")
    ran = cli(["kb", "add", str(entry), "--kb", str(kb)])
    assert ran.code == 1 and "is not a lowercase-hyphen slug" in ran.err
    assert list(kb.iterdir()) == []


def test_a_leaf_root_named_like_its_id_keeps_its_task_through_xml() -> None:
    """Found as the tree 'A' whose root is the Action 'A': its tree ID became 'ATree' (a node
    ID took 'A') and the task read back from the XML was 'ATree'."""
    from localbt.formats.btcpp_read import from_xml
    from localbt.formats.btcpp_write import to_xml

    tree = TaskTree("A", Node("Action", "A"))
    back = from_xml(to_xml(tree))
    assert (back.task, back.root.name, back.root.id) == ("A", "A", "A")
    assert to_xml(back) == to_xml(tree)


@pytest.mark.parametrize(
    ("suffix", "text"),
    [
        (
            ".xml",
            '<root BTCPP_format="4"><BehaviorTree ID="T"><gZO7><Sequence/><gZO7/></gZO7>'
            "</BehaviorTree></root>",
        ),
        (
            ".json",
            json.dumps(
                {
                    "format": "localbt.tree/1",
                    "task": "t",
                    "root": {
                        "type": "Sequence",
                        "name": "s",
                        "children": [
                            {"type": "Action", "name": "Pick it", "id": "X"},
                            {"type": "Condition", "name": "Is it", "id": "X"},
                        ],
                    },
                }
            ),
        ),
    ],
    ids=["control-and-action", "action-and-condition"],
)
def test_one_id_of_two_kinds_is_refused_by_validate_as_by_export(
    tmp_path: Path, suffix: str, text: str
) -> None:
    """Found by the long run as <gZO7><Sequence/><gZO7/></gZO7>: the outer gZO7 a control, the
    inner a leaf; validate said OK, export refused "ID 'gZO7' is used both as Control and as
    Action"."""
    path = tmp_path / f"tree{suffix}"
    path.write_text(text, encoding="utf-8")
    for argv in (
        ["validate", str(path)],
        ["export", str(path), "--to", "xml"],
        ["tick", str(path)],
    ):
        ran = cli(argv)
        assert ran.code == 1 and "is used both as" in ran.err and ran.err.count("\n") == 1, ran


@pytest.mark.parametrize(
    ("name", "argv"),
    [
        ("jobs.yaml", ["run", "{path}", "--out", "{dir}/out"]),
        ("palette.yaml", ["validate", "{dir}/tree.json", "--profile", "{path}"]),
    ],
    ids=["jobs", "palette"],
)
def test_a_yaml_escape_past_the_last_character_is_one_line(
    tmp_path: Path, name: str, argv: list[str]
) -> None:
    """Found by the long run as the palette 'threshold: "\\U0F035BD2"': PyYAML's scanner raises
    a bare ValueError (chr() out of range), not a YAMLError, and it left as a traceback."""
    path = tmp_path / name
    path.write_text('- task: "\\U0F035BD2"\n', encoding="utf-8")
    (tmp_path / "tree.json").write_text(
        '{"format": "localbt.tree/1", "task": "t", "root": {"type": "Action", "name": "Pick"}}',
        encoding="utf-8",
    )
    ran = cli([a.format(path=path, dir=tmp_path) for a in argv])
    assert ran.code == 1
    assert ran.err == (
        f"localbt: error: {path}: invalid YAML: an escape is not a Unicode character "
        "(chr() arg not in range(0x110000))\n"
    )


def test_validate_refuses_an_id_that_export_to_xml_refuses(tmp_path: Path) -> None:
    """Found by the suite's tree-xml profile as a real BTGenBot file with
    <Action ID="Arreter le robot"/>: validate said OK, export --to xml refused the space (which
    BehaviorTree.CPP 4 forbids in IDs); json and tick still read it."""
    path = tmp_path / "tree.xml"
    path.write_text(
        '<root BTCPP_format="3"><BehaviorTree ID="M"><Sequence>'
        '<Action ID="Arreter le robot"/></Sequence></BehaviorTree></root>',
        encoding="utf-8",
    )
    for argv in (["validate", str(path)], ["export", str(path), "--to", "xml"]):
        ran = cli(argv)
        assert ran.code == 1 and ran.err.count("\n") == 1, ran
        assert "node ID 'Arreter le robot' holds ' '" in ran.err, ran
    assert cli(["export", str(path), "--to", "json", "-o", str(tmp_path / "t.json")]).code == 0
    assert cli(["tick", str(path)]).code == 0
