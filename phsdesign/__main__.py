"""``python -m phsdesign``: the command-line interface."""

from .cli import main

main()
