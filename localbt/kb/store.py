"""Knowledge-base files: one ``localbt.tree/1`` JSON document per entry in a folder.

Why files and not a database: every entry is reviewable in a diff, and a user extends the KB by
dropping a file in. Loading is strict, because a broken source tree silently degrades every
generation that retrieves it: each problem is reported with the file and position (JSON) or the
field/node path (schema), duplicate ids are refused, and an empty folder is an error, not an
empty result.

Every entry must be a 3-layer Phase-Step tree (root Sequence -> phase Sequences -> Actions),
because that is what the Phase-Step prompt can show. Imported deep trees keep their full tree
under the extra key ``"full_tree"`` (see ``localbt.kb.importer``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from localbt.config import KB_ENV, default_kb_dir, in_installed_package
from localbt.errors import KBError, LocalBTError, shown
from localbt.files import atomic_write_text
from localbt.formats import treejson
from localbt.taskspec import TaskKey, TaskSpec, task_key_of
from localbt.tree import SourceRef, TaskTree, is_three_layer, validate

#: Entry ids are lowercase-hyphen slugs; the file is ``<id>.json``.
ID_PATTERN = re.compile(r"\A[a-z0-9]+(?:-[a-z0-9]+)*\Z")

#: Domains are short slugs too (``assembly``, ``cooking``, ...).
DOMAIN_PATTERN = ID_PATTERN


@dataclass(frozen=True)
class KnowledgeBase:
    """The loaded KB: entries sorted by id, the file each came from, and a content hash.

    ``content_hash`` covers every entry file's bytes (in id order), so a persisted index can tell
    whether it is stale. ``task_keys`` holds each entry's task key (None for a task text that is
    no task line), computed once per loaded KB, so that "does the KB hold this task?" is a dict
    look-up (``entries_of``) rather than a parse of every entry's task. Once, on the first
    question rather than in ``load_kb``: a KB loaded only to be indexed never pays for it.
    """

    path: Path
    entries: dict[str, TaskTree]
    files: dict[str, Path]
    content_hash: str
    _domains: tuple[str, ...] = field(default=(), repr=False)

    @functools.cached_property
    def task_keys(self) -> dict[str, TaskKey | None]:
        """Entry id -> its task's key (``TaskSpec.key``), None where the task is no task line."""
        return {entry_id: task_key_of(tree.task) for entry_id, tree in self.entries.items()}

    @functools.cached_property
    def _by_task(self) -> dict[TaskKey, tuple[str, ...]]:
        by_task: dict[TaskKey, list[str]] = {}
        for entry_id, key in self.task_keys.items():
            if key is not None:
                by_task.setdefault(key, []).append(entry_id)
        return {key: tuple(ids) for key, ids in by_task.items()}

    def entries_of(self, spec: TaskSpec) -> tuple[str, ...]:
        """The ids of the entries whose task is ``spec``'s (any phrasing ``task_key`` folds),
        in id order; empty when the KB does not hold the task."""
        return self._by_task.get(spec.key, ())

    def get(self, entry_id: str) -> TaskTree:
        """The entry called ``entry_id``; ``KBError`` names the KB folder when it is unknown."""
        try:
            return self.entries[entry_id]
        except KeyError:
            raise KBError(
                f"no entry {entry_id!r} in the knowledge base {self.path}"
                f" ({len(self.entries)} entries; try `localbt kb list`)"
            ) from None

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self) -> Iterator[TaskTree]:
        return iter(self.entries.values())

    @property
    def ids(self) -> list[str]:
        return list(self.entries)

    @property
    def domains(self) -> tuple[str, ...]:
        """The distinct domains, sorted."""
        return self._domains

    def source_ref(self, entry_id: str, score: float | None = None) -> SourceRef:
        """What a generated tree records about the source it was prompted with."""
        entry = self.get(entry_id)
        return SourceRef(id=entry_id, task=entry.task, score=score)


# --- reading --------------------------------------------------------------------------------


def load_kb(path: str | Path | None = None) -> KnowledgeBase:
    """Read every ``*.json`` file of the KB folder (default: the shipped ``kb/``)."""
    folder = Path(path) if path is not None else default_kb_dir()
    if not folder.exists():
        raise KBError(f"knowledge base folder {folder} does not exist")
    if not folder.is_dir():
        raise KBError(f"knowledge base {folder} is not a folder")
    files = sorted(p for p in folder.glob("*.json") if p.is_file() and not p.name.startswith("."))
    if not files:
        raise KBError(
            f"knowledge base {folder} is empty: no *.json entries"
            " (add one with `localbt kb add FILE` or `localbt kb import PATH`)"
        )
    entries: dict[str, TaskTree] = {}
    where: dict[str, Path] = {}
    raw: dict[str, bytes] = {}
    for file in files:
        data = file.read_bytes()
        tree = parse_entry(data, file)
        assert tree.id is not None
        if tree.id in entries:
            raise KBError(
                f"{file}: duplicate entry id {tree.id!r} (also in {where[tree.id].name})"
            )
        entries[tree.id] = tree
        where[tree.id] = file
        raw[tree.id] = data
    order = sorted(entries)
    digest = hashlib.sha256()
    for entry_id in order:
        digest.update(entry_id.encode("utf-8") + b"\0" + raw[entry_id] + b"\0")
    domains = tuple(sorted({e.domain for e in entries.values() if e.domain}))
    return KnowledgeBase(
        path=folder,
        entries={i: entries[i] for i in order},
        files={i: where[i] for i in order},
        content_hash=digest.hexdigest(),
        _domains=domains,
    )


def kb_from_entries(entries: Iterable[TaskTree], path: str | Path = "<memory>") -> KnowledgeBase:
    """An in-memory KB (imports, benchmarks); hashed over the canonical entry texts."""
    trees: dict[str, TaskTree] = {}
    for tree in entries:
        if not tree.id:
            raise KBError(f"{path}: entry for task {tree.task!r} has no id")
        if tree.id in trees:
            raise KBError(f"{path}: duplicate entry id {tree.id!r}")
        trees[tree.id] = tree
    if not trees:
        raise KBError(f"knowledge base {path} is empty")
    order = sorted(trees)
    digest = hashlib.sha256()
    for entry_id in order:
        text = dumps_entry(trees[entry_id]).encode("utf-8")
        digest.update(entry_id.encode("utf-8") + b"\0" + text + b"\0")
    return KnowledgeBase(
        path=Path(path),
        entries={i: trees[i] for i in order},
        files={},
        content_hash=digest.hexdigest(),
        _domains=tuple(sorted({t.domain for t in trees.values() if t.domain})),
    )


def parse_entry(data: bytes | str, file: Path | str) -> TaskTree:
    """One KB entry from its file content; every problem becomes a ``KBError`` naming ``file``."""
    file = Path(file)
    text = data.decode("utf-8", errors="strict") if isinstance(data, bytes) else data
    tree = _loads_tree(text, str(file))
    entry_id = tree.id if tree.id is not None else file.stem
    if not isinstance(entry_id, str) or not ID_PATTERN.match(entry_id):
        raise KBError(f"{file}: field 'id': {entry_id!r} is not a lowercase-hyphen slug")
    if not tree.domain or not isinstance(tree.domain, str):
        raise KBError(f"{file}: field 'domain': missing (a short slug such as 'assembly')")
    if not DOMAIN_PATTERN.match(tree.domain):
        raise KBError(f"{file}: field 'domain': {tree.domain!r} is not a lowercase-hyphen slug")
    if not tree.task.strip():
        raise KBError(f"{file}: field 'task': empty")
    try:
        validate(tree.root)
    except LocalBTError as exc:
        raise KBError(f"{file}: {exc}") from None
    if not is_three_layer(tree.root):
        raise KBError(
            f"{file}: field 'root': not a 3-layer Phase-Step tree (root Sequence -> phase"
            " Sequences -> Action steps); import deep trees with `localbt kb import`"
        )
    if tree.id != entry_id:
        tree = TaskTree(
            task=tree.task,
            root=tree.root,
            source=tree.source,
            id=entry_id,
            domain=tree.domain,
            description=tree.description,
            extra=tree.extra,
        )
    return tree


def _loads_tree(text: str, source: str) -> TaskTree:
    """Parse ``localbt.tree/1`` JSON with the shared reader, turning its errors into KBError."""
    try:
        return treejson.loads(text, source=source)
    except KBError:
        raise
    except LocalBTError as exc:
        raise KBError(str(exc)) from None


# --- writing --------------------------------------------------------------------------------


def _file_holding(folder: Path, entry_id: str, *, besides: Path) -> Path | None:
    """Another entry file of ``folder`` whose id is ``entry_id`` (two would break every load)."""
    if not folder.is_dir():
        return None
    for file in sorted(folder.glob("*.json")):
        if file == besides or file.name.startswith(".") or not file.is_file():
            continue
        try:
            data = json.loads(file.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            continue
        if isinstance(data, dict) and data.get("id") == entry_id:
            return file
    return None


def dumps_entry(tree: TaskTree) -> str:
    """The canonical file text of an entry (the shared JSON writer, one trailing newline)."""
    text = treejson.dumps(tree)
    return text if text.endswith("\n") else text + "\n"


def save_entry(folder: str | Path, tree: TaskTree, *, overwrite: bool = False) -> Path:
    """Write ``tree`` as ``<folder>/<id>.json`` atomically, after checking it loads back."""
    if not tree.id:
        raise KBError(f"entry for task {tree.task!r} has no id")
    if in_installed_package(folder):
        raise KBError(
            f"{folder} is the knowledge base shipped inside the installed package: write to a"
            f" folder of your own with --kb DIR or ${KB_ENV}"
        )
    target = Path(folder) / f"{tree.id}.json"
    if target.exists() and not overwrite:
        raise KBError(f"{target}: entry {shown(tree.id)} already exists (use --force to replace it)")
    holder = _file_holding(Path(folder), tree.id, besides=target)
    if holder is not None:
        raise KBError(f"{holder}: already holds entry id {shown(tree.id)}; choose another --id or remove that file")
    text = dumps_entry(tree)
    parse_entry(text, target)  # refuse to write what load_kb would refuse to read
    return atomic_write_text(target, text)
