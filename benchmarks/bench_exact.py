"""Timings of ``phsdesign exact`` (issue 13 targets), on the paper's beam and design 1.

- ``exact eigenfrequencies < 1e5 rad/s (beam)``: sign changes of chi(jw), Illinois
  refinement and the argument-principle certificate; target 1 s. Baseline: a scan of
  det(Phi[strains, strains]) with one scipy expm per frequency (401 points) and brentq,
  the textbook route (uncertified, and ill-conditioned at high frequency).
- ``exact frequency response 2000 frequencies``: G(jw) on 1e2..1e6 rad/s; target 0.5 s.
  Baseline: one scipy expm over the whole domain per frequency (the unstable route).
- ``exact closed-loop PDE poles < 1e5 rad/s (design 1, certified)``: seeds from the
  refined closed loop n = 200 and the exact open-loop roots, Muller, argument principle;
  target 5 s. (cxroots was measured elsewhere at 92 s for 30 roots.)
- ``exact design 1 (process, band 2.8e6, figures)``: the whole command.
- ``exact general_string.yaml (process)``: varying coefficients (issue 22: target 5 s).
- ``exact tapered beam (process, default band)``: TAPERED below, band 3.2e6 rad/s, 196
  roots (issue 22: target 30 s; 120 s before the step polynomial, the Taylor
  exponential and the coarse search of :mod:`phsdesign.analysis.pde_spectrum`).
- REPORTS: ``exact``'s estimate (made before the work, :func:`phsdesign.analysis.
  spectrum_cost.estimate_seconds`) against the time and the Magnus steps measured,
  for the general string and the tapered beam at its default band and at 1e6 rad/s
  (issue 22: within 3x).
"""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.optimize

import phsdesign
from phsdesign.analysis import pde_spectrum as PS
from phsdesign.analysis.loop import closed_loop
from phsdesign.plant import models
from phsdesign.plant.exact import ExactPlant

ROOT = Path(__file__).resolve().parent.parent
_state = {}
_tmp = tempfile.mkdtemp(prefix="phsbench-exact-")


def _setup():
    if not _state:
        cfg = phsdesign.load_config(ROOT / "configs" / "beam.yaml")
        d = phsdesign.design(cfg)
        _state.update(cfg=cfg, d=d, ctrl=d.controller(), P=ExactPlant(models.timoshenko()))
        from phsdesign.files import write_design

        write_design(d, os.path.join(_tmp, "design"), plot=False, update_latest=False)


def _eigs():
    PS.plant_spectrum(ExactPlant(models.timoshenko()), 1e5)


def _textbook_char(w, P):
    Phi = scipy.linalg.expm(P.M(np.array([1j * w]), [0.15])[0, 0] * 0.3)
    return np.linalg.det(Phi[np.ix_([0, 2], [0, 2])]).real


def _eigs_textbook():
    P = _state["P"]
    ws = np.linspace(10.0, 1e5, 401)
    f = np.array([_textbook_char(w, P) for w in ws])
    idx = np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:]))
    [scipy.optimize.brentq(_textbook_char, ws[i], ws[i + 1], args=(P,), rtol=1e-14)
     for i in idx]


W = np.logspace(2, 6, 2000)


def _fr():
    ExactPlant(models.timoshenko()).transfer(1j * W)


def _fr_textbook():
    P = _state["P"]
    for w in W:
        Phi = scipy.linalg.expm(P.M(np.array([1j * w]), [0.15])[0, 0] * 0.3)
        Z = Phi[np.ix_([0, 2], [0, 2])]
        Y = Phi[np.ix_([1, 3], [0, 2])]
        Y @ np.linalg.inv(Z)


def _closed():
    cfg, ctrl = _state["cfg"], _state["ctrl"]
    ev = np.linalg.eigvals(closed_loop(phsdesign.build_plant(cfg, 200), ctrl)[0])
    PS.closed_loop_poles(ExactPlant(models.timoshenko()), ctrl, 1e5, ev)


def _process():
    subprocess.run([sys.executable, "-m", "phsdesign.cli", "exact",
                    os.path.join(_tmp, "design")], check=True, capture_output=True, cwd=_tmp)


def _process_string():
    subprocess.run([sys.executable, "-m", "phsdesign.cli", "exact",
                    str(ROOT / "configs" / "general_string.yaml"), "--out",
                    os.path.join(_tmp, "string")], check=True, capture_output=True, cwd=_tmp)


#: The tapered beam of the estimate report: configs/beam.yaml with rho ~ (1 - z),
#: EI and I_rho ~ (1 - z)^3 (a cantilever thinning towards its tip).
TAPERED = ['plant.parameters.rho="0.0643 * (1 - z)"',
           'plant.parameters.EI="37.0116 * (1 - z)**3"',
           'plant.parameters.I_rho="2.1485e-6 * (1 - z)**3"']


def _estimates() -> str:
    """exact's estimate against what it measures (open loop, no figures)."""
    import time

    from phsdesign.analysis.exact import exact

    rows = ["| plant | band [rad/s] | estimated [s] | measured [s] | ratio | Magnus steps "
            "estimated | done |", "|---|---:|---:|---:|---:|---:|---:|"]
    cases = [("general_string.yaml", [], None), ("beam.yaml, tapered", TAPERED, None),
             ("beam.yaml, tapered", TAPERED, 1e6)]
    for name, over, band in cases:
        cfg = phsdesign.load_config(ROOT / "configs" / name.split(",")[0], over)
        t0 = time.perf_counter()
        r = exact(cfg, band=band)
        t = time.perf_counter() - t0
        w = r.work
        rows.append(f"| {name} | {r.open_loop.w_max:.3g} | {w['estimated_seconds']:.1f} | "
                    f"{t:.1f} | {t / w['estimated_seconds']:.2f} | "
                    f"{w['magnus_steps_estimated']:.3g} | {w['magnus_steps']:.3g} |")
    return "\n".join(rows)


def _process_tapered():
    args = [sys.executable, "-m", "phsdesign.cli", "exact", str(ROOT / "configs" / "beam.yaml"),
            "--out", os.path.join(_tmp, "tapered")]
    for t in TAPERED:
        args += ["--set", t]
    subprocess.run(args, check=True, capture_output=True, cwd=_tmp)


REPORTS = [_estimates]

BENCHMARKS = [
    {"name": "exact eigenfrequencies textbook scan (expm + brentq)", "func": _eigs_textbook,
     "setup": _setup, "repeat": 3},
    {"name": "exact eigenfrequencies < 1e5 rad/s (beam, certified)", "func": _eigs,
     "setup": _setup, "repeat": 5, "target_s": 1.0,
     "baseline": "exact eigenfrequencies textbook scan (expm + brentq)"},
    {"name": "exact frequency response textbook (one expm per w)", "func": _fr_textbook,
     "setup": _setup, "repeat": 3},
    {"name": "exact frequency response 2000 frequencies", "func": _fr, "setup": _setup,
     "repeat": 5, "target_s": 0.5,
     "baseline": "exact frequency response textbook (one expm per w)"},
    {"name": "exact closed-loop PDE poles < 1e5 rad/s (design 1, certified)",
     "func": _closed, "setup": _setup, "repeat": 5, "target_s": 5.0},
    {"name": "exact design 1 (process, band 2.8e6, figures)", "func": _process,
     "setup": _setup, "repeat": 2},
    {"name": "exact general_string.yaml (process)", "func": _process_string,
     "repeat": 2, "warmup": False, "target_s": 5.0},
    {"name": "exact tapered beam (process, default band)", "func": _process_tapered,
     "repeat": 1, "warmup": False, "target_s": 30.0},
]
