"""``kb import``: BehaviorTree.CPP XML files become KB entries usable as Phase-Step sources.

A deep BT.CPP tree cannot be shown to the language model as it is: the Phase-Step prompt has
exactly three layers. The entry's ``root`` is therefore a 3-layer summary, made like this:

1. Decorators above the first control node are skipped (``<RateController>``, ``<Repeat>``...).
2. Each top-level child of that control node that is a subtree becomes one phase; runs of
   consecutive top-level leaves are gathered into one phase of their own.
3. A phase's steps are the leaves under it, depth-first, with humanized names
   ("ComputePathToPose" -> "Compute path to pose"; a Condition "IsBatteryLow" ->
   "Check is battery low"). Repeated steps are dropped (the tiny models copy repetition).
4. Phases longer than ``MAX_STEPS`` steps are split into balanced chunks; a one-step phase
   joins its neighbour when the two fit in ``MAX_STEPS``; more than ``MAX_PHASES`` phases are
   re-chunked evenly (at most ``MAX_PHASES * MAX_STEPS`` steps).

The original XML is kept verbatim under the entry's ``btcpp_xml`` key, so nothing is lost:
retrieval embeds the full tree and ``localbt export`` can give the original back.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from localbt.errors import KBError, LocalBTError
from localbt.formats.btcpp_read import from_xml
from localbt.kb.embedding import humanize, split_identifier, xml_comments
from localbt.kb.store import ID_PATTERN
from localbt.text import slug
from localbt.tree import CONDITION, Category, Node, TaskTree, three_layer

MAX_PHASES = 5
MAX_STEPS = 4
DEFAULT_DOMAIN = "imported"

#: Main-tree names that say nothing about the task; the file name is used instead.
GENERIC_TASKS = frozenset({"maintree", "main", "behaviortree", "tree", "root", "untitled"})


@dataclass
class ImportReport:
    """What ``import_paths`` made: good entries, and one (file, reason) per bad file."""

    entries: list[TaskTree] = field(default_factory=list)
    errors: list[tuple[str, str]] = field(default_factory=list)


def slugify(text: str) -> str:
    """A lowercase-hyphen id from a file stem: "Nav2_Replan v2" -> "nav2-replan-v2".

    CamelCase splits words ("ComputePathToPose" -> "compute-path-to-pose"); there is no length
    limit, accented letters split words, and a stem without a letter or digit gives "".
    """
    words = " ".join(split_identifier(text))
    return slug(words, None, fold_accents=False, empty="")


def step_text(leaf: Node) -> str:
    """The Phase-Step text of one BT.CPP leaf."""
    phrase = humanize(leaf.name or leaf.id or leaf.type)
    if leaf.type == CONDITION:
        return f"Check {phrase[:1].lower()}{phrase[1:]}"
    return phrase


def _leaf_steps(node: Node) -> list[str]:
    if node.is_leaf:
        return [step_text(node)]
    return [s for child in node.children for s in _leaf_steps(child)]


def _chunks(items: Sequence[str], parts: int) -> list[list[str]]:
    """``items`` in ``parts`` consecutive chunks whose sizes differ by at most one."""
    size, extra = divmod(len(items), parts)
    out, start = [], 0
    for i in range(parts):
        end = start + size + (1 if i < extra else 0)
        out.append(list(items[start:end]))
        start = end
    return [c for c in out if c]


def _merge_singletons(phases: list[list[str]]) -> list[list[str]]:
    """A one-step phase joins its neighbour when that stays within ``MAX_STEPS``."""
    out: list[list[str]] = []
    for phase in phases:
        small = len(phase) == 1 or (bool(out) and len(out[-1]) == 1)
        if out and small and len(out[-1]) + len(phase) <= MAX_STEPS:
            out[-1] = out[-1] + phase
        else:
            out.append(list(phase))
    return out


def summarize_phases(root: Node) -> list[list[str]]:
    """The 3-layer summary of a deep tree (see the module docstring)."""
    top = root
    while top.kind is Category.DECORATOR and top.children:
        top = top.children[0]
    if top.is_leaf:
        return [[step_text(top)]]
    groups: list[list[str]] = []
    loose: list[str] = []
    for child in top.children:
        if child.is_leaf:
            loose.append(step_text(child))
            continue
        if loose:
            groups.append(loose)
            loose = []
        groups.append(_leaf_steps(child))
    if loose:
        groups.append(loose)
    seen: set[str] = set()
    phases: list[list[str]] = []
    for group in groups:
        unique = [s for s in group if not (s.lower() in seen or seen.add(s.lower()))]
        if unique:
            phases.extend(_chunks(unique, math.ceil(len(unique) / MAX_STEPS)))
    phases = _merge_singletons(phases)
    if len(phases) > MAX_PHASES:
        flat = [s for p in phases for s in p][: MAX_PHASES * MAX_STEPS]
        phases = _chunks(flat, MAX_PHASES)
    return phases


def import_xml(
    text: str,
    *,
    entry_id: str,
    domain: str = DEFAULT_DOMAIN,
    source: str = "<xml>",
    tree: str | None = None,
) -> TaskTree:
    """One KB entry from BehaviorTree.CPP XML text (``XMLImportError``/``KBError`` if unusable);
    ``tree`` names the BehaviorTree of a file with several (kept as ``btcpp_tree``)."""
    if not ID_PATTERN.match(entry_id):
        raise KBError(f"{source}: entry id {entry_id!r} is not a lowercase-hyphen slug")
    full = from_xml(text, source=source, tree=tree)
    name = full.task or ""
    if not name.strip() or name.replace("_", "").lower() in GENERIC_TASKS:
        task = humanize(entry_id.replace("-", "_"))
    else:
        task = humanize(name)
    comments = [" ".join(c.split()) for c in xml_comments(text) if c.strip()]
    phases = summarize_phases(full.root)
    if not phases:
        raise KBError(f"{source}: the tree has no leaves to turn into steps")
    extra: dict[str, object] = {"btcpp_xml": text}
    if tree is not None:
        extra["btcpp_tree"] = tree
    return TaskTree(
        task=task,
        root=three_layer(task, phases),
        id=entry_id,
        domain=domain,
        description=comments[0] if comments else None,
        extra=extra,
    )


def _xml_files(paths: Iterable[str | Path]) -> list[tuple[Path, str | None]]:
    """(file, problem) pairs: directories are searched for ``*.xml``, sorted."""
    out: list[tuple[Path, str | None]] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.rglob("*.xml") if f.is_file())
            if not found:
                out.append((p, "folder holds no *.xml file"))
            out.extend((f, None) for f in found)
        elif p.is_file():
            out.append((p, None))
        else:
            out.append((p, "no such file or folder"))
    return out


def import_paths(
    paths: Iterable[str | Path],
    *,
    domain: str = DEFAULT_DOMAIN,
    taken: Iterable[str] = (),
    tree: str | None = None,
) -> ImportReport:
    """Import every XML file (``tree``: that BehaviorTree of each); a bad file is recorded with
    its reason and the rest go on."""
    report = ImportReport()
    used = set(taken)
    for file, problem in _xml_files(paths):
        if problem:
            report.errors.append((str(file), problem))
            continue
        entry_id = slugify(file.stem)
        if not entry_id:
            report.errors.append((str(file), f"cannot make an entry id from {file.stem!r}"))
            continue
        if entry_id in used:
            report.errors.append((str(file), f"entry id {entry_id!r} is already taken"))
            continue
        try:
            text = file.read_text(encoding="utf-8")
            entry = import_xml(text, entry_id=entry_id, domain=domain, source=str(file), tree=tree)
        except (OSError, UnicodeDecodeError) as exc:
            report.errors.append((str(file), f"cannot read: {exc}"))
            continue
        except LocalBTError as exc:
            report.errors.append((str(file), str(exc)))
            continue
        used.add(entry_id)
        report.entries.append(entry)
    return report
