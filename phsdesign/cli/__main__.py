"""``python -m phsdesign.cli``: the command-line interface."""

from . import main

main()
