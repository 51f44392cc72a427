"""The standard observer-based design (the LQG baseline of the spillover comparison).

The same state feedback K as the SPR-PH design, and the observer gain of the dual LQR
on the design model: L = S C^T R^-1 with A S + S A^T - S C^T R^-1 C S + Q = 0 (the L
of ``control.lqr(A.T, C.T, Q, R)[0].T``). It is an ordinary controller
(:class:`~phsdesign.controller.Controller`, kind "lqg") without a port-Hamiltonian
form: A_c = A - B K - L C, B_y = L, B_r = B, C_c = K, D_c = 0.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ..controller import Controller
from ..errors import SolverError
from ..plant.discretize import PHSystem
from ..spec import config as config_mod


def lqg_controller(cfg: dict, model: PHSystem, K: np.ndarray) -> tuple[Controller, dict]:
    """The LQG baseline for the design model ``model`` with state feedback ``K``.

    Weights from ``verify.baseline: {Q:, R:}``, defaulting to ``design.lqr`` Q and R.
    Returns (controller, info).
    """
    bl = cfg["verify"]["baseline"]
    lqr = cfg["design"]["lqr"]
    qv = bl["Q"] if bl["Q"] is not None else lqr["Q"]
    rv = bl["R"] if bl["R"] is not None else lqr["R"]
    qkey = "verify.baseline.Q" if bl["Q"] is not None else "design.lqr.Q"
    rkey = "verify.baseline.R" if bl["R"] is not None else "design.lqr.R"
    Q = config_mod.weight_matrix(qv, model.n, qkey, energy=model.Q)
    R = config_mod.weight_matrix(rv, model.m, rkey, definite=True)
    A, B, C = model.A, model.B, model.C
    try:
        S = sla.solve_continuous_are(A.T, C.T, Q, R)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        raise SolverError(f"LQG baseline: the dual LQR Riccati equation has no solution "
                          f"({' '.join(str(exc).split())})") from None
    L = S @ C.T @ np.linalg.inv(R)
    a = float(np.linalg.eigvals(A - L @ C).real.max())
    info = {"Q": qv, "R": rv, "Q_key": qkey, "R_key": rkey, "spectral_abscissa_A_LC": a}
    ctrl = Controller(Ac=A - B @ K - L @ C, By=L, Br=B, Cc=K, Dc=np.zeros((model.m, model.m)),
                      input_names=model.output_names, output_names=model.input_names,
                      ports=model.input_names, name=f"{cfg['name']}-lqg", kind="lqg",
                      info={"design_n_c": model.n, "lqg": info})
    return ctrl, info
