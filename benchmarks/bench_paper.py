"""``phsdesign paper`` (issue 22: make paper at most 10 s).

- ``paper (process)``: the whole command at the default dt = 1e-5 s, the three loops in
  two worker processes.
- ``paper --jobs 1 (process)``: the same in one process, one loop after the other (the
  ratio column: what the workers gain on this machine).
- ``paper --fast (process)``: the CI mode (simulations sampled at 1e-4 s).
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

EXE = Path(sys.executable).parent / "phsdesign"
_tmp = tempfile.mkdtemp(prefix="phsbench-paper-")


def _paper(*extra):
    def run():
        subprocess.run([str(EXE), "paper", "--out", os.path.join(_tmp, "p"), *extra],
                       check=True, capture_output=True, cwd=_tmp)
    return run


BENCHMARKS = [
    dict(name="paper --jobs 1 (process)", func=_paper("--jobs", "1"), repeat=2,
         warmup=False, target_s=None),
    dict(name="paper (process)", func=_paper(), repeat=2, warmup=False, target_s=10.0,
         baseline="paper --jobs 1 (process)"),
    dict(name="paper --fast (process)", func=_paper("--fast"), repeat=2, warmup=False,
         target_s=None),
]
