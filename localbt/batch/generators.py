"""What builds a batch's pipelines, in whichever process runs its jobs.

A batch run in one process hands the runner live objects; a worker process (``--workers``) or a
cluster worker (``localbt.batch.cluster``) must build its own. A ``GeneratorFactory`` is the
picklable recipe (model name, KB folder, threads: names and paths, never loaded models), and
``open()`` gives the per-process ``Generators``: one pipeline per model, loaded on first use and
kept for every later job of that process.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from localbt.batch.runner import TreeGenerator


class Generators(Protocol):
    """The pipelines of one process: what ``run_batch`` needs, plus the manifest's view."""

    def generator_for(self, name: str | None) -> TreeGenerator: ...

    def model_identity(self, name: str | None) -> object: ...

    def describe(self) -> dict[str, Any]: ...


class GeneratorFactory(Protocol):
    """A picklable recipe for ``Generators``; equal recipes may share one process's cache."""

    def open(self) -> Generators: ...


@dataclass
class PipelineGenerators:
    """``localbt.pipeline.Pipeline`` per model name, each loaded once."""

    model: str | None
    kb_dir: Path | None
    threads: int | None
    holdout: bool = False
    pipelines: dict[str | None, Any] = field(default_factory=dict)

    def generator_for(self, name: str | None) -> TreeGenerator:
        from localbt.pipeline import Pipeline

        key = name or self.model
        if key not in self.pipelines:
            extra = {"holdout": True} if self.holdout else {}
            self.pipelines[key] = Pipeline(
                model=key, kb_dir=self.kb_dir, threads=self.threads, **extra
            )
        return self.pipelines[key]  # type: ignore[no-any-return]

    def model_identity(self, name: str | None) -> object:
        """A model name in a job's fingerprint: its name and its file's content hash."""
        from localbt.llm import presets

        return presets.identity(name or self.model)

    def describe(self) -> dict[str, Any]:
        """Each loaded pipeline's manifest description, by model name."""
        return {
            str(k): p.describe()
            for k, p in sorted(self.pipelines.items(), key=lambda kv: str(kv[0]))
        }


@dataclass(frozen=True)
class PipelineFactory:
    """The real pipelines: the CLI's ``--model``, ``--kb`` and the per-process thread count;
    ``holdout`` for measurements on tasks the KB does not hold (``Pipeline(holdout=True)``)."""

    model: str | None = None
    kb_dir: Path | None = None
    threads: int | None = None
    holdout: bool = False

    def open(self) -> PipelineGenerators:
        return PipelineGenerators(self.model, self.kb_dir, self.threads, self.holdout)
