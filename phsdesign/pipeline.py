"""The design pipeline (paper Section 3): K, Assump:Rc, Q_c, the SPR-PH controller.

``design(cfg)`` runs discretize -> LQR (or a given K) -> Assump:A_BK -> Assump:Rc
(with ``R_c: auto`` choosing alpha by bisection) -> (AREFinal) -> (JcBcL) and returns a
:class:`Design` holding every matrix and every diagnostic a reviewer needs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import config as config_mod
from .controller import SPRController, build_controller, kyp_certificate, matching_errors
from .discretize import PHSystem
from .errors import AssumptionError, SolverError
from .feedback import check_hurwitz, lqr_gain, load_gain, spectral_abscissa
from .riccati import RiccatiResult, hamiltonian, solve_spr_are

#: Assump:Rc is taken to fail when an eigenvalue of H_M has |Re| below this multiple of
#: ||H_M||_1. Dense eigenvalues of a non-normal matrix are exact to about
#: eps * ||H|| * cond; imaginary eigenvalues in Jordan blocks (where they appear as alpha
#: crosses its bound) split by about sqrt(eps) * ||H||, so the tolerance sits above that.
IMAG_AXIS_RTOL = 1e-8
#: Cross-check by a second Riccati method up to this size (issue: n_c <= 400).
CROSS_CHECK_MAX_N = 400
CROSS_CHECK_RTOL = 1e-8


@dataclass(frozen=True)
class RcCheck:
    """Result of the Assump:Rc test for one alpha."""

    alpha: float
    admissible: bool
    distance: float  # min |Re lambda(H_M)|
    relative_distance: float  # distance / ||H_M||_1
    n_rhp: int


def check_rc(A_K, C_K, alpha: float, rtol: float = IMAG_AXIS_RTOL) -> RcCheck:
    """Assump:Rc for R_c = alpha I: H_M has no eigenvalue within rtol*||H_M|| of iR."""
    n = A_K.shape[0]
    H = hamiltonian(A_K, alpha * np.eye(n), C_K)
    ev = np.linalg.eigvals(H)
    d = float(np.min(np.abs(ev.real)))
    nH = float(np.linalg.norm(H, 1))
    n_rhp = int(np.sum(ev.real > rtol * nH))
    ok = d > rtol * nH and n_rhp == n
    return RcCheck(alpha=float(alpha), admissible=bool(ok), distance=d,
                   relative_distance=d / nH, n_rhp=n_rhp)


def admissible_alpha_bound(A_K, C_K, start: float = 1.0, rel: float = 1e-3,
                           max_expand: int = 60) -> tuple[float, float]:
    """Bracket [lo, hi] of the largest admissible alpha (R_c = alpha I), by bisection.

    Small alpha is always admissible when A_K is Hurwitz (H_M tends to the block
    triangular [[A_K, 0], [-C_K, -A_K^T]]), so the search starts from ``start`` and
    expands the bracket by factors of 4, then bisects in log scale until hi/lo < 1 + rel.
    The admissible set is assumed to be an interval (0, alpha*); only the bracket's
    ends are certified. Returns (lo, hi) with lo admissible and hi not; hi = inf when
    no inadmissible alpha was found.
    """
    lo, hi = None, None
    a = float(start)
    if check_rc(A_K, C_K, a).admissible:
        lo = a
        for _ in range(max_expand):
            a *= 4.0
            if not check_rc(A_K, C_K, a).admissible:
                hi = a
                break
            lo = a
        else:
            return lo, float("inf")
    else:
        hi = a
        for _ in range(max_expand):
            a /= 4.0
            if check_rc(A_K, C_K, a).admissible:
                lo = a
                break
            hi = a
        else:
            return 0.0, hi
    while hi / lo > 1.0 + rel:
        mid = np.sqrt(lo * hi)
        if check_rc(A_K, C_K, mid).admissible:
            lo = mid
        else:
            hi = mid
    return lo, hi


@dataclass(frozen=True)
class Design:
    """An observer-based SPR-PH controller and everything needed to check it."""

    config: dict
    plant: PHSystem
    K: np.ndarray
    alpha: float
    controller: SPRController
    riccati: RiccatiResult
    diagnostics: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def L(self) -> np.ndarray:
        return self.controller.L

    @property
    def Ac(self) -> np.ndarray:
        """A - B K - L C (= (J_c - R_c) Q_c)."""
        P = self.plant
        return P.A - P.B @ self.K - self.L @ P.C

    def controller_ss(self):
        """The controller as a ``control.StateSpace``.

        Inputs [y, r] (plant output and reference), output y_c = K x_hat
        (= B_c^T Q_c x_hat), states x_hat; the plant input is u = r - y_c.
        """
        import control

        P = self.plant
        m = P.m
        Bss = np.hstack([self.L, P.B])
        D = np.zeros((m, 2 * m))
        ins = [f"y[{i}]" for i in range(m)] + [f"r[{i}]" for i in range(m)]
        outs = [f"yc[{i}]" for i in range(m)]
        return control.ss(self.Ac, Bss, self.K, D, inputs=ins, outputs=outs,
                          name=f"{self.config.get('name', 'design')}-controller")

    def arrays(self) -> dict:
        """The design.npz contract."""
        out = self.plant.arrays()
        c = self.controller
        out.update({"K": self.K, "L": c.L, "Qc": c.Qc, "Jc": c.Jc, "Rc": c.Rc, "Bc": c.Bc,
                    "Ac": self.Ac, "alpha": np.float64(self.alpha)})
        return out

    def summary(self) -> dict:
        """The design.json summary (without versions and hash, added by io)."""
        P = self.plant
        lqr = self.config["design"]["lqr"]
        return {
            "name": self.config["name"],
            "model": self.config["plant"]["model"],
            "n_c": P.n,
            "N_elements": P.N,
            "h": P.h,
            "n_inputs": P.m,
            "inputs": list(P.input_names),
            "weights": {"Q_LQR": lqr["Q"], "R_LQR": lqr["R"], "N_LQR": lqr["N"],
                        "K_file": self.config["design"]["K"]},
            "alpha": self.alpha,
            **self.diagnostics,
            "timings_s": dict(self.timings),
        }


def _weights(cfg, P):
    lqr = cfg["design"]["lqr"]
    Q = config_mod.weight_matrix(lqr["Q"], P.n, "design.lqr.Q")
    R = config_mod.weight_matrix(lqr["R"], P.m, "design.lqr.R", definite=True)
    N = lqr["N"]
    if N is not None:
        N = np.asarray(N, dtype=float)
        if N.shape != (P.n, P.m):
            from .errors import ConfigError
            raise ConfigError("design.lqr.N", f"a {P.n}x{P.m} matrix", f"shape {N.shape}")
    return Q, R, N


def state_feedback(cfg, P: PHSystem) -> np.ndarray:
    """K from ``design.K`` (file) or LQR with ``design.lqr`` weights."""
    if cfg["design"]["K"] is not None:
        return load_gain(cfg["design"]["K"], (P.m, P.n))
    Q, R, N = _weights(cfg, P)
    return lqr_gain(P.A, P.B, Q, R, N)


def design(cfg, n_c: int | None = None, plant: PHSystem | None = None) -> Design:
    """Run the design pipeline on a resolved config (or a path to a YAML file).

    Raises
    ------
    ConfigError
        Bad input.
    AssumptionError
        Assump:A_BK or Assump:Rc fails, or A - L C is not Hurwitz.
    SolverError
        No Riccati solution passes the residual / definiteness / cross checks.
    """
    if not isinstance(cfg, dict):
        cfg = config_mod.load_config(cfg)
    t = {}
    t0 = time.perf_counter()
    P = plant if plant is not None else config_mod.build_plant(cfg, n_c)
    A, B, C = P.A, P.B, P.C
    t["discretize"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    K = state_feedback(cfg, P)
    A_K = A - B @ K
    abs_A = spectral_abscissa(A)
    abs_AK = check_hurwitz(A_K, "A - B K", "A_BK")
    C_K = -(K.T @ C + C.T @ K)
    t["feedback"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    dcfg = cfg["design"]
    rc_info = {}
    if dcfg["R_c"] == "auto":
        lo, hi = admissible_alpha_bound(A_K, C_K)
        alpha = dcfg["R_c_auto"]["safety"] * lo if np.isfinite(hi) else 1.0
        rc_info = {"R_c_mode": "auto", "admissible_alpha_below": hi,
                   "admissible_alpha_certified": lo,
                   "R_c_auto_safety": dcfg["R_c_auto"]["safety"]}
        chk = check_rc(A_K, C_K, alpha)
        if not chk.admissible:  # the admissible set is not an interval
            raise AssumptionError(
                f"Assumption Rc fails: R_c auto chose alpha = {alpha:.4g} inside the "
                f"bracket (0, {lo:.4g}] but H_M has eigenvalues on the imaginary axis there")
    else:
        alpha = float(dcfg["R_c"])
        rc_info = {"R_c_mode": "fixed"}
        chk = check_rc(A_K, C_K, alpha)
        if not chk.admissible:
            lo, hi = admissible_alpha_bound(A_K, C_K, start=alpha)
            raise AssumptionError(
                f"Assumption Rc fails: H_M has eigenvalues on the imaginary axis for "
                f"R_c = {alpha:g} I at n_c = {P.n} (min |Re lambda| = {chk.distance:.2e}, "
                f"{chk.relative_distance:.1e} of ||H_M||); admissible alpha < {hi:.3g} "
                f"(alpha = {lo:.3g} passes); use design.R_c: auto")
    t["assumption_rc"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    Rc = alpha * np.eye(P.n)
    ric_cfg = dcfg["riccati"]
    ric = solve_spr_are(A_K, Rc, C_K, ric_cfg["method"], rtol=ric_cfg["rtol"],
                        refine=ric_cfg["refine"])
    cross = ric_cfg["cross_check"]
    if cross is None:
        cross = ("scipy" if ric.method != "scipy" else "schur") if P.n <= CROSS_CHECK_MAX_N \
            else False
    cross_info = None
    if cross:
        other = solve_spr_are(A_K, Rc, C_K, cross, rtol=ric_cfg["rtol"])
        diff = float(np.linalg.norm(other.Qc - ric.Qc) / np.linalg.norm(ric.Qc))
        cross_info = {"method": cross, "relative_difference": diff,
                      "residual": other.residual}
        if not diff < CROSS_CHECK_RTOL:
            raise SolverError(f"Riccati methods disagree: {ric.method!r} and {cross!r} give "
                              f"Q_c differing by {diff:.2e} (relative), above "
                              f"{CROSS_CHECK_RTOL:.0e}")
    t["riccati"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    ctrl = build_controller(A, B, C, K, ric.Qc)
    match = matching_errors(ctrl, A, B, C, K, Rc)
    kyp = kyp_certificate(ctrl)
    A_L = A - ctrl.L @ C
    abs_AL = check_hurwitz(A_L, "A - L C", "Prop:Main (A - LC Hurwitz)")
    if not match["Rc_min_eig"] > 0:
        raise AssumptionError(f"recovered R_c is not positive definite (min eig "
                              f"{match['Rc_min_eig']:.3e})")
    t["controller"] = time.perf_counter() - t0

    diagnostics = {
        **rc_info,
        "riccati": {"method": ric.method, "relative_residual": ric.residual,
                    "iterations": ric.iterations,
                    "refinement_steps": ric.refinement_steps, "min_eig_Qc": ric.min_eig,
                    "max_eig_Qc": ric.max_eig, "cond_Qc": ric.cond,
                    "cross_check": cross_info},
        "spectral_abscissa": {"A": abs_A, "A_BK": abs_AK, "A_LC": abs_AL,
                              "Ac": spectral_abscissa(ctrl.Ac)},
        "H_M_imaginary_axis_distance": {"absolute": chk.distance,
                                        "relative": chk.relative_distance,
                                        "tolerance_relative": IMAG_AXIS_RTOL},
        "matching_errors": match,
        "kyp_certificate": kyp,
        "structure_errors": P.structure_errors(),
    }
    return Design(config=cfg, plant=P, K=K, alpha=alpha, controller=ctrl, riccati=ric,
                  diagnostics=diagnostics, timings=t)
