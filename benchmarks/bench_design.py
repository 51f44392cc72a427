"""Design pipeline timings (issue 3 targets).

- ``design beam.yaml (process)``: the whole ``phsdesign design configs/beam.yaml``
  process, plot included; target 2 s; its ratio to the bare imports of numpy,
  scipy.linalg, matplotlib, yaml and typer (issue 22: at most 1.6x; the ratio column is
  their median over this one's). The three process rows run round-robin (one run of
  each in turn), so that the ratios are side by side. The figure's matplotlib import
  runs in a forked child on the other core while the design is computed
  (phsdesign/plots/worker.py); what is left of it is the drawing after the design
  (0.08-0.1 s).
- ``design compute n_c=80``: discretize + LQR + Assump:Rc + Riccati (+ cross-check) +
  controller, in process; target 0.2 s. Baseline: the bare solver calls
  (control.lqr + scipy solve_continuous_are on the dual equation), no checks.
- ``design compute n_c=320 R_c=0.04``: issue 22's case; target 5 s, and at most the
  time of ``scipy minimum n_c=320`` (the method's bare arithmetic on the same matrices:
  scipy's CARE for the LQR and one ordered Schur form of H_M, no check): the ratio
  column must be >= 1.
- ``design n_c=320 R_c auto``: the same with the search for alpha
  (:mod:`phsdesign.synthesis.admissible`: one or two ordered Schur forms of H_M and a
  Newton continuation of Q_c; no target).
- ``design beam.yaml --no-plot (process)``: the process without the figure (the
  floor of the one above: the difference is the drawing that waits for the design).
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
    """The configs at n_c = 320 and the plant of the scipy minimum (not timed)."""
    if "320" not in _cfg:
        _cfg["320"] = phsdesign.load_config(CFG, ["plant.n_c=320", "design.R_c=0.04"])
        _cfg["320 auto"] = phsdesign.load_config(CFG, ["plant.n_c=320", "design.R_c=auto"])
        _cfg["plant 320"] = phsdesign.build_plant(_cfg["320"])


def _scipy_minimum():
    """The method's numerical minimum at n_c = 320, R_c = 0.04 I (issue 22): scipy's CARE
    for the LQR gain, one ordered Schur form of H_M and Q_c = U21 U11^-1; no check."""
    import scipy.linalg as sla

    P = _cfg["plant 320"]
    n, m = P.n, P.m
    X = sla.solve_continuous_are(P.A, P.B, 0.8 * np.eye(n), 10 * np.eye(m))
    K = np.linalg.solve(10 * np.eye(m), P.B.T @ X)
    AK = P.A - P.B @ K
    CK = -(K.T @ P.C + P.C.T @ K)
    H = np.block([[AK, 2 * 0.04 * np.eye(n)], [-CK, -AK.T]])
    _, U, _ = sla.schur(H, output="real", sort="rhp")
    return np.linalg.solve(U[:n, :n].T, U[n:, :n].T).T


def _process(*extra):
    def run():
        subprocess.run([str(EXE), "design", str(CFG), "--out", os.path.join(_tmp, "d"),
                        *extra], check=True, capture_output=True, cwd=_tmp)
    return run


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
    # side by side (round-robin): issue 22's target is the ratio of the two
    dict(name="bare imports numpy scipy.linalg matplotlib yaml typer (process)",
         func=_imports, repeat=9, target_s=None, interleave="design process"),
    dict(name="design beam.yaml (process)", func=_process(), repeat=9, target_s=2.0,
         baseline="bare imports numpy scipy.linalg matplotlib yaml typer (process)",
         interleave="design process"),
    dict(name="design beam.yaml --no-plot (process)", func=_process("--no-plot"), repeat=9,
         target_s=None, interleave="design process",
         baseline="bare imports numpy scipy.linalg matplotlib yaml typer (process)"),
    dict(name="bare solver calls n_c=80", func=_bare, repeat=7, target_s=None),
    dict(name="design compute n_c=80", func=lambda: design(cfg80), repeat=7, target_s=0.2,
         baseline="bare solver calls n_c=80"),
    dict(name="scipy minimum n_c=320", func=_scipy_minimum, setup=_setup320, repeat=3,
         target_s=None),
    dict(name="design compute n_c=320 R_c=0.04", func=lambda: design(_cfg["320"]),
         setup=_setup320, repeat=3, target_s=5.0, baseline="scipy minimum n_c=320"),
    dict(name="design n_c=320 R_c auto", func=lambda: design(_cfg["320 auto"]),
         setup=_setup320, repeat=2, warmup=False, target_s=None),
]
