"""The ``localbt`` command: a click group, and the only place errors become exit codes.

Subcommands live in ``localbt/commands/`` (one module per area). The heavy libraries (llama_cpp,
torch, faiss, sentence_transformers, behaviortreepy, matplotlib) are imported only where they
are used, inside functions, and each command's module is imported only when that command runs
(``localbt.commands.LazyGroup``), so that ``localbt --help`` answers instantly.
"""

from __future__ import annotations

import sys

import click

from localbt.commands import LazyGroup
from localbt.config import VERSION
from localbt.errors import LocalBTError, one_line


@click.group(
    cls=LazyGroup,
    context_settings={"help_option_names": ["-h", "--help"]},
    invoke_without_command=True,
)
@click.version_option(VERSION, prog_name="localbt")
@click.pass_context
def cli(ctx: click.Context) -> None:
    """Turn a one-line robot task into a complete, executable behavior tree, offline."""
    if ctx.invoked_subcommand is None:  # ``localbt`` alone: the usage, and success
        click.echo(ctx.get_help())


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the group, print domain errors as one line on stderr."""
    try:
        # Outside standalone mode click *returns* the code of ``ctx.exit(n)`` / ``Exit(n)``.
        code = cli.main(args=argv, prog_name="localbt", standalone_mode=False)
    except LocalBTError as exc:
        click.echo(f"localbt: error: {one_line(str(exc))}", err=True)
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("localbt: aborted", err=True)
        return 130
    except click.ClickException as exc:
        click.echo(f"localbt: error: {exc.format_message()}", err=True)
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except KeyboardInterrupt:
        click.echo("localbt: interrupted", err=True)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # read-only or full disk, a path that vanished: name it, one line
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"localbt: error: {where}{exc.strerror or exc}", err=True)
        return 1
    except RecursionError:
        click.echo("localbt: error: input nested too deep", err=True)
        return 1
    return code if isinstance(code, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
