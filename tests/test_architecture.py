"""The package's parts import one another in one direction only (docs/architecture.md).

A part is a subpackage (``localbt.generation``) or a top-level module (``localbt.text``). Every
``import`` of every module counts, including those inside functions and under
``TYPE_CHECKING``: a function-level import is still a dependency, only a later one. A part may
import only parts listed before it in ``STAGES``, so a cycle between parts cannot come back
unnoticed, and a new part has to be given its place.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "localbt"

#: The declared order, lowest first: each part may import only parts before it.
STAGES = (
    # the shared ground: no stage of its own
    "errors",
    "config",
    "files",
    "text",
    "tree",
    "xmlsafe",
    "taskspec",
    "encoder",
    "llm",
    # the method: fragment -> tree -> files, then the knowledge base that reads tree files
    "generation",
    "construction",
    "formats",
    "kb",
    # what wires the stages together, and what runs them
    "pipeline",
    "evaluation",
    "batch",
    "training",
    "commands",
    "cli",
    "__main__",
    "localbt",  # the package's own __init__: the public API
)

Graph = Mapping[str, Iterable[str]]


def part_of(module: str) -> str:
    """``localbt.generation.fragment`` -> ``generation``; ``localbt`` itself -> ``localbt``."""
    bits = module.split(".")
    return bits[1] if len(bits) > 1 else "localbt"


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def imported_modules(path: Path, here: str) -> set[str]:
    """Every ``localbt`` module that ``path`` (the module ``here``) imports, at any depth."""
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against this module's package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, *([node.module] if node.module else [])])
            else:
                module = node.module or ""
            if module == "localbt":  # ``from localbt import pipeline`` names a part, else
                parts = package_parts()  # a name of the package's own ``__init__``
                found.update(f"localbt.{a.name}" if a.name in parts else module for a in node.names)
            else:
                found.add(module)
    return {m for m in found if m == "localbt" or m.startswith("localbt.")}


def import_edges() -> dict[tuple[str, str], list[str]]:
    """(importing part, imported part) -> the module imports behind that edge."""
    edges: dict[tuple[str, str], list[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        here = module_name(path)
        for target in sorted(imported_modules(path, here)):
            a, b = part_of(here), part_of(target)
            if a != b:
                edges.setdefault((a, b), []).append(f"{here} imports {target}")
    return edges


def find_cycle(graph: Graph) -> list[str] | None:
    """One cycle of ``graph`` as its nodes in order (first repeated at the end), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)) is not None:
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)) is not None:
            return cycle
    return None


def against_order(edges: Iterable[tuple[str, str]], order: tuple[str, ...]) -> list[str]:
    """Each edge that imports a part listed at or after the importer, or an unlisted part."""
    rank = {name: i for i, name in enumerate(order)}
    bad = []
    for a, b in sorted(edges):
        missing = [p for p in (a, b) if p not in rank]
        if missing:
            bad.append(f"{a} -> {b}: part {missing[0]!r} has no place in STAGES")
        elif rank[b] >= rank[a]:
            bad.append(f"{a} -> {b}: {b!r} comes after {a!r} in STAGES")
    return bad


def package_parts() -> set[str]:
    """The subpackages and top-level modules of ``localbt`` (the package's own parts)."""
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    modules = {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    return packages | modules


# --- the finder itself ------------------------------------------------------------------------


def test_find_cycle_finds_a_cycle_and_only_a_cycle() -> None:
    assert find_cycle({"a": ["b"], "b": ["c"], "c": ["a"]}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": ["b"], "b": ["b"]}) == ["b", "b"]
    assert find_cycle({"a": ["b", "c"], "b": ["c"], "c": []}) is None
    assert find_cycle({"x": ["y"], "y": [], "z": ["x", "y"]}) is None


def test_against_order_names_the_backward_import_and_the_unlisted_part() -> None:
    order = ("low", "mid", "high")
    assert against_order([("high", "low"), ("mid", "low")], order) == []
    assert against_order([("low", "mid")], order) == [
        "low -> mid: 'mid' comes after 'low' in STAGES"
    ]
    assert against_order([("new", "low")], order) == [
        "new -> low: part 'new' has no place in STAGES"
    ]


def test_imports_are_read_at_every_depth(tmp_path: Path) -> None:
    module = tmp_path / "m.py"
    module.write_text(
        "import os\nfrom localbt.text import slug\n"
        "def f():\n    from localbt.kb import retrieve\n    import localbt.tree\n"
        "if True:\n    from localbt import pipeline\n"
        "try:\n    from localbt import __version__\nexcept ImportError:\n    pass\n"
        "class C:\n    def g(self):\n        from .sibling import x\n"
    )
    found = imported_modules(module, "localbt.generation.m")
    assert found == {
        "localbt.text",
        "localbt.kb",
        "localbt.tree",
        "localbt",
        "localbt.pipeline",
        "localbt.generation.sibling",
    }


# --- the package ------------------------------------------------------------------------------


def test_the_package_has_no_cycle_between_its_parts() -> None:
    graph: dict[str, set[str]] = {}
    edges = import_edges()
    for a, b in edges:
        graph.setdefault(a, set()).add(b)
    cycle = find_cycle(graph)
    if cycle is not None:
        why = [line for a, b in zip(cycle, cycle[1:]) for line in edges[(a, b)]]
        pytest.fail(f"import cycle {' -> '.join(cycle)}:\n  " + "\n  ".join(why))


def test_every_import_follows_the_declared_order() -> None:
    edges = import_edges()
    bad = against_order(edges, STAGES)
    lines = [
        f"{why}\n    " + "\n    ".join(edges[edge])
        for edge in edges
        for why in against_order([edge], STAGES)
    ]
    assert not bad, "imports against the order of docs/architecture.md:\n" + "\n".join(lines)


def test_every_part_has_its_place_and_every_place_a_part() -> None:
    parts = package_parts()
    assert parts - set(STAGES) == set(), "give every new part its place in STAGES"
    assert set(STAGES) - parts - {"localbt"} == set(), "STAGES names a part that is gone"
