"""Reading batch job files (``.txt``, ``.jsonl``, ``.yaml``) into validated jobs.

A bad line never stops the batch: it becomes a ``Job`` with ``error`` set (and its line number),
which the batch records while the other jobs run. Only a file that cannot be read at all (missing,
not UTF-8, not a YAML list) is an error for the whole batch.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from localbt.construction.expansion import STRATEGIES
from localbt.errors import FormatError, UsageError, shown
from localbt.files import TextFileKind, read_text_file, yaml_error
from localbt.generation.grammar import MAX_PHASES
from localbt.text import slug

#: Per-job options a jobs file may set; each overrides the batch-wide option of the same name.
JOB_OPTIONS: frozenset[str] = frozenset(
    {"source", "phases", "expand", "verbs", "model", "profile", "repair"}
)
_ID_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")

#: A jobs file: a missing one is a usage error, one that is not UTF-8 a format error.
JOBS_FILE = TextFileKind(
    missing="jobs file {path} does not exist",
    directory="jobs file {path} is a directory",
    unreadable="cannot read jobs file {path}: {reason}",
    not_utf8="{path}:{line}: not UTF-8 (byte 0x{byte:02x})",
    error=UsageError,
)


@dataclass(frozen=True)
class Job:
    """One task of a batch. ``error`` is set when the job's line is invalid."""

    id: str
    task: str
    line: int
    options: Mapping[str, Any] = field(default_factory=dict)
    error: str | None = None


def default_job_id(line: int, task: str) -> str:
    """Deterministic id from the line number and the task: ``003-make-coffee``.

    The slug is ASCII (accents dropped), lowercase, at most 40 characters of whole words, and
    ``task`` when the task has no letter or digit.
    """
    return f"{line:03d}-{slug(task, 40, empty='task')}"


def check_job_id(raw: object) -> str:
    """Refuse ids that could escape the output folder or clash with localbt's own files."""
    if not isinstance(raw, str) or not raw:
        raise ValueError(f"id must be a non-empty string, got {shown(raw)}")
    if not _ID_RE.fullmatch(raw) or raw in {"summary.json", "manifest.json"}:
        raise ValueError(
            f"invalid id {shown(raw)}: use letters, digits, '.', '_' and '-' (max 100), "
            "starting with a letter or digit"
        )
    return raw


def check_options(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Validate per-job (or batch-wide) options; raises ``ValueError`` naming the option."""
    unknown = sorted(set(raw) - JOB_OPTIONS, key=str)
    if unknown:
        raise ValueError(
            f"unknown option {shown(unknown[0])} (known: {', '.join(sorted(JOB_OPTIONS))})"
        )
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if value is None:
            continue
        if key == "phases":
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_PHASES:
                raise ValueError(f"phases must be a whole number from 1 to {MAX_PHASES}, got {shown(value)}")
        elif key == "expand":
            if value not in STRATEGIES:
                raise ValueError(f"expand must be one of {', '.join(STRATEGIES)}, got {shown(value)}")
        elif key == "verbs":
            if isinstance(value, str):
                value = [v.strip() for v in value.split(",")]
            if not isinstance(value, list) or not value or not all(
                isinstance(v, str) and v.strip() for v in value
            ):
                raise ValueError(f"verbs must be a comma-separated string or a list of verbs, got {shown(value)}")
            value = ",".join(v.strip().lower() for v in value)
        elif key == "repair":
            if not isinstance(value, bool):
                raise ValueError(f"repair must be true or false, got {shown(value)}")
            if value:
                continue  # the default: left out, so the job's fingerprint stays the same
        elif not isinstance(value, str) or not value.strip():
            raise ValueError(f"{key} must be a non-empty string, got {shown(value)}")
        out[key] = value
    return out


def _job_from_mapping(obj: object, line: int, where: str) -> Job:
    if not isinstance(obj, Mapping):
        return Job(f"{line:03d}-invalid", "", line, error=f"{where}: expected an object with 'task'")
    task = obj.get("task")
    raw_id = obj.get("id")
    fallback_id = f"{line:03d}-invalid"
    if not isinstance(task, str) or not task.strip():
        return Job(
            raw_id if isinstance(raw_id, str) and _ID_RE.fullmatch(raw_id) else fallback_id,
            _printable(task) if isinstance(task, str) else "",
            line,
            error=f"{where}: blank or missing 'task'",
        )
    task = task.strip()
    try:
        job_id = check_job_id(raw_id) if raw_id is not None else default_job_id(line, task)
    except ValueError as exc:
        return Job(fallback_id, _printable(task), line, error=f"{where}: {exc}")
    try:
        options = check_options({k: v for k, v in obj.items() if k not in {"id", "task"}})
    except ValueError as exc:
        return Job(job_id, _printable(task), line, error=f"{where}: {exc}")
    for name, value in [("task", task), *options.items()]:
        if isinstance(value, str) and not _is_printable(value):
            return Job(job_id, _printable(task), line, error=f"{where}: {name} holds a lone surrogate (not text)")
    return Job(job_id, task, line, options)


def _is_printable(text: str) -> bool:
    """Whether ``text`` can be written as UTF-8 (JSON's ``\\ud800`` escapes decode to lone surrogates)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _printable(text: str) -> str:
    """``text`` with lone surrogates escaped, so a summary can always record it."""
    return text if _is_printable(text) else text.encode("utf-8", "backslashreplace").decode("utf-8")


def read_jobs(path: str | Path) -> list[Job]:
    """Jobs of a ``.txt`` (one task a line; blank lines and ``#`` comments skipped), ``.jsonl``
    (one object a line) or ``.yaml``/``.yml`` (a list of objects, or ``{jobs: [...]}``) file.
    Duplicate ids make the later jobs invalid."""
    p = Path(path)
    text = read_text_file(p, JOBS_FILE)
    suffix = p.suffix.lower()
    jobs: list[Job] = []
    if suffix == ".txt":
        for n, raw in enumerate(text.splitlines(), 1):
            task = raw.strip()
            if not task or task.startswith("#"):
                continue
            jobs.append(Job(default_job_id(n, task), task, n))
    elif suffix == ".jsonl":
        for n, raw in enumerate(text.splitlines(), 1):
            if not raw.strip() or raw.lstrip().startswith("#"):
                continue
            where = f"{p.name}:{n}"
            try:
                obj = json.loads(raw)
            except json.JSONDecodeError as exc:
                jobs.append(
                    Job(f"{n:03d}-invalid", "", n, error=f"{where}:{exc.colno}: invalid JSON: {exc.msg}")
                )
                continue
            except (ValueError, RecursionError) as exc:  # a 5000-digit number, nesting too deep
                reason = "nested too deep" if isinstance(exc, RecursionError) else str(exc)[:120]
                jobs.append(Job(f"{n:03d}-invalid", "", n, error=f"{where}: invalid JSON: {reason}"))
                continue
            jobs.append(_job_from_mapping(obj, n, where))
    elif suffix in {".yaml", ".yml"}:
        jobs = _read_yaml_jobs(p, text)
    else:
        raise UsageError(f"jobs file {p}: unknown type {suffix or '(none)'!r}; use .txt, .jsonl or .yaml")
    return _mark_duplicates(jobs)


def _read_yaml_jobs(p: Path, text: str) -> list[Job]:
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except RecursionError:
        raise FormatError(f"{p}: invalid YAML: nested too deep") from None
    except (yaml.YAMLError, ValueError) as exc:  # ValueError: an escape past U+10FFFF
        raise FormatError(yaml_error(exc, p, text)) from None
    if root is None:
        return []
    if isinstance(root, yaml.MappingNode):
        items = [v for k, v in root.value if isinstance(k, yaml.ScalarNode) and k.value == "jobs"]
        if not items:
            raise FormatError(f"{p}: expected a list of jobs or a mapping with 'jobs'")
        root = items[0]
    if not isinstance(root, yaml.SequenceNode):
        raise FormatError(f"{p}: expected a list of jobs")
    jobs = []
    for item in root.value:
        line = item.start_mark.line + 1
        try:
            obj = yaml.safe_load(yaml.serialize(item))
        except (yaml.YAMLError, ValueError, RecursionError) as exc:
            reason = "nested too deep" if isinstance(exc, RecursionError) else str(exc)[:120]
            jobs.append(Job(f"{line:03d}-invalid", "", line, error=f"{p.name}:{line}: {reason}"))
            continue
        if isinstance(obj, str):
            obj = {"task": obj}
        jobs.append(_job_from_mapping(obj, line, f"{p.name}:{line}"))
    return jobs


def _mark_duplicates(jobs: list[Job]) -> list[Job]:
    first_line: dict[str, int] = {}
    out = []
    for job in jobs:
        if job.error is None and job.id in first_line:
            job = Job(
                f"{job.line:03d}-duplicate",
                job.task,
                job.line,
                job.options,
                error=f"line {job.line}: duplicate id {shown(job.id)} (first on line {first_line[job.id]})",
            )
        elif job.error is None:
            first_line[job.id] = job.line
        out.append(job)
    return out
