"""The design pipeline (paper Section 3): K, Assump:Rc, Q_c, the SPR-PH controller.

``design(cfg)`` runs discretize -> LQR (or a given K) -> Assump:A_BK -> Assump:Rc
(with ``R_c: auto`` choosing alpha: :mod:`.admissible`) -> (AREFinal) -> (JcBcL) and returns a
:class:`Design` holding every matrix and every diagnostic a reviewer needs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..controller import Controller, PHForm
from ..errors import AssumptionError, SolverError
from ..plant.discretize import PHSystem, eigenfrequencies
from ..plant.fidelity import design_validity_or_reason
from ..spec import config as config_mod
from ..threads import blas_threads
from .admissible import (  # noqa: F401  (re-exported: the Assump:Rc API)
    NOISE_FACTOR,
    RcCheck,
    admissible,
    admissible_alpha,
    admissible_alpha_bound,
    bounds_text,
    check_rc,
    rc_test,
)
from .feedback import check_hurwitz, load_gain, lqr_gain, spectral_abscissa
from .observer import kyp_certificate, matching_errors, spr_ph_form
from .riccati import RiccatiResult, hamiltonian_schur, newton_check, solve_spr_are

#: Largest accepted relative error of the R_c recovered from Q_c (eq. Rc) against the
#: chosen alpha I. It is about cond(Q_c) x the Riccati residual: 1e-9 after Newton
#: refinement on the paper's designs (cond 5e5), 5e-7 without it.
RC_RECOVERY_RTOL = 1e-5
#: The automatic cross-check: a second Riccati method up to this size, where it is
#: cheap (at n_c = 160 the scipy route costs about a third of the design); above it the
#: Newton check (:func:`phsdesign.synthesis.riccati.newton_check`: one Lyapunov solve,
#: not a second Riccati solve; issue 22).
CROSS_CHECK_MAX_N = 160
CROSS_CHECK_RTOL = 1e-8


@dataclass(frozen=True)
class Design:
    """An observer-based SPR-PH controller and everything needed to check it."""

    config: dict
    plant: PHSystem
    K: np.ndarray
    alpha: float
    ph: PHForm
    riccati: RiccatiResult
    diagnostics: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    #: the eigenvalues the design computed: {"A", "A_BK", "A_LC"} (for the figure)
    eigenvalues: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def L(self) -> np.ndarray:
        return self.ph.L

    @property
    def Ac(self) -> np.ndarray:
        """A - B K - L C (= (J_c - R_c) Q_c)."""
        P = self.plant
        return P.A - P.B @ self.K - self.L @ P.C

    def controller(self) -> Controller:
        """The controller of Prop:Main in the controller contract
        (:mod:`phsdesign.controller`): A_c = A - B K - L C, B_y = L, B_r = B, C_c = K,
        D_c = 0, with its port-Hamiltonian form (J_c, R_c, Q_c, B_c)."""
        P = self.plant
        return Controller(Ac=self.Ac, By=self.L, Br=P.B, Cc=self.K, Dc=np.zeros((P.m, P.m)),
                          dt=0.0, ph=self.ph, input_names=P.output_names,
                          output_names=P.input_names, ports=P.input_names,
                          name=self.config["name"], kind="spr-ph",
                          info={"design_n_c": P.n})

    def controller_ss(self):
        """The controller as a ``control.StateSpace`` (:meth:`Controller.ss`): inputs
        [y, r], output y_c = K x_hat (= B_c^T Q_c x_hat), states x_hat; the plant input
        is u = r - y_c."""
        return self.controller().ss()

    def arrays(self) -> dict:
        """The design.npz contract."""
        out = self.plant.arrays()
        c = self.ph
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
    Q = config_mod.weight_matrix(lqr["Q"], P.n, "design.lqr.Q", energy=P.Q)
    R = config_mod.weight_matrix(lqr["R"], P.m, "design.lqr.R", definite=True)
    N = lqr["N"]
    if N is not None:
        N = np.asarray(N, dtype=float)
        if N.shape != (P.n, P.m):
            from ..errors import ConfigError
            raise ConfigError("design.lqr.N", f"a {P.n}x{P.m} matrix", f"shape {N.shape}")
    return Q, R, N


#: The closed-loop poles whose band the design model must cover (as ``exact`` compares).
ACTING_POLES = 8


def _acting_band(validity: dict, ev_K, ev_L) -> dict:
    """Adds where the controller acts: the frequency of the ACTING_POLES-th lowest pole
    of the design loop (by the separation principle the eigenvalues ``ev_K`` of A - BK
    and ``ev_L`` of A - LC), and whether the model's 1 % band covers it."""
    ev = np.concatenate([ev_K, ev_L])
    up = np.sort(np.abs(ev[ev.imag > 0].imag))
    if not up.size:
        return validity
    w = float(up[min(ACTING_POLES, up.size) - 1])
    v1 = (validity.get("valid_up_to") or {}).get("0.01")
    return {**validity, "lowest_poles": min(ACTING_POLES, int(up.size)),
            "lowest_poles_below": w,
            "covers_lowest_poles": None if validity.get("valid_up_to") is None
            else bool(v1 is not None and v1 >= w)}


def abscissa_noise_floors(matrices: dict) -> dict:
    """{name: noise floor of the spectral abscissa of the dense matrix}: the noise floor
    ``verify`` gives its verdicts (:attr:`phsdesign.analysis.spectrum.Spectrum.
    noise_floor`: max over the eigenvalues of Re lambda_i + eps ||M_bal||_F kappa_i,
    less max Re lambda)."""
    from ..analysis.spectrum import dense_spectrum

    return {k: float(dense_spectrum(np.asarray(M, dtype=float)).noise_floor)
            for k, M in matrices.items()}


def state_feedback(cfg, P: PHSystem) -> np.ndarray:
    """K from ``design.K`` (file) or LQR with ``design.lqr`` weights."""
    if cfg["design"]["K"] is not None:
        return load_gain(cfg["design"]["K"], (P.m, P.n))
    Q, R, N = _weights(cfg, P)
    return lqr_gain(P.A, P.B, Q, R, N)


def design(cfg, n_c: int | None = None, plant: PHSystem | None = None,
           on_loop=None) -> Design:
    """Run the design pipeline on a resolved config (or a path to a YAML file).

    ``on_loop(cfg, plant, alpha, eigenvalues, abscissae)`` is called once the design
    loop is known (the eigenvalues of A, A - BK and A - LC, and the spectral abscissae
    of the last two), before the checks of Q_c and of the controller (the Riccati
    cross-check, eq. (Rc), A - LC Hurwitz: a design that fails one raises after the
    call) and the comparison with the PDE: the CLI hands the figure's data to its
    drawing process there.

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
    with blas_threads(2 * (cfg["plant"]["n_c"] if n_c is None else n_c)):
        return _design(cfg, n_c, plant, on_loop)


def _cross_check(ric, A_K, Rc, C_K, n, ric_cfg) -> dict | None:
    """The Riccati solution checked by a second method (``design.riccati.cross_check``;
    by default scipy's or the Schur route up to CROSS_CHECK_MAX_N states, a Newton step
    above): its summary, or SolverError."""
    cross = ric_cfg["cross_check"]
    if cross is None:
        cross = (("scipy" if ric.method != "scipy" else "schur")
                 if n <= CROSS_CHECK_MAX_N else "newton")
    cross_info = None
    if cross == "newton":
        cross_info = newton_check(ric.Qc, A_K, Rc, C_K)
        cross_info["residual"] = ric.residual
        if not cross_info["anti_stable_margin"] > 0:
            raise SolverError(
                f"Q_c is not the anti-stabilizing solution of (AREFinal): A_K + 2 R_c Q_c "
                f"has an eigenvalue with Re <= 0 (relative margin "
                f"{cross_info['anti_stable_margin']:.2e})")
        if not cross_info["relative_difference"] < CROSS_CHECK_RTOL:
            raise SolverError(
                f"Riccati check: a Newton step from Q_c ({ric.method!r}) moves it by "
                f"{cross_info['relative_difference']:.2e} (relative), above "
                f"{CROSS_CHECK_RTOL:.0e}: Q_c is not accurate enough")
    elif cross:
        other = solve_spr_are(A_K, Rc, C_K, cross, rtol=ric_cfg["rtol"])
        diff = float(np.linalg.norm(other.Qc - ric.Qc) / np.linalg.norm(ric.Qc))
        cross_info = {"method": cross, "relative_difference": diff,
                      "residual": other.residual}
        if not diff < CROSS_CHECK_RTOL:
            raise SolverError(f"Riccati methods disagree: {ric.method!r} and {cross!r} give "
                              f"Q_c differing by {diff:.2e} (relative), above "
                              f"{CROSS_CHECK_RTOL:.0e}")
    return cross_info


def _design(cfg, n_c, plant, on_loop=None) -> Design:
    t = {}
    t0 = time.perf_counter()
    P = plant if plant is not None else config_mod.build_plant(cfg, n_c)
    A, B, C = P.A, P.B, P.C
    t["discretize"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    K = state_feedback(cfg, P)
    A_K = A - B @ K
    ev_A, ev_K = np.linalg.eigvals(A), np.linalg.eigvals(A_K)
    abs_A = spectral_abscissa(A, ev_A)
    abs_AK = check_hurwitz(A_K, "A - B K", "A_BK", eigenvalues=ev_K, pbh=(A, B))
    C_K = -(K.T @ C + C.T @ K)
    t["feedback"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    dcfg = cfg["design"]
    rc_info = {}
    if dcfg["R_c"] == "auto":
        bounds = admissible_alpha(A_K, C_K)
        lo, hi = bounds.lo, bounds.hi
        if not lo > 0:
            raise AssumptionError(
                f"R_c auto found no admissible alpha at n_c = {P.n}: Assump:Rc with a "
                f"positive definite Q_c fails for every alpha tried down to {hi:.3g} "
                f"({bounds.method}); give design.R_c, or other weights")
        # no inadmissible alpha up to 4^60: take the largest one tested, still scaled
        alpha = dcfg["R_c_auto"]["safety"] * lo
        rc_info = {"R_c_mode": "auto", "admissible_alpha_below": hi,
                   "admissible_alpha_certified": lo,
                   "R_c_auto_safety": dcfg["R_c_auto"]["safety"],
                   "R_c_auto_search": bounds.info()}
    else:
        alpha = float(dcfg["R_c"])
        rc_info = {"R_c_mode": "fixed"}
    Rc = alpha * np.eye(P.n)
    # one ordered Schur form of H_M at the chosen alpha: Assump:Rc and the schur route
    try:
        hs = hamiltonian_schur(A_K, Rc, C_K)
    except np.linalg.LinAlgError as exc:
        raise SolverError(f"the Schur form of H_M failed for R_c = {alpha:g} I: {exc}"
                          ) from exc
    chk = rc_test(hs, alpha)
    if not chk.admissible:
        if dcfg["R_c"] == "auto":  # the admissible set is not an interval
            raise AssumptionError(
                f"Assumption Rc fails: R_c auto chose alpha = {alpha:.4g} inside the "
                f"bracket (0, {lo:.4g}] but H_M has eigenvalues on the imaginary axis there")
        raise AssumptionError(
            f"Assumption Rc fails: H_M has eigenvalues on the imaginary axis for "
            f"R_c = {alpha:g} I at n_c = {P.n} (min |Re lambda| = {chk.distance:.2e}, "
            f"{chk.noise_ratio:.2g} times its round-off level); "
            + bounds_text(A_K, C_K, alpha))
    t["assumption_rc"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    ric_cfg = dcfg["riccati"]
    try:
        ric = solve_spr_are(A_K, Rc, C_K, ric_cfg["method"], rtol=ric_cfg["rtol"],
                            refine=ric_cfg["refine"], decomposition=hs)
    except SolverError as exc:
        if "not positive definite" not in str(exc):
            raise
        raise AssumptionError(
            f"no positive definite Q_c for R_c = {alpha:g} I at n_c = {P.n}: H_M has no "
            f"imaginary eigenvalues, but its anti-stable solution of (AREFinal), the "
            f"maximal one, is indefinite, so no solution Q_c > 0 exists; "
            + bounds_text(A_K, C_K, alpha)) from exc
    del hs
    t["riccati"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    ctrl = spr_ph_form(A, B, C, K, ric.Qc)
    A_L = A - ctrl.L @ C
    ev_L = np.linalg.eigvals(A_L)
    t["controller"] = time.perf_counter() - t0
    if on_loop is not None:  # the design loop is known: e.g. its figure can be drawn
        # before the checks below, which the drawing then overlaps (one that fails
        # still raises before any result exists)
        on_loop(cfg, P, alpha, {"A": ev_A, "A_BK": ev_K, "A_LC": ev_L},
                {"A_BK": abs_AK, "A_LC": spectral_abscissa(A_L, ev_L)})

    t0 = time.perf_counter()
    cross_info = _cross_check(ric, A_K, Rc, C_K, P.n, ric_cfg)
    t["riccati"] += time.perf_counter() - t0

    t0 = time.perf_counter()
    match = matching_errors(ctrl, A, B, C, K, Rc)
    kyp = kyp_certificate(ctrl)
    abs_AL = check_hurwitz(A_L, "A - L C", "Prop:Main (A - LC Hurwitz)", eigenvalues=ev_L)
    if not match["Rc"] <= RC_RECOVERY_RTOL:
        raise SolverError(
            f"the R_c recovered from Q_c by eq. (Rc) differs from the chosen {alpha:g} I by "
            f"{match['Rc']:.2e} (relative), above {RC_RECOVERY_RTOL:.0e}: Q_c does not solve "
            f"(AREFinal) accurately enough (cond(Q_c) = {ric.cond:.2e})")
    if not match["Rc_min_eig"] > 0:
        raise AssumptionError(f"recovered R_c is not positive definite (min eig "
                              f"{match['Rc_min_eig']:.3e})")
    t["controller"] += time.perf_counter() - t0

    t0 = time.perf_counter()
    validity = design_validity_or_reason(P, eigenfrequencies(P, eigenvalues=ev_A))
    t["model_validity"] = time.perf_counter() - t0
    validity = _acting_band(validity, ev_K, ev_L)
    noise = abscissa_noise_floors({"A": A, "A_BK": A_K, "A_LC": A_L})

    diagnostics = {
        **rc_info,
        "discretization": {**config_mod.resolve_discretization(
            cfg["plant"].get("discretization")), "coordinates":
            "grid values (Q = h diag(L))" if P.basis is None else "energy (Q = I)"},
        "model_validity": validity,
        "riccati": {"method": ric.method, "relative_residual": ric.residual,
                    "iterations": ric.iterations,
                    "refinement_steps": ric.refinement_steps, "min_eig_Qc": ric.min_eig,
                    "max_eig_Qc": ric.max_eig, "cond_Qc": ric.cond,
                    "cross_check": cross_info},
        "spectral_abscissa": {"A": abs_A, "A_BK": abs_AK, "A_LC": abs_AL,
                              "Ac": spectral_abscissa(ctrl.Ac)},
        # how far each abscissa may lie above its computed value (verify's noise floor)
        "spectral_abscissa_noise_floor": noise,
        "H_M_imaginary_axis_distance": {"absolute": chk.distance,
                                        "relative": chk.relative_distance,
                                        "noise_ratio": chk.noise_ratio,
                                        "noise_factor_required": NOISE_FACTOR},
        "matching_errors": match,
        "kyp_certificate": kyp,
        "structure_errors": P.structure_errors(),
    }
    return Design(config=cfg, plant=P, K=K, alpha=alpha, ph=ctrl, riccati=ric,
                  diagnostics=diagnostics, timings=t,
                  eigenvalues={"A": ev_A, "A_BK": ev_K, "A_LC": ev_L})
