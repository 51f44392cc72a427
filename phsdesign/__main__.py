"""``python -m phsdesign``: the command-line interface."""

from . import main

main()
