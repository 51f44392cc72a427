"""Command-line interface (typer). Thin: parse options, call the library, print a
summary. One module per command group; :mod:`._common` holds the exit statuses, the
output modes and the options they share."""

from __future__ import annotations

from . import batch, design, digital, exact, paper, reduce, simulate, verify  # noqa: F401
from ._common import app

__all__ = ["app", "main"]


def main():
    """Entry point of the ``phsdesign`` script."""
    app()


if __name__ == "__main__":
    main()
