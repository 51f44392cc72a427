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
    jobs: int | None = typer.Option(None, "--jobs", help="Worker processes for the three "
                                    "loops (default: 2 on 2 cores or more; 1: in this "
                                    "process). The numbers do not depend on it."),
):
    """Reproduce every figure of the paper and results/paper/summary.md."""
    from .. import files
    from ..paper import reproduce

    t0 = time.perf_counter()
    files.check_replaceable_dir(out, "paper")
    if jobs is not None:
        from ..batch.executor import check_jobs

        jobs = check_jobs(jobs)
    reproduce(out, fast=fast, log=say, jobs=jobs)
    say(f"wrote {out}/summary.md and the figures in {time.perf_counter() - t0:.1f} s")
