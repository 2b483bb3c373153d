"""``localbt train``: teach the model the knowledge base's own procedures (a LoRA adapter)."""

from __future__ import annotations

from pathlib import Path

import click

from localbt.commands.options import kb_option, quiet_option, stderr_progress
from localbt.config import force_offline
from localbt.errors import UsageError
from localbt.training.settings import TrainSettings

#: The training settings that take fractions; the other numbers are counts.
_FLOAT_SETTINGS = frozenset({"alpha", "learning_rate", "epochs", "source_below"})


def _settings(pairs: tuple[str, ...], base: TrainSettings) -> TrainSettings:
    """``--set KEY=VALUE`` over the default settings (numbers, true/false, none)."""
    from dataclasses import fields, replace

    known = {f.name: f for f in fields(base) if f.name != "extra"}
    changes: dict[str, object] = {}
    for raw in pairs:
        key, sep, value = raw.partition("=")
        key = key.strip().replace("-", "_")
        if not sep or key not in known:
            raise UsageError(
                f"--set {raw!r}: expected KEY=VALUE with KEY one of {', '.join(sorted(known))}"
            )
        text = value.strip()
        if key in ("precision", "source_order"):
            changes[key] = text
            continue
        if key == "modules":
            changes[key] = tuple(m.strip() for m in text.split(",") if m.strip())
            continue
        if text.lower() == "none":
            changes[key] = None
            continue
        try:
            changes[key] = float(text) if key in _FLOAT_SETTINGS else int(text)
        except ValueError:
            raise UsageError(f"--set {raw!r}: {text!r} is not a number") from None
    return replace(base, **changes)  # type: ignore[arg-type]


@click.command("train")
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="The adapter file to write, NAME.lora.gguf; in models/ it answers to --model NAME.",
)
@click.option(
    "--model",
    default=None,
    metavar="NAME|PATH",
    help="Base model: a completion preset or .gguf (default: the model under the default "
    "preset's adapter).",
)
@kb_option
@click.option(
    "--all-entries",
    is_flag=True,
    help="Train on every entry, evaluation tasks included (default: they are held out, "
    "so that `localbt eval --holdout` measures tasks the model never saw).",
)
@click.option(
    "--set",
    "pairs",
    multiple=True,
    metavar="KEY=VALUE",
    help="A training setting (rank, alpha, layers, learning_rate, epochs, accumulation, "
    "sources_per_entry, source_below, source_order, max_pairs, max_tokens, seed, threads, "
    "checkpoint_every).",
)
@click.option(
    "--work",
    "work_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Checkpoint folder (default: the cache, one folder per run's inputs); a killed "
    "run started again resumes from it.",
)
@quiet_option
def train(
    out: Path,
    model: str | None,
    kb_dir: Path | None,
    all_entries: bool,
    pairs: tuple[str, ...],
    work_dir: Path | None,
    quiet: bool,
) -> None:
    """Train a LoRA adapter of the model on the knowledge base's own procedures.

    Each KB entry's procedure is the answer to the Phase-Step prompt made from its nearest other
    task, as the pipeline would prompt it. Writes OUT and its manifest OUT without .gguf + .json.
    """
    force_offline()
    settings = _settings(pairs, TrainSettings())
    from localbt.training.trainer import train as run_training

    result = run_training(
        out,
        model=model,
        kb_dir=kb_dir,
        settings=settings,
        holdout=not all_entries,
        work_dir=work_dir,
        progress=None if quiet else stderr_progress,
    )
    click.echo(f"{result.adapter}\t{result.manifest['adapter']['sha256']}")


@click.command("train-ranker")
@click.option(
    "--out",
    "out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="The ranker file to write (JSON); `localbt generate --ranker FILE` uses it.",
)
@kb_option
@click.option(
    "--all-entries",
    is_flag=True,
    help="Learn from every entry, evaluation tasks included (default: they are left out, "
    "so that `localbt eval --holdout` measures tasks the ranker never saw).",
)
@quiet_option
def train_ranker_cmd(out: Path, kb_dir: Path | None, all_entries: bool, quiet: bool) -> None:
    """Learn which retrieved procedure to adapt from the knowledge base's own entries.

    Each entry is a target and retrieval's first candidates for its task (its own task left out)
    are ranked by how many of the entry's step verbs (its actions) their steps share. Writes OUT
    and prints the cross-validated mean of that measure for retrieval's first and for the
    ranker's first.
    """
    force_offline()
    from localbt.files import atomic_write_text
    from localbt.training.ranker import train_ranker

    if not quiet:
        stderr_progress("embedding every entry's task and ranking its candidates (about a minute)")
    ranker = train_ranker(kb_dir, all_entries=all_entries)
    atomic_write_text(out, ranker.to_json())
    figures = ranker.about["cross_validated"]
    click.echo(
        f"{out}\t{ranker.about['examples']} targets\t"
        f"step verbs shared: retrieval's first {figures['retrieval_first']:.3f}, "
        f"ranker's first {figures['ranker_first']:.3f}, best candidate {figures['best_candidate']:.3f}"
    )
