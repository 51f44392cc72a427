"""phsdesign paper."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from ._common import command, say


@command()
def paper(
    out: Path = typer.Option(Path("results/paper"), "--out", help="Output folder."),
    fast: bool = typer.Option(False, "--fast", envvar="PAPER_FAST",
                              help="Sample the simulations at dt = 1e-4 s (CI mode; also "
                                   "PAPER_FAST=1)."),
):
    """Reproduce every figure of the paper and results/paper/summary.md."""
    from .. import files
    from ..paper import reproduce

    t0 = time.perf_counter()
    files.check_output_dir(out)
    reproduce(out, fast=fast, log=say)
    say(f"wrote {out}/summary.md and the figures in {time.perf_counter() - t0:.1f} s")
