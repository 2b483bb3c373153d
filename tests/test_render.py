"""Pictures: the terminal drawing, deterministic dot text, real SVG/PNG through Graphviz."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from localbt.errors import ExportError
from localbt.formats.render import ascii_tree, render_image, to_dot
from localbt.tree import Node, TaskTree, action, condition, fallback, sequence

TREE = TaskTree("Desk", sequence("Desk", [
    sequence("Phase 1", [action('Place the "desktop"'),
                         fallback("Reach", [condition("if reached"), action("Move the arm")])]),
    Node("RateController", "RateController", (action("Go", id="FollowPath",
                                                    ports=(("path", "{path}"),)),),
         ports=(("hz", "1.0"),)),
]))


def test_ascii_tree_shows_structure_ids_and_ports() -> None:
    assert ascii_tree(TREE, unicode=False) == (
        "Sequence: Desk\n"
        "|-- Sequence: Phase 1\n"
        '|   |-- Action: Place the "desktop"\n'
        "|   `-- Fallback: Reach\n"
        "|       |-- Condition: if reached\n"
        "|       `-- Action: Move the arm\n"
        "`-- RateController (hz=1.0)\n"
        "    `-- Action: Go [FollowPath] (path={path})\n"
    )
    assert "└── " in ascii_tree(TREE)


def test_dot_text_is_deterministic_and_parses_in_graphviz() -> None:
    dot = to_dot(TREE)
    assert dot == to_dot(TREE)
    assert dot.startswith('digraph "Desk" {')
    # Actions are boxes, Conditions ellipses, Sequence "->" and Fallback "?" boxes, decorators
    # diamonds; a leaf's skill ID and every port are in its label.
    assert 'n2 [label="Place the \\"desktop\\"", shape=box, fillcolor="#e0e0e0"];' in dot
    assert 'n4 [label="if reached", shape=ellipse, fillcolor="#c0f0c0"];' in dot
    assert 'n0 [label="->\\nDesk", shape=box, fillcolor="#ffa500"];' in dot
    assert 'n3 [label="?\\nReach", shape=box, fillcolor="#00ffff"];' in dot
    assert 'n6 [label="RateController\\nhz=1.0", shape=diamond' in dot
    assert 'n7 [label="Go\\n[FollowPath]\\npath={path}", shape=box' in dot
    assert "rankdir=TB" in dot
    tree_edges = [line for line in dot.splitlines() if " -> " in line and "legend" not in line]
    assert len(tree_edges) == 7  # one edge per non-root node
    # The legend lists the kinds the picture uses, and only those.
    legend = dot[dot.index("cluster_legend"):]
    assert [label for label in ("Action", "Condition", "-> Sequence", "? Fallback", "decorator",
                                "=> Parallel") if f'label="{label}"' in legend] == [
        "Action", "Condition", "-> Sequence", "? Fallback", "decorator"]
    if shutil.which("dot") is None:
        pytest.skip("Graphviz is not installed")
    check = subprocess.run(["dot", "-Tcanon"], input=dot.encode(), capture_output=True)
    assert check.returncode == 0, check.stderr


def _leaves(n: int) -> TaskTree:
    return TaskTree("Wide", sequence("Wide", [action(f"Step number {i}") for i in range(n)]))


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_wide_trees_are_drawn_left_to_right() -> None:
    assert "rankdir=TB" in to_dot(_leaves(12)) and "rankdir=LR" in to_dot(_leaves(13))
    png = render_image(_leaves(40), "png")
    width = int.from_bytes(png[16:20], "big")
    height = int.from_bytes(png[20:24], "big")
    # 40 leaves side by side would be ~6000 px wide; drawn left to right they are a column.
    assert width < 800 and height > width, (width, height)


@pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz is not installed")
def test_svg_and_png_through_graphviz() -> None:
    svg = render_image(TREE, "svg")
    assert b"<svg" in svg and b"Move the arm" in svg
    png = render_image(TREE, "png")
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 1000


def test_missing_graphviz_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("LOCALBT_DOT", raising=False)
    with pytest.raises(ExportError, match="Graphviz's 'dot' program is not installed"):
        render_image(TREE, "svg")
    monkeypatch.setenv("LOCALBT_DOT", str(tmp_path / "nodot"))
    with pytest.raises(ExportError, match="is not an executable file"):
        render_image(TREE, "png")


def test_unknown_picture_format() -> None:
    with pytest.raises(ExportError, match="'gif' is not one of svg, png"):
        render_image(TREE, "gif")
