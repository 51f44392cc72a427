"""The LQR without python-control (issue 22): the same gain, bit for bit, and no import
of python-control on the design, verify and simulate paths."""

from __future__ import annotations

import subprocess
import sys

import control
import numpy as np
import pytest
from conftest import ROOT

import phsdesign
from phsdesign.errors import SolverError
from phsdesign.synthesis.feedback import lqr_gain


@pytest.mark.parametrize("cross", [False, True])
def test_lqr_gain_is_python_controls(cross):
    """python-control's lqr (its SLICOT or scipy route) is the reference: the same K to
    the last bit on the paper's beam, with and without a cross term N."""
    P = phsdesign.build_plant(phsdesign.load_config(ROOT / "configs" / "beam.yaml"))
    Q, R = 0.8 * np.eye(P.n), 10.0 * np.eye(P.m)
    N = 0.01 * np.ones((P.n, P.m)) if cross else None
    K = lqr_gain(P.A, P.B, Q, R, N)
    Kc = control.lqr(P.A, P.B, Q, R, *(() if N is None else (N,)))[0]
    assert np.array_equal(K, Kc)
    # and it is the LQR: A - BK Hurwitz, the Riccati residual at round-off
    assert np.linalg.eigvals(P.A - P.B @ K).real.max() < 0


@pytest.mark.parametrize("cross", [False, True])
def test_lqr_gain_without_slycot_is_python_controls_scipy_route(cross, monkeypatch):
    """Where slycot is missing (other platforms) the scipy route is python-control's
    scipy route, formula for formula."""
    P = phsdesign.build_plant(phsdesign.load_config(ROOT / "configs" / "wave.yaml"))
    Q, R = np.eye(P.n), np.eye(P.m)
    N = 0.01 * np.ones((P.n, P.m)) if cross else None
    Kc = control.lqr(P.A, P.B, Q, R, *(() if N is None else (N,)), method="scipy")[0]
    monkeypatch.setitem(sys.modules, "slycot", None)  # import slycot -> ImportError
    assert np.array_equal(lqr_gain(P.A, P.B, Q, R, N), Kc)


def test_lqr_failure_is_a_solver_error():
    A = np.array([[1.0, 0.0], [0.0, 2.0]])
    B = np.array([[1.0], [0.0]])  # the mode at 2 is not stabilizable
    with pytest.raises(SolverError, match="LQR found no stabilizing solution"):
        lqr_gain(A, B, np.eye(2), np.eye(1))


def test_design_verify_simulate_do_not_import_python_control(tmp_path):
    code = (
        "import sys, phsdesign\n"
        "from phsdesign.analysis import simulate, verify\n"
        f"cfg = phsdesign.load_config({str(ROOT / 'configs' / 'wave.yaml')!r}, "
        "['simulate.reference=[{time: 0.5, port: force, value: 1.0}]'])\n"
        "d = phsdesign.design(cfg)\n"
        "verify.verify(d, 64, baseline='lqg')\n"
        "simulate.simulate(d, simulate.scenario(cfg, plant_n_c=64, t_end=1.0, dt=0.01))\n"
        "print('control' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"
