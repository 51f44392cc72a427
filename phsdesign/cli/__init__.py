"""Command-line interface (typer). Thin: parse options, call the library, print a
summary. One module per command group; :mod:`._common` holds the exit statuses, the
output modes and the options they share."""

from __future__ import annotations

from . import batch, design, digital, exact, paper, reduce, simulate, verify  # noqa: F401
from ._common import app

__all__ = ["app", "main", "run"]


def run(args=None) -> int:
    """Run the CLI on ``args`` (default: ``sys.argv[1:]``); the exit status, with its
    ending (error line, JSON document) written. Raises nothing but what ``--debug``
    lets through."""
    return app(args=args, prog_name="phsdesign", standalone_mode=False)


def main():
    """Entry point of the ``phsdesign`` script (the same as :func:`phsdesign.main`)."""
    from .. import main as entry

    entry()


if __name__ == "__main__":
    main()
