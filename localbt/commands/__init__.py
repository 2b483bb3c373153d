"""CLI subcommands, one module per area. Each module exposes click commands or groups."""

from __future__ import annotations

import importlib

import click

#: (module, attribute) of every top-level command, in ``--help`` order.
_COMMANDS: tuple[tuple[str, str], ...] = (
    ("localbt.commands.generate", "generate"),
    ("localbt.commands.run", "run"),
    ("localbt.commands.kb", "kb"),
    ("localbt.commands.models", "models"),
    ("localbt.commands.formats", "export"),
    ("localbt.commands.formats", "tick"),
    ("localbt.commands.formats", "validate"),
    ("localbt.commands.evaluate", "eval_cmd"),
)


def ALL_COMMANDS() -> list[click.Command]:  # noqa: N802 - reads as a constant at the call site
    """The commands whose modules exist (areas land one by one)."""
    found: list[click.Command] = []
    for module_name, attr in _COMMANDS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue
            raise
        found.append(getattr(module, attr))
    return found
