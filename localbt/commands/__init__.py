"""CLI subcommands, one module per area, loaded only when their command runs.

``localbt --help`` and ``localbt validate FILE`` must answer in well under a second: importing
every command module up front pulls in the pipeline, the evaluation runner and the construction
stage (about 0.13 s before any work). ``LazyGroup`` therefore imports a command's module on
``get_command`` and lists the commands from ``COMMANDS`` without importing them.
"""

from __future__ import annotations

import importlib

import click

#: name -> (module, attribute, summary shown by ``localbt --help``; the command's own first
#: help sentence, kept equal to it by tests/test_cli_startup.py).
COMMANDS: dict[str, tuple[str, str, str]] = {
    "generate": (
        "localbt.commands.generate",
        "generate",
        "Generate the behavior tree of TASK, e.g.",
    ),
    "run": (
        "localbt.commands.run",
        "run",
        "Generate a tree for every job of JOBS (.txt, .jsonl or .yaml) into DIR.",
    ),
    "merge": (
        "localbt.commands.merge",
        "merge",
        "Merge the output folders of `run --shard K/N` (all N of them) into one batch folder.",
    ),
    "kb": (
        "localbt.commands.kb",
        "kb",
        "Knowledge base: build the index, list, show, search, add and import source trees.",
    ),
    "models": (
        "localbt.commands.models",
        "models",
        "The packaged models (presets) and your own GGUF files in models/.",
    ),
    "export": (
        "localbt.commands.formats",
        "export",
        "Write TREE as json, xml (BehaviorTree.CPP v4), txt (Phase-Step), ascii, dot, svg or png.",
    ),
    "tick": (
        "localbt.commands.formats",
        "tick",
        "Tick TREE with stub leaves (Actions succeed) and print every leaf's status in order.",
    ),
    "validate": (
        "localbt.commands.formats",
        "validate",
        "Check that FILE (tree JSON or BehaviorTree.CPP XML) reads as a valid tree: one line.",
    ),
    "train": (
        "localbt.commands.train",
        "train",
        "Train a LoRA adapter of the model on the knowledge base's own procedures.",
    ),
    "train-ranker": (
        "localbt.commands.train",
        "train_ranker_cmd",
        "Learn which retrieved procedure to adapt from the knowledge base's own entries.",
    ),
    "eval": (
        "localbt.commands.evaluate",
        "eval_cmd",
        "Reproduce the paper's ablation (Tables 4 and 5) and measure quality beyond it.",
    ),
}


def summary_command(name: str) -> click.Command:
    """A stand-in command carrying only the summary of ``name`` (for the help table)."""
    return click.Command(name, help=COMMANDS[name][2])


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(COMMANDS) | set(self.commands))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in COMMANDS:
            module, attr, _ = COMMANDS[cmd_name]
            self.add_command(getattr(importlib.import_module(module), attr), cmd_name)
        return self.commands.get(cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command table of ``--help`` from ``COMMANDS``, importing no command module."""
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            listed = self.commands.get(name) or summary_command(name)
            rows.append((name, listed.get_short_help_str(limit)))
        with formatter.section("Commands"):
            formatter.write_dl(rows)
