"""Design pipeline timings (issue 3 targets).

- ``design beam.yaml (process)``: the whole ``phsdesign design configs/beam.yaml``
  process, plot included; target 2 s; its ratio to the bare imports of numpy,
  scipy.linalg, matplotlib, yaml and typer (issue 22: at most 1.6x; the ratio column is
  their median over this one's).
- ``design compute n_c=80``: discretize + LQR + Assump:Rc + Riccati (+ cross-check) +
  controller, in process; target 0.2 s. Baseline: the bare solver calls
  (control.lqr + scipy solve_continuous_are on the dual equation), no checks.
- ``design compute n_c=320``: with an admissible alpha (found once by R_c: auto and
  then fixed); target 5 s.
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import phsdesign
from phsdesign.synthesis.pipeline import design
from phsdesign.synthesis.riccati import _scipy

ROOT = Path(__file__).resolve().parent.parent
CFG = ROOT / "configs" / "beam.yaml"
EXE = Path(sys.executable).parent / "phsdesign"
_tmp = tempfile.mkdtemp(prefix="phsbench-")

cfg80 = phsdesign.load_config(CFG)
_cfg = {}


def _setup320():
    """An admissible alpha at n_c = 320, found once by R_c: auto (not timed)."""
    if "320" not in _cfg:
        auto = design(phsdesign.load_config(CFG, ["plant.n_c=320", "design.R_c=auto",
                                                  "design.riccati.cross_check=false"]))
        _cfg["320"] = phsdesign.load_config(CFG, ["plant.n_c=320",
                                                  f"design.R_c={auto.alpha}"])


def _process():
    subprocess.run([str(EXE), "design", str(CFG), "--out", os.path.join(_tmp, "d")],
                   check=True, capture_output=True, cwd=_tmp)


def _imports():
    """The import floor of issue 22: the bare imports a design needs, python-control not
    among them."""
    subprocess.run([sys.executable, "-c", "import numpy, scipy.linalg, matplotlib, yaml, "
                    "typer"], check=True, capture_output=True, cwd=_tmp)


def _bare():
    import control
    P = phsdesign.build_plant(cfg80)
    A, B, C = P.A, P.B, P.C
    K, _, _ = control.lqr(A, B, 0.8 * np.eye(P.n), 10 * np.eye(P.m))
    AK = A - B @ K
    CK = -(K.T @ C + C.T @ K)
    _scipy(AK, 10 * np.eye(P.n), CK)


BENCHMARKS = [
    dict(name="bare imports numpy scipy.linalg matplotlib yaml typer (process)",
         func=_imports, repeat=5, target_s=None),
    dict(name="design beam.yaml (process)", func=_process, repeat=5, target_s=2.0,
         baseline="bare imports numpy scipy.linalg matplotlib yaml typer (process)"),
    dict(name="bare solver calls n_c=80", func=_bare, repeat=7, target_s=None),
    dict(name="design compute n_c=80", func=lambda: design(cfg80), repeat=7, target_s=0.2,
         baseline="bare solver calls n_c=80"),
    dict(name="design compute n_c=320", func=lambda: design(_cfg["320"]), setup=_setup320,
         repeat=3, target_s=5.0),
]
