"""Options that several commands take, declared once so that ranges and help texts cannot drift.

``generate`` and ``run`` steer one generation the same way (``generation_options``) and load
the same parts (``kb_option``, ``threads_option``); the ``kb`` subcommands share ``kb_option``.
Ranges and the defaults named in the help come from the constants the code itself uses.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from localbt.config import DEFAULT_THREADS, DEFAULT_VERBS, KB_ENV, THREADS_ENV
from localbt.construction.expansion import STRATEGIES
from localbt.generation.grammar import MAX_PHASES
from localbt.pipeline import (
    DEFAULT_BEST_OF,
    DEFAULT_EXPAND,
    DEFAULT_SOURCE_RANKING,
    SOURCE_RANKINGS,
)

Command = TypeVar("Command", bound=Callable[..., object])

#: Upper bounds of ``--threads`` and ``--best-of``: sanity limits, not advice.
MAX_THREADS = 256
MAX_BEST_OF = 10


def _stack(*options: Callable[[Command], Command]) -> Callable[[Command], Command]:
    """One decorator applying ``options`` so that ``--help`` lists them in the order given."""

    def apply(command: Command) -> Command:
        for option in reversed(options):
            command = option(command)
        return command

    return apply


#: Options of one generation that a jobs file may set per job (``localbt.batch.jobs.JOB_OPTIONS``),
#: by the names of ``Pipeline.generate``'s keyword arguments; ``--model`` is passed on apart.
JOB_OPTION_NAMES: tuple[str, ...] = ("source", "phases", "expand", "verbs", "profile", "repair")

_generation_stack = _stack(
    click.option("--source", metavar="KB_ID", default=None,
                 help="Source tree of the prompt, by knowledge-base id (default: retrieval "
                      "picks it)."),
    click.option("--model", default=None, metavar="NAME|PATH",
                 help="Preset name, a .gguf path, or a file in models/ (default: the default "
                      "preset, marked * by `localbt models list`)."),
    click.option("--phases", type=click.IntRange(1, MAX_PHASES), default=None,
                 help="Exactly this many phases (same as '... in N phases')."),
    click.option("--expand", type=click.Choice(STRATEGIES), default=None,
                 help=f"How non-primitive steps are expanded (default: {DEFAULT_EXPAND})."),
    click.option("--verbs", default=None, metavar="LIST",
                 help="Robot capability verbs, comma-separated (default: the profile's, "
                      f"else {','.join(DEFAULT_VERBS)})."),
    click.option("--profile", default=None, type=click.Path(dir_okay=False), metavar="FILE",
                 help="Robot profile (YAML/JSON: name, verbs, threshold) or skill palette (YAML/JSON with skills, or TreeNodesModel XML)."),
    click.option("--no-repair", "repair", is_flag=True, flag_value=False, default=None,
                 help="Keep the tree as constructed: report the steps that cannot run where "
                      "they stand (a Place with nothing held) instead of inserting the missing "
                      "Pick or removing a Drop of nothing."),
)


def generation_options(command: Command) -> Command:
    """``--source --model --phases --expand --verbs --profile --no-repair``. The command
    receives ``model`` and ``job_options``, a dict of the other six (``None`` where not given)."""

    @functools.wraps(command)
    def collect(*args: Any, **kwargs: Any) -> object:
        job_options = {name: kwargs.pop(name) for name in JOB_OPTION_NAMES}
        return command(*args, job_options=job_options, **kwargs)

    return _generation_stack(collect)  # type: ignore[arg-type]


best_of_option = click.option(
    "--best-of", "best_of", type=click.IntRange(1, MAX_BEST_OF), default=None,
    help=f"Try this many retrieved sources and keep the best answer (default: {DEFAULT_BEST_OF}).",
)

source_ranking_option = click.option(
    "--source-ranking", "source_ranking", type=click.Choice(SOURCE_RANKINGS),
    default=DEFAULT_SOURCE_RANKING, show_default=True,
    help="How retrieved sources are ordered for a task the KB lacks: 'learned' (the ranker "
    "trained on the KB's own entries) or 'retrieval' (similarity of the task lines alone).",
)

settings_option = click.option(
    "--set", "settings", multiple=True, metavar="KEY=VALUE",
    help="A generation setting (GenerationSettings), e.g. --set frequency_penalty=0.5 "
    "--set steps=3,3 --set refuse_source_subject=false; repeatable.",
)

kb_option = click.option(
    "--kb", "kb_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help=f"Knowledge-base folder (default: ${KB_ENV} or the shipped kb/).",
)

threads_option = click.option(
    "--threads", type=click.IntRange(1, MAX_THREADS), default=None,
    help=f"Decoder threads (default: ${THREADS_ENV} or {DEFAULT_THREADS}).",
)

quiet_option = click.option(
    "--quiet", "-q", is_flag=True, help="No progress lines on stderr (errors still are).")


def stderr_progress(line: str) -> None:
    """A progress line on stderr, so that stdout carries only the result."""
    click.echo(f"localbt: {line}", err=True)
