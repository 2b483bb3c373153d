"""The output folder of a batch: who may write it, which folders localbt made, which jobs are done.

* A lock (``fcntl.flock`` on ``DIR/.localbt.lock``) is held while a batch writes ``DIR``, so two
  runs into one folder never interleave: the second is refused at once.
* Every folder localbt makes holds a marker, ``.localbt-job.json``, which also records the job's
  fingerprint (a digest of its task, options, model and the program version). ``--force`` replaces
  only marked folders; ``--resume`` skips a job only when its fingerprint matches and every file
  is complete and parses.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import shutil
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from localbt import xmlsafe
from localbt.config import VERSION
from localbt.errors import LocalBTError, XMLImportError
from localbt.files import atomic_write_text

LOCK_FILE = ".localbt.lock"
MARKER_FILE = ".localbt-job.json"
MARKER_FORMAT = "localbt.job/1"
TREE_FILES: tuple[str, ...] = ("tree.json", "tree.xml", "tree.txt", "calls.jsonl")
#: Everything localbt itself writes into a job folder.
JOB_FILES: frozenset[str] = frozenset({*TREE_FILES, "tree.svg", MARKER_FILE})
#: Temporary files localbt writes at the top of ``DIR`` (``.summary.json.<random>.tmp``).
TOP_FILES: tuple[str, ...] = ("summary.json", "manifest.json")


class OutputInUse(LocalBTError):
    """Another localbt run holds the output folder's lock."""


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``DIR/.localbt.lock`` for the duration; refuse at once when another run holds it."""
    fh = open(out / LOCK_FILE, "a+b")  # noqa: SIM115 - held for the whole block
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputInUse(f"{out} is in use by another localbt run") from None
        yield
    finally:
        fh.close()  # closing releases the lock


def fingerprint(task: str, options: Mapping[str, Any], model: object) -> str:
    """What a job's files depend on: its task, its merged options, the model and the version."""
    spec = {
        "format": MARKER_FORMAT,
        "version": VERSION,
        "task": task,
        "options": dict(sorted(options.items())),
        "model": model,
    }
    data = json.dumps(spec, sort_keys=True, ensure_ascii=True, default=str)
    return hashlib.sha256(data.encode("ascii")).hexdigest()


def mark(folder: Path, job_id: str, print_: str | None) -> None:
    """Claim ``folder`` as localbt's and record what its files were made from."""
    body = {"format": MARKER_FORMAT, "id": job_id, "fingerprint": print_}
    atomic_write_text(folder / MARKER_FILE, json.dumps(body, sort_keys=True) + "\n")


def _marker(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / MARKER_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("format") == MARKER_FORMAT else None


def is_ours(folder: Path) -> bool:
    """A real folder (not a symlink) that localbt made: marked, or holding only localbt's files
    (a batch of an older version, before markers)."""
    if folder.is_symlink() or not folder.is_dir():
        return False
    if _marker(folder) is not None:
        return True
    try:
        names = {p.name for p in folder.iterdir()}
    except OSError:
        return False
    return names <= JOB_FILES


def check_replaceable(folder: Path) -> None:
    """Refuse, in one line, to replace a path localbt did not make."""
    if folder.is_symlink():
        raise LocalBTError(
            f"{folder} is a symlink, not a job folder of localbt: remove it or use another --out"
        )
    if folder.exists() and not folder.is_dir():
        raise LocalBTError(
            f"{folder} is a file, not a job folder of localbt: remove it or use another --out"
        )
    if folder.exists() and not is_ours(folder):
        raise LocalBTError(
            f"{folder} was not made by localbt (no {MARKER_FILE}): remove it or use another --out"
        )


def is_complete(folder: Path, print_: str | None) -> bool:
    """Whether ``folder`` holds a finished job made from the same inputs: the fingerprint matches,
    tree.json and tree.xml parse, tree.txt is not empty and every file is present."""
    if folder.is_symlink() or not folder.is_dir():
        return False
    marker = _marker(folder)
    if marker is None or marker.get("fingerprint") != print_:
        return False
    if not all((folder / name).is_file() for name in TREE_FILES):
        return False
    try:
        json.loads((folder / "tree.json").read_text(encoding="utf-8"))
        xmlsafe.parse(
            (folder / "tree.xml").read_text(encoding="utf-8"), source=str(folder / "tree.xml")
        )
        return bool((folder / "tree.txt").read_text(encoding="utf-8").strip())
    except (OSError, ValueError, RecursionError, XMLImportError):
        return False


def clear_leftovers(out: Path, partial_prefix: str, old_prefix: str) -> None:
    """Remove what a killed run of localbt left: its partial and old job folders (marked, real
    folders only) and its temporary summary and manifest files. Nothing else is touched."""
    for leftover in out.iterdir():
        name = leftover.name
        if name.startswith((partial_prefix, old_prefix)):
            if is_ours(leftover):
                shutil.rmtree(leftover)
        elif name.endswith(".tmp") and any(name.startswith(f".{top}.") for top in TOP_FILES):
            if leftover.is_file() and not leftover.is_symlink():
                leftover.unlink()


def remove_own(folder: Path) -> None:
    """Remove a folder localbt made, after checking that it did (see ``check_replaceable``)."""
    if folder.exists() or folder.is_symlink():
        check_replaceable(folder)
        shutil.rmtree(folder)
