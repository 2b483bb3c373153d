"""CLI subcommands, one module per area; ``localbt.cli`` adds every one of ``COMMANDS``."""

from __future__ import annotations

import click

from localbt.commands.evaluate import eval_cmd
from localbt.commands.formats import export, tick, validate
from localbt.commands.generate import generate
from localbt.commands.kb import kb
from localbt.commands.models import models
from localbt.commands.run import run

#: Every top-level command (``--help`` lists them by name).
COMMANDS: tuple[click.Command, ...] = (generate, run, kb, models, export, tick, validate, eval_cmd)
