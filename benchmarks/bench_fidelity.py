"""The model family (issue 18): which design model covers which band, and what it costs.

Timed cases:
- ``design spectral n_c=80 R_c auto (process)`` against ``design beam.yaml (process)``
  (the paper's staggered design, R_c = 10 fixed): target at most 1.5x, i.e. a ratio
  column of at least 0.67;
- ``design staggered n_c=80 R_c auto (process)``: the same R_c mode on the paper's grid.

Report (printed after the timing table, and by ``python benchmarks/bench_fidelity.py``):
method x n_c -> G error against the PDE, the frequency up to which the model is within
1 % and 1e-6, the largest relative distance of the 8 lowest closed-loop poles from the
PDE loop's, and design time (``phsdesign.analysis.fidelity.compare``; every size with
``R_c: auto``, the beam's weights of design 1 otherwise). ``--figure PATH`` also draws
the README figure.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import phsdesign

ROOT = Path(__file__).resolve().parent.parent
CFG = ROOT / "configs" / "beam.yaml"
EXE = Path(sys.executable).parent / "phsdesign"
_tmp = tempfile.mkdtemp(prefix="phsbench-fid-")

METHODS = ("staggered", "spectral", "{method: fem, degree: 1}", "{method: fem, degree: 2}")
SIZES = (20, 40, 80, 160)


def _design(*sets):
    def run():
        subprocess.run([str(EXE), "design", str(CFG), "--out", os.path.join(_tmp, "d"),
                        *[a for s in sets for a in ("--set", s)]],
                       check=True, capture_output=True, cwd=_tmp)
    return run


def _sizes(method):
    """SIZES, rounded up to what the method admits (fem p = 2: a multiple of 8)."""
    from phsdesign.spec.config import resolve_discretization, size_step
    from phsdesign.spec.yamlio import safe_load

    step = size_step(4, resolve_discretization(safe_load(method)))
    return [((n + step - 1) // step) * step for n in SIZES]


def rows():
    from phsdesign.analysis.fidelity import compare
    from phsdesign.spec.yamlio import safe_load

    cfg = phsdesign.load_config(CFG)
    out = []
    for m in METHODS:
        out += compare(cfg, [safe_load(m)], _sizes(m), overrides=["design.R_c=auto"])
    return out


def report() -> str:
    from phsdesign.analysis.fidelity import table

    return ("Model fidelity (design 1's weights, R_c: auto at every size; G on "
            "s = w (j + 0.05), w in 1e2..1e6 rad/s):\n\n" + table(rows()))


BENCHMARKS = [
    dict(name="design spectral n_c=80 R_c auto (process)",
         func=_design("plant.discretization=spectral", "design.R_c=auto"), repeat=5,
         target_s=None, baseline="design beam.yaml (process)"),
    dict(name="design staggered n_c=80 R_c auto (process)",
         func=_design("design.R_c=auto"), repeat=5, target_s=None,
         baseline="design beam.yaml (process)"),
]
REPORTS = [report]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figure", default=None, help="also write the README figure here")
    args = ap.parse_args(argv)
    from phsdesign.analysis.fidelity import table

    rs = rows()
    print(table(rs))
    if args.figure:
        from phsdesign.plots.fidelity import fidelity_figure

        fidelity_figure(rs).savefig(args.figure, dpi=130)
        print(f"wrote {args.figure}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
