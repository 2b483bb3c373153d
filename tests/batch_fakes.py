"""A picklable generator factory for batch tests that cross processes (``--workers``, Dask).

Its generator runs the real Phase-Step fragment code (prompt, grammar, read-back, call records)
against the scripted ``FakeDecoder``, so a job takes milliseconds and its files (tree.json,
tree.xml, tree.txt, calls.jsonl) are real ones. A task containing ``FAIL`` is a job error; one
containing ``CRASH`` ends the worker process (native-crash stand-in) when ``crash`` is set; one
containing ``SLOW`` takes ``SLOW_SECONDS``, so jobs finish out of order.
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass, field
from typing import Any

from paper_trees import WHEEL

from localbt.errors import DecodeError
from localbt.generation.fragment import generate_fragment
from localbt.llm.fake import FakeDecoder
from localbt.taskspec import parse_task
from localbt.tree import TaskTree

SLOW_SECONDS = 0.5
_TARGET = re.compile(r"Target Task: (.*)\nProcedures:\n$")


def scripted_answer(prompt: str) -> str:
    """Two phases built from the target task's words: deterministic, different per task."""
    match = _TARGET.search(prompt)
    words = [w for w in re.findall(r"[A-Za-z]+", match.group(1) if match else "") if len(w) > 2]
    words = (words or ["item"])[:3]
    first = ";\n".join(f"Step {n}. Pick the {w}" for n, w in enumerate(words, 1))
    second = ";\n".join(f"Step {n}. Place the {w}" for n, w in enumerate(words, 1))
    return f"Phase 1.\n{first}.\nPhase 2.\n{second}.\n"


@dataclass
class Result:
    tree: TaskTree
    calls: list[Any]


class FakePipeline:
    """Stands in for ``localbt.pipeline.Pipeline`` (same constructor keywords), scripted."""

    def __init__(
        self,
        model: str | None = None,
        kb_dir: Any = None,
        threads: int | None = None,
        crash: bool = False,
    ) -> None:
        self.decoder = FakeDecoder(scripted_answer, model_id=f"fake-{model or 'default'}")
        self.threads = threads
        self.crash = crash

    def generate(self, task: str, **options: Any) -> Result:
        if "FAIL" in task:
            raise DecodeError(f"model gave nothing for {task!r}")
        if "CRASH" in task and self.crash:
            os._exit(3)
        if "SLOW" in task:  # finishes after the jobs behind it
            time.sleep(SLOW_SECONDS)
        first = len(self.decoder.calls)
        tree = generate_fragment(
            parse_task(task), WHEEL, self.decoder, phases=options.get("phases"), score=0.5
        )
        return Result(tree, list(self.decoder.calls[first:]))

    def describe(self) -> dict[str, Any]:
        return {"model": {"id": self.decoder.model_id}, "threads": self.threads}


@dataclass
class ScriptedGenerators:
    """One ``FakePipeline`` per model name, made on first use, as the real ones are."""

    crash: bool
    threads: int | None
    made: dict[str | None, FakePipeline] = field(default_factory=dict)

    def generator_for(self, name: str | None) -> FakePipeline:
        if name not in self.made:
            self.made[name] = FakePipeline(name, threads=self.threads, crash=self.crash)
        return self.made[name]

    def model_identity(self, name: str | None) -> object:
        return {"name": name or "fake"}

    def describe(self) -> dict[str, Any]:
        return {
            str(k): p.describe() for k, p in sorted(self.made.items(), key=lambda kv: str(kv[0]))
        }


@dataclass(frozen=True)
class ScriptedFactory:
    """The picklable recipe: a worker process builds its own ``ScriptedGenerators``."""

    crash: bool = False
    threads: int | None = None

    def open(self) -> ScriptedGenerators:
        return ScriptedGenerators(self.crash, self.threads)


_SECONDS = re.compile(rb'"seconds": [0-9.eE+-]+')
_STAMPS = re.compile(rb'"(started|finished)": "[^"]*"')


def folder_bytes(out: Any) -> dict[str, bytes]:
    """Every file of a batch folder by relative path, byte for byte, except the timings: each
    job's ``seconds`` in summary.json and the manifest's ``started`` and ``finished``."""
    from pathlib import Path

    root = Path(out)
    files: dict[str, bytes] = {}
    for path in sorted(root.rglob("*")):
        if path.is_file():
            data = path.read_bytes()
            if path.parent == root and path.name == "summary.json":
                data = _SECONDS.sub(b'"seconds": 0', data)
            if path.parent == root and path.name == "manifest.json":
                data = _STAMPS.sub(rb'"\1": ""', data)
            files[str(path.relative_to(root))] = data
    return files
