"""The KB files: the shipped entries' quality rules, and strict loading of broken folders."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from localbt.config import REPO_DIR
from localbt.errors import KBError
from localbt.kb.store import load_kb, parse_entry, save_entry
from localbt.tree import TaskTree, phases_of, three_layer

KB_DIR = REPO_DIR / "kb"


@pytest.fixture(scope="module")
def shipped():  # type: ignore[no-untyped-def]
    return load_kb(KB_DIR)


def test_shipped_kb_size_and_domains(shipped) -> None:  # type: ignore[no-untyped-def]
    assert len(shipped) >= 60
    assert len(shipped.domains) >= 10
    per_domain = {d: sum(e.domain == d for e in shipped) for d in shipped.domains}
    assert per_domain["assembly"] >= 20, per_domain
    for d in ("packaging", "cooking", "cleaning", "warehouse", "lab", "maintenance",
              "agriculture", "care"):
        assert per_domain.get(d, 0) >= 3, (d, per_domain)


def test_paper_sources_verbatim(shipped) -> None:  # type: ignore[no-untyped-def]
    wheel = shipped.get("wheel-assembly")
    assert wheel.task == "Wheel assembly"
    assert phases_of(wheel.root) == [
        ["Put car at a conveyor", "Lift the car"],
        ["Pick the wheel", "Approach conveyor", "Align wheel with wheel hub"],
        ["Insert screws", "Fasten screws", "Leave the conveyor"],
    ]
    desktop = shipped.get("desktop-assembly")
    assert desktop.task == "Desktop assembly"
    assert phases_of(desktop.root) == [
        ["Attach the CPU to the motherboard", "Connect the CPU fan to the motherboard",
         "Secure the CPU with screws"],
        ["Connect the RAM to the motherboard", "Secure the RAM with screws",
         "Connect the graphics card to the motherboard"],
        ["Connect the hard drive to the motherboard", "Secure the hard drive with screws"],
    ]


def test_every_entry_follows_the_authoring_rules(shipped) -> None:  # type: ignore[no-untyped-def]
    tasks = set()
    for entry_id, tree in shipped.entries.items():
        file = shipped.files[entry_id]
        assert file.stem == entry_id
        assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", entry_id)
        doc = json.loads(file.read_text(encoding="utf-8"))
        assert doc["source"] is None and doc["format"] == "localbt.tree/1"
        phases = phases_of(tree.root)
        assert 2 <= len(phases) <= 5, entry_id
        assert all(2 <= len(p) <= 4 for p in phases), entry_id
        # balanced: the structure ratio of every source is at least 1/2 (the paper's wheel and
        # desktop sources have 2/3; procedures with one short closing phase, such as "Refit the
        # cover; Power on and check", keep their natural grouping)
        assert min(map(len, phases)) / max(map(len, phases)) >= 1 / 2 - 1e-9, entry_id
        steps = [s for p in phases for s in p]
        assert len({s.lower() for s in steps}) == len(steps), entry_id
        for s in steps:
            assert s[0].isupper() and not s.endswith((".", ";")), (entry_id, s)
            assert s.split()[0].lower() not in {"the", "a", "an", "then", "and"}, (entry_id, s)
            assert len(s.split()) <= 12, (entry_id, s)
        assert tree.task.lower() not in tasks, entry_id
        tasks.add(tree.task.lower())


def _copy(tmp_path: Path, *ids: str) -> Path:
    folder = tmp_path / "kb"
    folder.mkdir()
    for i in ids:
        shutil.copy(KB_DIR / f"{i}.json", folder / f"{i}.json")
    return folder


def test_invalid_json_names_file_and_position(tmp_path: Path) -> None:
    folder = _copy(tmp_path, "wheel-assembly")
    bad = folder / "broken.json"
    bad.write_text('{\n  "format": "localbt.tree/1",\n  "task": "x",,\n}\n', encoding="utf-8")
    with pytest.raises(KBError) as exc:
        load_kb(folder)
    msg = str(exc.value)
    assert "broken.json" in msg and ":3:" in msg


def test_wrong_schema_names_the_field(tmp_path: Path) -> None:
    folder = _copy(tmp_path, "wheel-assembly")
    doc = json.loads((folder / "wheel-assembly.json").read_text())
    del doc["domain"]
    doc["id"] = "no-domain"
    (folder / "no-domain.json").write_text(json.dumps(doc))
    with pytest.raises(KBError, match=r"no-domain\.json.*domain"):
        load_kb(folder)
    doc["domain"] = "assembly"
    doc["root"]["children"][0]["children"][0] = {"type": "Sequence", "name": "deep",
                                                 "children": [{"type": "Action", "name": "x"}]}
    (folder / "no-domain.json").write_text(json.dumps(doc))
    with pytest.raises(KBError, match=r"no-domain\.json.*3-layer"):
        load_kb(folder)


def test_duplicate_ids_are_refused(tmp_path: Path) -> None:
    folder = _copy(tmp_path, "wheel-assembly")
    shutil.copy(folder / "wheel-assembly.json", folder / "wheel-copy.json")
    with pytest.raises(KBError, match="duplicate entry id 'wheel-assembly'"):
        load_kb(folder)


def test_empty_and_missing_kb_are_clear(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(KBError, match="is empty"):
        load_kb(tmp_path / "empty")
    with pytest.raises(KBError, match="does not exist"):
        load_kb(tmp_path / "nowhere")


def test_unknown_id_and_content_hash(tmp_path: Path) -> None:
    folder = _copy(tmp_path, "wheel-assembly", "desktop-assembly")
    kb = load_kb(folder)
    assert kb.ids == ["desktop-assembly", "wheel-assembly"]
    with pytest.raises(KBError, match="no entry 'nope'"):
        kb.get("nope")
    assert load_kb(folder).content_hash == kb.content_hash
    steps = [["Pick a cup", "Place the cup"], ["Pick a lid", "Press the lid"]]
    new = TaskTree(task="Stack cups", root=three_layer("Stack cups", steps),
                   id="cup-stacking", domain="household")
    path = save_entry(folder, new)
    assert path.name == "cup-stacking.json"
    again = load_kb(folder)
    assert again.content_hash != kb.content_hash
    assert phases_of(again.get("cup-stacking").root) == [["Pick a cup", "Place the cup"],
                                                         ["Pick a lid", "Press the lid"]]
    with pytest.raises(KBError, match="already exists"):
        save_entry(folder, new)
    assert not list(folder.glob(".*.tmp"))


def test_parse_entry_defaults_id_to_stem(tmp_path: Path) -> None:
    doc = json.loads((KB_DIR / "wheel-assembly.json").read_text())
    del doc["id"]
    tree = parse_entry(json.dumps(doc), tmp_path / "my-wheels.json")
    assert tree.id == "my-wheels"
