"""Verification on refined plants: the closed loop, its spectrum, its certificate.

The controller designed on the n_c model is closed, unchanged, around a refined
discretization of the same PDE (state x_h of dimension N, the same boundary ports):

    x_h'   = A_h x_h + B_h u,          y_h = C_h x_h = B_h^T Q_h x_h,
    x_hat' = A_c x_hat + L y_h + B r,  u = r - K x_hat,

paper eq. (AugmentedSys) with the refined plant (A_h, B_h, C_h) in place of (A, B, C);
A_c = A - B K - L C and B belong to the design model. For each N this module gives

- the closed-loop eigenvalues, their spectral abscissa and its numerical noise floor
  (first-order bounds eps ||A_bal||_F kappa_i from the eigenvalue condition numbers
  kappa_i of the balanced matrix);
- the structural certificate of Theo:AE_FiniteInterc: with P = blkdiag(Q_h, Q_c),
  A_cl^T P + P A_cl = -blkdiag(2 Q_h R_h Q_h, 2 Q_c R_c Q_c) =: -D, which holds
  whenever the matching conditions (MatchingConditions) hold, whatever N is. Its
  relative residual, the largest eigenvalue of its left side (<= 0 up to the residual)
  and the abscissa bound it proves, max Re lambda <= 1/2 ||P^-1/2 E P^-1/2||_F with
  E = A_cl^T P + P A_cl + D;
- the power balance of the interconnection (Eq:Interconnection, u_c = y, u = -y_c):
  dH_h/dt = y^T u - diss_h, dH_c/dt = y_c^T u_c - diss_c and y^T u + y_c^T u_c = 0,
  checked on random states;
- optionally the same for the standard observer-based design (``baseline="lqg"``):
  the same K, L from the dual LQR. It has no certificate; its eigenvalues decide.

Verdicts (``LoopResult.verdict``):

- ``stable``: the certificate holds and the abscissa is below minus its noise floor;
- ``stable (certificate; eigenvalues at noise level)``: only the certificate decides;
- ``unstable``: an eigenvalue lies in the right half-plane by more than its bound;
- without a certificate (the baseline, or a controller that breaks the matching
  conditions): ``stable (eigenvalues; no certificate)``, or ``undetermined (no
  certificate; eigenvalues at noise level)`` (``... eigenvalues only in a band)`` in
  sparse mode when the band is clear but the rest of the spectrum was not computed).

The exit status (:attr:`VerifyResult.exit_status`) is 0 when the SPR design's verdict
starts with ``stable`` and 1 otherwise; the baseline never changes it (it is expected
to fail on refined plants).

Scale: dense LAPACK eigenvalues up to ``DENSE_MAX`` closed-loop states. Beyond, the
plant is assembled sparse (it is banded, the coupling to the controller has rank
<= 2m), the certificate is evaluated blockwise and exactly, and only the closed-loop
eigenvalues near the imaginary axis in a frequency band are computed (shift-invert
Arnoldi, scipy.sparse.linalg.eigs, with left eigenvectors for the condition numbers).
In that mode the spectrum is never complete, so ``stable`` rests on the certificate:
the best verdict is ``stable (certificate; eigenvalues at noise level)``, and the
least damped modes of the SPR loop (at the top of the refined spectrum, |Re| far
below eps ||A_cl||) are indeed at noise level there.

A refined size N smaller than the design size is allowed: the certificate does not
depend on N (any port-Hamiltonian plant with the same ports), so a coarser plant is a
valid consistency check; the result records ``refinement: "coarser"``.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import config as config_mod
from .discretize import assemble
from .errors import ConfigError, SolverError

EPS = float(np.finfo(float).eps)
#: Dense eigenvalues up to this many closed-loop states (n_h + n_c), sparse beyond.
DENSE_MAX = 3000
#: Dense eigenvalues are refused above this size (memory and hours of LAPACK).
DENSE_HARD_MAX = 8000
#: The certificate holds when its relative residual is below this (as riccati.RESIDUAL_RTOL).
CERT_RTOL = 1e-8
#: Eigenvalues computed per shift in the sparse band search.
BAND_K = 40
#: Relative accuracy asked of ARPACK (eigs tol); the backward errors enter the bounds.
ARNOLDI_TOL = 1e-12
#: Band search gives up after this many shifts.
BAND_MAX_SHIFTS = 400
#: The energy quotient is evaluated for this many rightmost eigenvalues.
N_RIGHTMOST = 20
BASELINES = ("lqg",)
METHODS = ("auto", "dense", "sparse")

VERDICT_STABLE = "stable"
VERDICT_CERT_ONLY = "stable (certificate; eigenvalues at noise level)"
VERDICT_UNSTABLE = "unstable"
VERDICT_EIG_ONLY = "stable (eigenvalues; no certificate)"
VERDICT_UNDETERMINED = "undetermined (no certificate; eigenvalues at noise level)"
VERDICT_UNDETERMINED_BAND = "undetermined (no certificate; eigenvalues only in a band)"


# ------------------------------------------------------------------ design and plant
@dataclass(frozen=True)
class DesignModel:
    """What verification needs from a design: the design model (A, B, C) and the
    controller (K, L, A_c, Q_c, R_c) of Prop:Main, with the resolved config."""

    config: dict
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    Ac: np.ndarray
    Qc: np.ndarray
    Rc: np.ndarray
    path: Path | None = None

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]


def design_model(design=None) -> DesignModel:
    """A :class:`DesignModel` from a design folder / design.npz / None (the latest
    design), a :class:`~phsdesign.pipeline.Design`, or a ``(config, arrays)`` pair.

    Files are checked: the stored plant (J, R, Q, B) must be the plant that the stored
    config.yaml discretizes at the design size (else the design was made from another
    model), and the controller arrays must have the design's shapes.
    """
    from .pipeline import Design

    if isinstance(design, DesignModel):
        return design
    if isinstance(design, Design):
        P = design.plant
        c = design.controller
        return DesignModel(design.config, P.A, P.B, P.C, design.K, c.L, design.Ac, c.Qc,
                           c.Rc)
    if isinstance(design, tuple) and len(design) == 2 and isinstance(design[0], dict):
        cfg, arrays = design
        path = None
        where = "design arrays"
    else:
        from . import io

        path, cfg, arrays = io.load_design_files(design)
        where = str(Path(path) / "design.npz")
    return _from_arrays(cfg, arrays, where, path)


def _from_arrays(cfg, arrays, where, path) -> DesignModel:
    from . import io

    P, arr = io.checked_design_arrays(cfg, arrays, where)
    return DesignModel(cfg, P.A, P.B, P.C, arr["K"], arr["L"], arr["Ac"], arr["Qc"],
                       arr["Rc"], None if path is None else Path(path))


@dataclass(frozen=True)
class RefinedPlant:
    """x_h' = (J_h - R_h) Q_h x_h + B_h u, y_h = B_h^T Q_h x_h (Sys:DiscretizedPlant) with
    diagonal Q_h = diag(q); J_h, R_h dense arrays or scipy.sparse CSR matrices."""

    J: object
    R: object
    q: np.ndarray
    B: np.ndarray
    N: int
    sparse: bool

    @property
    def n(self) -> int:
        return self.q.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def A(self):
        """A_h = (J_h - R_h) Q_h."""
        if self.sparse:
            return ((self.J - self.R) @ sp.diags(self.q)).tocsr()
        return (self.J - self.R) * self.q[None, :]

    @property
    def C(self) -> np.ndarray:
        """C_h = B_h^T Q_h."""
        return self.B.T * self.q[None, :]

    @property
    def lossless(self) -> bool:
        return (self.R.nnz == 0 or abs(self.R).max() == 0) if self.sparse \
            else not np.any(self.R)


def check_size(cfg, n_c, key="n_c (--nc)") -> int:
    """A refined size must be a positive multiple of the number of state variables."""
    plant = cfg["plant"]
    return config_mod.check_state_size(n_c, config_mod.n_variables(plant), plant["model"], key)


def refined_plant(cfg, n_c: int, sparse: bool = False) -> RefinedPlant:
    """The config's plant discretized at total state dimension ``n_c``.

    Dense: :func:`phsdesign.config.build_plant` (the staggered-grid scheme of
    :func:`phsdesign.discretize.discretize`). Sparse: the same scheme assembled block by
    block in CSR form (:func:`phsdesign.discretize.assemble`), for sizes whose dense matrices would
    not fit in memory.
    """
    n_c = check_size(cfg, n_c)
    if not sparse:
        P = config_mod.build_plant(cfg, n_c)
        q = np.diag(P.Q).copy()
        return RefinedPlant(P.J, P.R, q, P.B, P.N, False)
    pde = config_mod.build_pde(cfg["plant"])
    J, R, q, B, _ = assemble(pde, n_c // pde.n, sparse=True)
    return RefinedPlant(J, R, q, B, n_c // pde.n, True)


# ------------------------------------------------------------------ baseline, loop
def lqg_baseline(dm: DesignModel) -> tuple[np.ndarray, dict]:
    """Observer gain of the standard observer-based design: the dual LQR on the design
    model, L = S C^T R^-1 with A S + S A^T - S C^T R^-1 C S + Q = 0 (the same L as
    ``control.lqr(A.T, C.T, Q, R)[0].T``).

    Weights from ``verify.baseline: {Q:, R:}``, defaulting to ``design.lqr`` Q and R.
    Returns (L, info).
    """
    cfg = dm.config
    bl = cfg["verify"]["baseline"]
    lqr = cfg["design"]["lqr"]
    qv = bl["Q"] if bl["Q"] is not None else lqr["Q"]
    rv = bl["R"] if bl["R"] is not None else lqr["R"]
    qkey = "verify.baseline.Q" if bl["Q"] is not None else "design.lqr.Q"
    rkey = "verify.baseline.R" if bl["R"] is not None else "design.lqr.R"
    Q = config_mod.weight_matrix(qv, dm.n, qkey)
    R = config_mod.weight_matrix(rv, dm.m, rkey, definite=True)
    try:
        S = sla.solve_continuous_are(dm.A.T, dm.C.T, Q, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"LQG baseline: the dual LQR Riccati equation has no solution "
                          f"({exc})") from None
    L = S @ dm.C.T @ np.linalg.inv(R)
    a = float(np.linalg.eigvals(dm.A - L @ dm.C).real.max())
    info = {"Q": qv, "R": rv, "Q_key": qkey, "R_key": rkey, "spectral_abscissa_A_LC": a}
    return L, info


def closed_loop(Ph: RefinedPlant, K, L, Ac, B):
    """A_cl and B_cl of paper eq. (AugmentedSys) with the refined plant:

        d/dt [x_h; x_hat] = [[A_h, -B_h K], [L C_h, A_c]] [x_h; x_hat] + [B_h; B] r.

    Dense arrays, or CSR matrices for a sparse plant
    (:func:`phsdesign.controller.augmented_system`).
    """
    from .controller import augmented_system

    return augmented_system(Ph.A, Ph.B, Ph.C, K, L, Ac, B)


# ------------------------------------------------------------------ certificate
def certificate(Ph: RefinedPlant, K, L, Ac, Qc, Rc) -> dict:
    """The structural certificate of the closed loop (Theo:AE_FiniteInterc).

    With P = blkdiag(Q_h, Q_c) and D = blkdiag(2 Q_h R_h Q_h, 2 Q_c R_c Q_c), the
    matching conditions make M := A_cl^T P + P A_cl = -D exactly: the plant block is
    Q_h (J_h - R_h) Q_h + transpose, the coupling blocks cancel because
    B_c^T Q_c = K and L = B_c, and the controller block is (Rc) of Prop:Main. Evaluated
    blockwise (exact in sparse mode too). Returns

    - ``relative_residual`` ||E||_F / (2 ||P A_cl||_F + ||D||_F), E = M + D;
    - ``lambda_max_sym``: the largest eigenvalue of M (dense: eigvalsh; sparse: a
      rigorous block-Gershgorin upper bound), with ``lambda_max_tolerance`` =
      ||E||_F + 10 eps ||M||_F: M <= 0 "up to the residual";
    - ``min_eig_Rc``, ``min_eig_Rh``: D >= 0 needs R_c > 0 and R_h >= 0;
    - ``abscissa_bound``: 1/2 ||P^-1/2 E P^-1/2||_F, a proven upper bound of
      max Re lambda(A_cl) (for A v = lambda v: 2 Re lambda v^* P v = v^* M v);
    - ``holds``.
    """
    q = Ph.q
    Ah = Ph.A
    sq = np.sqrt(q)
    Bh, Ch = Ph.B, Ph.C
    if Ph.sparse:
        Qh = sp.diags(q)
        QA = (Qh @ Ah).tocsr()
        QRQ2 = (2.0 * (Qh @ Ph.R @ Qh)).tocsr()
        Ehh = (QA + QA.T + QRQ2).tocsr()
        nQA = spla.norm(QA)
        nQRQ = spla.norm(QRQ2)
        nEhh = spla.norm(Ehh)
        Mhh = (QA + QA.T).tocsr()
    else:
        QA = q[:, None] * Ah
        QRQ2 = 2.0 * q[:, None] * Ph.R * q[None, :]
        Mhh = QA + QA.T
        Ehh = Mhh + QRQ2
        nQA, nQRQ, nEhh = (float(np.linalg.norm(X)) for X in (QA, QRQ2, Ehh))
    QBK = q[:, None] * (Bh @ K)              # (P A_cl)_hc = -Q_h B_h K
    QLC = Qc @ L @ Ch                        # (P A_cl)_ch = Q_c L C_h
    Mhc = -QBK + QLC.T                       # vanishes when B_c^T Q_c = K, L = B_c
    QAc = Qc @ Ac
    Mcc = QAc + QAc.T
    QRQc2 = 2.0 * Qc @ Rc @ Qc
    Ecc = Mcc + QRQc2
    nE = np.sqrt(nEhh**2 + 2 * np.linalg.norm(Mhc)**2 + np.linalg.norm(Ecc)**2)
    nPA = np.sqrt(nQA**2 + np.linalg.norm(QBK)**2 + np.linalg.norm(QLC)**2
                  + np.linalg.norm(QAc)**2)
    nD = np.sqrt(nQRQ**2 + np.linalg.norm(QRQc2)**2)
    nM = np.sqrt((spla.norm(Mhh) if Ph.sparse else np.linalg.norm(Mhh))**2
                 + 2 * np.linalg.norm(Mhc)**2 + np.linalg.norm(Mcc)**2)
    rel = float(nE / (2 * nPA + nD))

    if Ph.sparse:
        # Gershgorin bound of each diagonal block, then the 2x2 norm bound
        # lambda_max([[A, B], [B^T, C]]) <= lambda_max([[a, b], [b, c]]).
        absM = abs(Mhh)
        off = np.asarray(absM.sum(axis=1)).ravel() - np.abs(Mhh.diagonal())
        a = float(np.max(Mhh.diagonal() + off))
        c = float(np.linalg.eigvalsh(0.5 * (Mcc + Mcc.T)).max())
        b = float(np.linalg.norm(Mhc, 2))
        lam = float(0.5 * (a + c) + np.sqrt(0.25 * (a - c)**2 + b**2))
        lam_method = "block Gershgorin upper bound"
    else:
        M = np.block([[Mhh, Mhc], [Mhc.T, Mcc]])
        lam = float(np.linalg.eigvalsh(0.5 * (M + M.T)).max())
        lam_method = "eigvalsh"
    lam_tol = float(nE + 10 * EPS * nM)

    # proven abscissa bound: P^-1/2 -> diag(1/sqrt(q)) (+) Lc^-1, Q_c = Lc Lc^T
    try:
        Lc = np.linalg.cholesky(0.5 * (Qc + Qc.T))
    except np.linalg.LinAlgError:
        Lc = None
    if Lc is not None:
        if Ph.sparse:
            Sinv = sp.diags(1.0 / sq)
            nEhh_s = spla.norm(Sinv @ Ehh @ Sinv)
        else:
            nEhh_s = np.linalg.norm(Ehh / sq[:, None] / sq[None, :])
        Ehc_s = sla.solve_triangular(Lc, (Mhc / sq[:, None]).T, lower=True)
        Ecc_s = sla.solve_triangular(Lc, sla.solve_triangular(Lc, Ecc, lower=True).T,
                                     lower=True)
        bound = 0.5 * float(np.sqrt(nEhh_s**2 + 2 * np.linalg.norm(Ehc_s)**2
                                    + np.linalg.norm(Ecc_s)**2))
    else:
        bound = float("inf")

    min_rc = float(np.linalg.eigvalsh(0.5 * (Rc + Rc.T)).min())
    min_rh = _min_eig_sym(Ph.R, Ph.sparse)
    nR = _norm(Ph.R, Ph.sparse)
    holds = bool(rel <= CERT_RTOL and Lc is not None and min_rc > 0
                 and min_rh >= -1e-12 * max(nR, 1e-300) and lam <= lam_tol
                 and np.all(q > 0))
    return {"relative_residual": rel, "absolute_residual": float(nE),
            "lambda_max_sym": lam, "lambda_max_tolerance": lam_tol,
            "lambda_max_method": lam_method, "min_eig_Rc": min_rc, "min_eig_Rh": min_rh,
            "Qc_positive_definite": Lc is not None, "abscissa_bound": bound,
            "rtol": CERT_RTOL, "holds": holds}


def _norm(X, sparse):
    return float(spla.norm(X)) if sparse else float(np.linalg.norm(X))


def _min_eig_sym(R, sparse) -> float:
    """Smallest eigenvalue of the plant's R_h (0 for a lossless plant).

    Sparse: per connected component of the graph of R_h, by dense eigvalsh. The scheme
    gives R_h = G0 (x) I / h, whose components couple only the variables at one grid
    point, so they are tiny. (Lanczos is no option: with so few distinct eigenvalues its
    Krylov space breaks down, and ARPACK then returns a wrong smallest eigenvalue.)
    """
    if sparse:
        if R.nnz == 0 or abs(R).max() == 0:
            return 0.0
        from scipy.sparse.csgraph import connected_components

        S = (0.5 * (R + R.T)).tocsr()
        _, lab = connected_components(S, directed=False)
        order = np.argsort(lab, kind="stable")
        bounds = np.flatnonzero(np.diff(lab[order])) + 1
        lo = np.inf
        for idx in np.split(order, bounds):
            if idx.size > DENSE_HARD_MAX:
                raise SolverError(f"R_h has a coupled block of {idx.size} states: too large "
                                  "for the dense definiteness check")
            lo = min(lo, float(np.linalg.eigvalsh(S[idx][:, idx].toarray()).min()))
        return lo
    if not np.any(R):
        return 0.0
    return float(np.linalg.eigvalsh(0.5 * (R + R.T)).min())


def power_balance(Ph: RefinedPlant, K, L, Ac, Qc, Rc, samples: int = 8,
                  seed: int = 0) -> dict:
    """The energy balance of the interconnection (Eq:Interconnection) on random states.

    For states (x_h, x_hat), r = 0, y = C_h x_h, y_c = K x_hat, u = -y_c, u_c = y:

    - plant: dH_h/dt = (Q_h x_h)^T (A_h x_h + B_h u) = y^T u - (Q_h x_h)^T R_h (Q_h x_h);
    - controller: dH_c/dt = (Q_c x_hat)^T (A_c x_hat + L u_c)
      = y_c^T u_c - (Q_c x_hat)^T R_c (Q_c x_hat) (needs B_c^T Q_c = K and (Rc));
    - interconnection: y^T u + y_c^T u_c = 0 (power preserving);
    - total: dV/dt from the assembled A_cl equals minus both dissipations.

    Each error is relative to the size of the terms it balances; the maximum over
    ``samples`` states (drawn in energy coordinates, so both subsystems carry energy).
    """
    rng = np.random.default_rng(seed)
    Ah = Ph.A
    Acl, _ = closed_loop(Ph, K, L, Ac, np.zeros((Ac.shape[0], Ph.m)))
    Lc = np.linalg.cholesky(0.5 * (Qc + Qc.T))
    errs = {"plant": 0.0, "controller": 0.0, "interconnection": 0.0, "total": 0.0}
    for _ in range(samples):
        xh = rng.standard_normal(Ph.n) / np.sqrt(Ph.q)
        xc = sla.solve_triangular(Lc, rng.standard_normal(Ac.shape[0]), lower=True,
                                  trans="T")
        eh, ec = Ph.q * xh, Qc @ xc           # co-energies dH/dx
        y = Ph.B.T @ eh
        yc = K @ xc
        u, uc = -yc, y
        fh = Ah @ xh
        fc = Ac @ xc
        diss_h = float(eh @ (Ph.R @ eh))
        diss_c = float(ec @ (Rc @ ec))
        dHh = float(eh @ fh + eh @ (Ph.B @ u))
        dHc = float(ec @ fc + ec @ (L @ uc))
        s_h, s_c = float(y @ u), float(yc @ uc)
        sc_h = abs(eh) @ abs(fh) + abs(y) @ abs(u) + abs(diss_h)
        sc_c = abs(ec) @ abs(fc) + abs(yc) @ abs(uc) + abs(diss_c)
        errs["plant"] = max(errs["plant"], abs(dHh - (s_h - diss_h)) / sc_h)
        errs["controller"] = max(errs["controller"], abs(dHc - (s_c - diss_c)) / sc_c)
        errs["interconnection"] = max(errs["interconnection"],
                                      abs(s_h + s_c) / (abs(y) @ abs(yc) + 1e-300))
        x = np.concatenate([xh, xc])
        e = np.concatenate([eh, ec])
        g = Acl @ x
        dV = float(e @ g)
        errs["total"] = max(errs["total"], abs(dV + diss_h + diss_c)
                            / (abs(e) @ abs(g) + diss_h + diss_c))
    return {"samples": samples, "relative_errors": errs,
            "max_relative_error": max(errs.values())}


# ------------------------------------------------------------------ spectra
@dataclass(frozen=True)
class Spectrum:
    """Closed-loop eigenvalues with first-order error bounds.

    ``bounds[i] = max(eps, backward error) * ||A_bal||_F * kappa_i``, kappa_i the
    condition number of eigenvalue i of the balanced matrix A_bal (dense: LAPACK
    balancing, sparse: :func:`_balance_sparse`). ``vectors`` holds right eigenvectors
    (original coordinates) of the ``N_RIGHTMOST`` rightmost eigenvalues, in the order of
    ``rightmost``.
    """

    eig: np.ndarray
    bounds: np.ndarray
    norm_bal: float
    method: str
    rightmost: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    vectors: np.ndarray | None = None
    band: tuple | None = None
    band_depth: float | None = None
    n_shifts: int = 0

    @property
    def max_real(self) -> float:
        return float(self.eig.real.max())

    @property
    def upper(self) -> float:
        """Upper end of the abscissa's error interval."""
        return float(np.max(self.eig.real + self.bounds))

    @property
    def lower(self) -> float:
        return float(np.max(self.eig.real - self.bounds))

    @property
    def noise_floor(self) -> float:
        """How far the abscissa may lie above its computed value: stable by eigenvalues
        iff max_real < -noise_floor."""
        return self.upper - self.max_real


def _condition_numbers(vl, vr) -> np.ndarray:
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * vr, axis=0))
    with np.errstate(divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1e-300), np.inf)


def dense_spectrum(Acl: np.ndarray) -> Spectrum:
    """All eigenvalues by LAPACK (balanced, with left and right eigenvectors)."""
    Ab, (scale, _) = sla.matrix_balance(Acl, permute=False, separate=True)
    w, vl, vr = sla.eig(Ab, left=True, right=True)
    kappa = _condition_numbers(vl, vr)
    nrm = float(np.linalg.norm(Ab))
    bounds = EPS * nrm * kappa
    top = np.argsort(-(w.real + bounds))[:N_RIGHTMOST]
    vec = scale[:, None] * vr[:, top]          # A = T A_bal T^-1, T = diag(scale)
    return Spectrum(w, bounds, nrm, "dense", top, vec)


def _balance_sparse(A, iters: int = 50, rtol: float = 1e-6) -> np.ndarray:
    """Diagonal scaling T (powers of 2) minimizing ||T^-1 A T||_F over the off-diagonal
    entries (Osborne's balancing problem), by Newton's method in l = log T.

    log sum_ij a_ij^2 exp(2 (l_j - l_i)) is convex in l; its Hessian is a weighted graph
    Laplacian (sparse), so each step is one sparse solve. Osborne's own sweeps move
    information one grid point per sweep along the chain-like plant and stall on it;
    Newton converges in about a dozen steps (to a norm at or below LAPACK's balancing
    on sizes both can handle).
    """
    A = sp.coo_matrix(A)
    n = A.shape[0]
    off = (A.row != A.col) & (A.data != 0)
    i, j = A.row[off], A.col[off]
    la = np.log(A.data[off] ** 2)
    la -= la.max()
    lt = np.zeros(n)

    def logf(x):
        e = la + 2.0 * (x[j] - x[i])
        mx = e.max()
        return mx + np.log(np.exp(e - mx).sum()), e

    F, e = logf(lt)
    for _ in range(iters):
        w = np.exp(e - F)                      # normalized weights, sum 1
        g = 2.0 * (np.bincount(j, w, n) - np.bincount(i, w, n))
        W = sp.coo_matrix((w, (i, j)), shape=(n, n)).tocsr()
        W = W + W.T
        deg = np.asarray(W.sum(axis=1)).ravel()
        # Hessian of f / f (>= that of log f): a Laplacian, regularized on its null space
        H = 4.0 * (sp.diags(deg) - W) + sp.identity(n) * (1e-10 * max(deg.max(), 1e-300))
        dl = -spla.spsolve(H.tocsc(), g)
        step = 1.0
        while True:
            Fn, en = logf(lt + step * dl)
            if Fn <= F + 1e-4 * step * (g @ dl) or step < 1e-8:
                break
            step *= 0.5
        lt = lt + step * dl
        dec = F - Fn
        F, e = Fn, en
        if dec < rtol:
            break
    return 2.0 ** np.round(lt / np.log(2.0))


def band_spectrum(Acl, band: tuple, k: int = BAND_K) -> Spectrum:
    """Closed-loop eigenvalues near the imaginary axis with 0 <= Im lambda <= band[1]
    (and their conjugates), by shift-invert Arnoldi at shifts i omega_j.

    Each shift returns the ``k`` eigenvalues nearest to i omega_j, so every eigenvalue
    in the disc of radius r_j (distance of the farthest one) is found; the next shift
    sits at omega_j + r_j. ``band_depth`` is the guaranteed depth delta: every
    eigenvalue with |Re lambda| <= delta and Im lambda in the band is listed. Left
    eigenvectors (Arnoldi on the adjoint with the same LU factors) give the condition
    numbers.
    """
    lo, hi = float(band[0]), float(band[1])
    n = Acl.shape[0]
    k = int(min(k, n - 2))
    t = _balance_sparse(Acl)
    Ab = (sp.diags(1.0 / t) @ Acl @ sp.diags(t)).tocsc().astype(complex)
    nrm = float(spla.norm(Ab))
    eye = sp.identity(n, format="csc", dtype=complex)
    vals, bnds, vecs, centers, radii = [], [], [], [], []
    omega = lo
    rng = np.random.default_rng(0)
    v0 = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    while True:
        sigma = 1j * omega
        lu = spla.splu((Ab - sigma * eye).tocsc())
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=complex)
        opH = spla.LinearOperator((n, n), matvec=functools.partial(lu.solve, trans="H"),
                                  dtype=complex)
        # eigenvalues theta of (A - sigma)^-1: lambda = sigma + 1/theta
        th, X = spla.eigs(op, k=k, which="LM", v0=v0, tol=ARNOLDI_TOL)
        thl, Y = spla.eigs(opH, k=min(k + 4, n - 2), which="LM", v0=v0,
                           tol=ARNOLDI_TOL)
        lam = sigma + 1.0 / th
        laml = np.conj(np.conj(sigma) + 1.0 / thl)   # (A - sigma)^-H has conj(theta)
        r = float(np.max(np.abs(lam - sigma)))
        for i in range(len(lam)):
            j = int(np.argmin(np.abs(laml - lam[i])))
            x = X[:, i]
            res = np.linalg.norm(Ab @ x - lam[i] * x) / (nrm * np.linalg.norm(x))
            if abs(laml[j] - lam[i]) <= 1e-6 * max(abs(lam[i]), 1.0):
                y = Y[:, j]
                kap = np.linalg.norm(x) * np.linalg.norm(y) / max(abs(np.vdot(y, x)), 1e-300)
            else:  # no partner among the left eigenvectors: no bound can be given
                kap = np.inf
            vals.append(lam[i])
            bnds.append(max(EPS, res) * nrm * kap)
            vecs.append(t * x)
        centers.append(omega)
        radii.append(r)
        if omega >= hi:
            break
        if len(centers) >= BAND_MAX_SHIFTS:
            raise SolverError(f"band eigenvalues: {BAND_MAX_SHIFTS} shifts did not cover "
                              f"[{lo:.3g}, {hi:.3g}] rad/s (reached {omega:.3g})")
        omega = omega + r
    vals = np.array(vals)
    bnds = np.array(bnds)
    V = np.column_stack(vecs)
    # keep the upper half-plane, drop eigenvalues found by two shifts
    keep = vals.imag >= -1e-12 * np.abs(vals)
    vals, bnds, V = vals[keep], bnds[keep], V[:, keep]
    order = np.argsort(vals.imag)
    vals, bnds, V = vals[order], bnds[order], V[:, order]
    uniq = []
    for i in range(len(vals)):
        if uniq and abs(vals[i] - vals[uniq[-1]]) <= 1e-9 * max(abs(vals[i]), 1.0):
            if bnds[i] < bnds[uniq[-1]]:
                uniq[-1] = i
            continue
        uniq.append(i)
    vals, bnds, V = vals[uniq], bnds[uniq], V[:, uniq]
    inband = (vals.imag >= lo - 1e-12 * hi) & (vals.imag <= hi)
    vals, bnds, V = vals[inband], bnds[inband], V[:, inband]
    # conjugates complete the real spectrum
    cpl = vals.imag > 1e-12 * np.maximum(np.abs(vals), 1.0)
    eig = np.concatenate([vals, np.conj(vals[cpl])])
    bounds = np.concatenate([bnds, bnds[cpl]])
    # guaranteed depth of the union of discs over the band
    ys = np.linspace(lo, hi, 2001)
    c = np.array(centers)[:, None]
    rr = np.array(radii)[:, None]
    depth = float(np.min(np.max(np.sqrt(np.maximum(rr**2 - (ys[None, :] - c)**2, 0)),
                                axis=0)))
    top = np.argsort(-(vals.real + bnds))[:N_RIGHTMOST]
    return Spectrum(eig, bounds, nrm, "sparse", top, V[:, top], band=(lo, hi),
                    band_depth=depth, n_shifts=len(centers))


def plant_spectrum(Ph: RefinedPlant, band=None) -> np.ndarray:
    """Eigenvalues of the refined open-loop plant A_h. Dense and lossless: those of
    the skew-symmetric Q_h^1/2 J_h Q_h^1/2 (exactly imaginary, by a Hermitian solver).
    Sparse: the band, by shift-invert (the plant has no dissipation to balance)."""
    if not Ph.sparse:
        if Ph.lossless:
            sq = np.sqrt(Ph.q)
            S = sq[:, None] * Ph.J * sq[None, :]
            mu = np.linalg.eigvalsh(1j * S)
            return -1j * mu
        return np.linalg.eigvals(Ph.A)
    lo, hi = band
    A = Ph.A.tocsc().astype(complex)
    n = A.shape[0]
    k = int(min(BAND_K, n - 2))
    eye = sp.identity(n, format="csc", dtype=complex)
    out = []
    omega = lo
    scale = max(hi, 1.0)
    while True:
        # off the axis: the lossless plant's eigenvalues lie on it
        sigma = 1e-6 * scale + 1j * omega
        lu = spla.splu((A - sigma * eye).tocsc())
        op = spla.LinearOperator((n, n), matvec=lu.solve, dtype=complex)
        th = spla.eigs(op, k=k, which="LM", return_eigenvectors=False, tol=ARNOLDI_TOL)
        lam = sigma + 1.0 / th
        out.append(lam)
        r = float(np.max(np.abs(lam - sigma)))
        if omega >= hi or len(out) >= BAND_MAX_SHIFTS:
            break
        omega += r
    v = np.concatenate(out)
    v = v[(v.imag >= -1e-12 * np.abs(v)) & (v.imag <= hi)]
    v = v[np.argsort(v.imag)]
    keep = np.r_[True, np.abs(np.diff(v)) > 1e-9 * np.maximum(np.abs(v[1:]), 1.0)]
    v = v[keep]
    cpl = v.imag > 1e-12 * np.maximum(np.abs(v), 1.0)
    return np.concatenate([v, np.conj(v[cpl])])


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class LoopResult:
    """Verification of one closed loop (the SPR design or the baseline)."""

    label: str
    spectrum: Spectrum
    certificate: dict | None
    power_balance: dict | None
    energy_max_real: float | None
    verdict: str

    @property
    def stable(self) -> bool:
        return self.verdict.startswith("stable")

    @property
    def max_real(self) -> float:
        return self.spectrum.max_real

    @property
    def noise_floor(self) -> float:
        return self.spectrum.noise_floor

    @property
    def certificate_residual(self) -> float:
        return float("nan") if self.certificate is None else \
            self.certificate["relative_residual"]

    def summary(self) -> dict:
        s = self.spectrum
        top = np.argsort(-s.eig.real)[:10]
        j = int(np.argmax(s.eig.real))
        out = {
            "label": self.label,
            "stable": self.stable,
            "verdict": self.verdict,
            "max_real": s.max_real,
            "noise_floor": s.noise_floor,
            "max_real_interval": [s.lower, s.upper],
            "eps_norm_floor": EPS * s.norm_bal,
            "norm_balanced": s.norm_bal,
            "abscissa_eigenvalue": {"real": float(s.eig[j].real),
                                    "imag": float(s.eig[j].imag),
                                    "error_bound": float(s.bounds[j])},
            "rightmost": [{"real": float(s.eig[i].real), "imag": float(s.eig[i].imag),
                           "error_bound": float(s.bounds[i])} for i in top],
            "eigenvalues": {"method": s.method, "count": int(s.eig.size)},
            "certificate": self.certificate,
            "certificate_residual": None if self.certificate is None else
            self.certificate["relative_residual"],
            "power_balance": self.power_balance,
            "energy_max_real": self.energy_max_real,
        }
        if s.method == "sparse":
            out["eigenvalues"].update({"band_rad_s": list(s.band), "band_depth": s.band_depth,
                                       "shifts": s.n_shifts})
        return out


def decide(spec: Spectrum, cert: dict | None) -> str:
    """The verdict rules of the module docstring."""
    if spec.lower > 0:
        return VERDICT_UNSTABLE
    eig_stable = spec.upper < 0 and spec.method == "dense"
    if cert is not None and cert["holds"]:
        return VERDICT_STABLE if eig_stable else VERDICT_CERT_ONLY
    if eig_stable:
        return VERDICT_EIG_ONLY
    return VERDICT_UNDETERMINED_BAND if spec.method == "sparse" and spec.upper < 0 \
        else VERDICT_UNDETERMINED


@dataclass(frozen=True)
class VerifyResult:
    """Verification of a design on the refined plant of size ``n_c``."""

    name: str
    model: str
    design_path: Path | None
    design_n_c: int
    n_c: int
    eig_plant: np.ndarray
    spr: LoopResult
    baseline: LoopResult | None
    baseline_info: dict | None
    config: dict
    timings: dict

    @property
    def stable(self) -> bool:
        return self.spr.stable

    @property
    def verdict(self) -> str:
        return self.spr.verdict

    @property
    def exit_status(self) -> int:
        """0 when the SPR design is verified stable, 1 otherwise (the baseline is a
        comparison and does not count)."""
        return 0 if self.stable else 1

    @property
    def refinement(self) -> str:
        return ("finer" if self.n_c > self.design_n_c else
                "same" if self.n_c == self.design_n_c else "coarser")

    def arrays(self) -> dict:
        """The verify_nc<N>.npz contract."""
        out = {"n_c": np.int64(self.n_c), "design_n_c": np.int64(self.design_n_c),
               "eig_plant": self.eig_plant}
        loops = [("", self.spr)] + ([("baseline_", self.baseline)] if self.baseline else [])
        for pre, lr in loops:
            out.update({f"{pre}eig_closed_loop": lr.spectrum.eig,
                        f"{pre}eig_error_bound": lr.spectrum.bounds,
                        f"{pre}max_real": np.float64(lr.max_real),
                        f"{pre}noise_floor": np.float64(lr.noise_floor),
                        f"{pre}certificate_residual": np.float64(lr.certificate_residual),
                        f"{pre}stable": np.bool_(lr.stable)})
        return out

    def summary(self) -> dict:
        """The verify_nc<N>.json summary (provenance is added by the writer)."""
        s = self.spr.summary()
        out = {
            "name": self.name, "model": self.model,
            "design": None if self.design_path is None else str(self.design_path),
            "design_n_c": self.design_n_c, "n_c": self.n_c, "refinement": self.refinement,
            "stable": self.stable, "verdict": self.verdict, "exit_status": self.exit_status,
            "max_real": s["max_real"], "noise_floor": s["noise_floor"],
            "certificate_residual": s["certificate_residual"],
            "spr": s,
        }
        if self.baseline is not None:
            b = self.baseline.summary()
            out.update({"baseline_stable": b["stable"], "baseline_verdict": b["verdict"],
                        "baseline_max_real": b["max_real"],
                        "baseline_noise_floor": b["noise_floor"],
                        "baseline_certificate_residual": None,
                        "baseline": {**b, **(self.baseline_info or {})}})
        else:
            out["baseline"] = None
        return out


# ------------------------------------------------------------------ driver
def _energy_max_real(spec: Spectrum, Ph: RefinedPlant, Qc, Rc) -> float | None:
    """max over the rightmost eigenpairs of -v^* D v / (2 v^* P v): the exact Re lambda
    for an exact eigenvector (from the certificate identity), here a LaSalle-type
    diagnostic, as the eigenvalue's own real part is at noise level on large plants."""
    V = spec.vectors
    if V is None or V.shape[1] == 0:
        return None
    nh = Ph.n
    xh, xc = V[:nh], V[nh:]
    eh = Ph.q[:, None] * xh
    ec = Qc @ xc
    vPv = np.real(np.sum(xh.conj() * eh, axis=0) + np.sum(xc.conj() * ec, axis=0))
    vDv = 2 * np.real(np.sum(eh.conj() * (Ph.R @ eh), axis=0)
                      + np.sum(ec.conj() * (Rc @ ec), axis=0))
    return float(np.max(-vDv / (2 * vPv)))


def default_band(dm: DesignModel) -> tuple[float, float]:
    """[0, 2 max |Im lambda(A)|] of the design model: the frequencies the design model
    resolves (where spillover appears), with a margin."""
    return (0.0, 2.0 * float(np.abs(np.linalg.eigvals(dm.A).imag).max()))


def _pick_method(method, n_total) -> str:
    if method not in METHODS:
        raise ConfigError("method (--method)", f"one of {list(METHODS)}", repr(method))
    if method == "auto":
        return "dense" if n_total <= DENSE_MAX else "sparse"
    if method == "dense" and n_total > DENSE_HARD_MAX:
        raise ConfigError("method (--method)", f"'sparse' or 'auto' for more than "
                          f"{DENSE_HARD_MAX} closed-loop states", f"'dense' with {n_total}")
    return method


def _loop(label, Ph, dm, L, Ac, method, band, with_certificate) -> LoopResult:
    Acl, _ = closed_loop(Ph, dm.K, L, Ac, dm.B)
    spec = dense_spectrum(Acl) if method == "dense" else band_spectrum(Acl, band)
    cert = pb = emr = None
    if with_certificate:
        cert = certificate(Ph, dm.K, L, Ac, dm.Qc, dm.Rc)
        pb = power_balance(Ph, dm.K, L, Ac, dm.Qc, dm.Rc)
        emr = _energy_max_real(spec, Ph, dm.Qc, dm.Rc)
    return LoopResult(label, spec, cert, pb, emr, decide(spec, cert))


def verify(design, n_c: int, baseline: str | None = None, method: str = "auto",
           band: tuple | None = None) -> VerifyResult:
    """Verify a design on the refined plant of total state dimension ``n_c``.

    Parameters
    ----------
    design
        A design folder or design.npz path, None (the latest design), a
        :class:`~phsdesign.pipeline.Design`, a ``(config, arrays)`` pair or a
        :class:`DesignModel`.
    n_c : int
        Refined state dimension (a positive multiple of the number of state variables;
        smaller than the design size is allowed, see the module docstring).
    baseline : {None, "lqg"}
        Also verify the standard observer-based design (same K, L from the dual LQR).
    method : {"auto", "dense", "sparse"}
        ``auto``: dense up to ``DENSE_MAX`` closed-loop states.
    band : (lo, hi), optional
        Frequency band [rad/s] of the sparse eigenvalue search; default
        :func:`default_band`.
    """
    t = {}
    t0 = time.perf_counter()
    dm = design if isinstance(design, DesignModel) else design_model(design)
    t["load"] = time.perf_counter() - t0
    if baseline is not None and baseline not in BASELINES:
        raise ConfigError("baseline (--baseline)", f"one of {list(BASELINES)}", repr(baseline))
    n_c = check_size(dm.config, n_c)
    meth = _pick_method(method, n_c + dm.n)
    if meth == "sparse":
        band = default_band(dm) if band is None else tuple(float(b) for b in band)
        if not (len(band) == 2 and 0 <= band[0] < band[1] and np.isfinite(band[1])):
            raise ConfigError("band (--band)", "0 <= lo < hi (rad/s)", repr(band))
    t0 = time.perf_counter()
    Ph = refined_plant(dm.config, n_c, sparse=(meth == "sparse"))
    t["plant"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    eig_plant = plant_spectrum(Ph, band)
    t["plant_eigenvalues"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    spr = _loop("SPR-PH (Prop:Main)", Ph, dm, dm.L, dm.Ac, meth, band, True)
    t["spr"] = time.perf_counter() - t0
    bl = info = None
    if baseline == "lqg":
        t0 = time.perf_counter()
        Lb, info = lqg_baseline(dm)
        Acb = dm.A - dm.B @ dm.K - Lb @ dm.C
        bl = _loop("LQG (dual LQR observer)", Ph, dm, Lb, Acb, meth, band, False)
        t["baseline"] = time.perf_counter() - t0
    return VerifyResult(name=dm.config["name"], model=dm.config["plant"]["model"],
                        design_path=dm.path, design_n_c=dm.n, n_c=n_c, eig_plant=eig_plant,
                        spr=spr, baseline=bl, baseline_info=info, config=dm.config,
                        timings=t)


def parse_sweep(text: str) -> list[int]:
    """``start:stop:step`` (stop included) -> sizes; ConfigError on bad text."""
    parts = str(text).split(":")
    try:
        vals = [int(p) for p in parts]
    except ValueError:
        vals = None
    if vals is None or len(vals) != 3 or vals[0] <= 0 or vals[2] <= 0 or vals[1] < vals[0]:
        raise ConfigError("--sweep", "start:stop:step with positive integers and "
                          "stop >= start (e.g. 80:400:4)", repr(text))
    return list(range(vals[0], vals[1] + 1, vals[2]))


def sweep(design, sizes, baseline: str | None = None, method: str = "auto",
          band: tuple | None = None, progress=None) -> list[VerifyResult]:
    """:func:`verify` for each refined size (the design is loaded once)."""
    dm = design if isinstance(design, DesignModel) else design_model(design)
    for n in sizes:
        check_size(dm.config, n, key="--sweep")
    out = []
    for n in sizes:
        out.append(verify(dm, n, baseline=baseline, method=method, band=band))
        if progress is not None:
            progress(out[-1])
    return out


def sweep_arrays(results) -> dict:
    """The verify_sweep.npz contract: one entry per refined size."""
    out = {"n_c": np.array([r.n_c for r in results], dtype=np.int64),
           "max_real": np.array([r.spr.max_real for r in results]),
           "noise_floor": np.array([r.spr.noise_floor for r in results]),
           "certificate_residual": np.array([r.spr.certificate_residual for r in results]),
           "stable": np.array([r.stable for r in results])}
    if results and results[0].baseline is not None:
        out.update({
            "baseline_max_real": np.array([r.baseline.max_real for r in results]),
            "baseline_noise_floor": np.array([r.baseline.noise_floor for r in results]),
            "baseline_stable": np.array([r.baseline.stable for r in results])})
    return out


def sweep_summary(results) -> dict:
    rows = []
    for r in results:
        row = {"n_c": r.n_c, "verdict": r.verdict, "max_real": r.spr.max_real,
               "noise_floor": r.spr.noise_floor,
               "certificate_residual": r.spr.certificate_residual}
        if r.baseline is not None:
            row.update({"baseline_verdict": r.baseline.verdict,
                        "baseline_max_real": r.baseline.max_real,
                        "baseline_noise_floor": r.baseline.noise_floor})
        rows.append(row)
    r0 = results[0]
    return {"name": r0.name, "model": r0.model,
            "design": None if r0.design_path is None else str(r0.design_path),
            "design_n_c": r0.design_n_c, "sizes": [r.n_c for r in results],
            "stable": all(r.stable for r in results),
            "verdicts": {str(r.n_c): r.verdict for r in results}, "results": rows,
            "baseline_info": r0.baseline_info}


# ------------------------------------------------------------------ files
def write_result(res: VerifyResult, out=None, plot: bool = True) -> dict:
    """Write verify_nc<N>.npz/.json/.png (atomically) into ``out`` (default: the
    design's folder); return {kind: path}."""
    from . import io

    out = Path(out) if out is not None else res.design_path
    if out is None:
        raise ConfigError("--out", "an output folder (the design has no folder)", "nothing")
    stem = f"verify_nc{res.n_c}"
    files = {"npz": io.save_npz(out / f"{stem}.npz", res.arrays())}
    io.save_config_beside(out, res.config)
    timings = dict(res.timings)
    if plot:
        from . import plots

        t0 = time.perf_counter()
        files["png"] = io.save_figure(plots.verify_eigenvalues(res), out / f"{stem}.png")
        timings["plot"] = time.perf_counter() - t0
    summary = {**res.summary(), **io.provenance(res.config, timings)}
    files["json"] = io.save_json(out / f"{stem}.json", summary)
    return files


def write_sweep(results, out=None, plot: bool = True) -> dict:
    """Write verify_sweep.npz/.json/.png (the spectral abscissa against n)."""
    from . import io

    r0 = results[0]
    out = Path(out) if out is not None else r0.design_path
    if out is None:
        raise ConfigError("--out", "an output folder (the design has no folder)", "nothing")
    files = {"npz": io.save_npz(out / "verify_sweep.npz", sweep_arrays(results))}
    io.save_config_beside(out, r0.config)
    timings = {"verify": float(sum(sum(r.timings.values()) for r in results))}
    if plot:
        from . import plots

        t0 = time.perf_counter()
        files["png"] = io.save_figure(plots.abscissa_sweep(results), out / "verify_sweep.png")
        timings["plot"] = time.perf_counter() - t0
    summary = {**sweep_summary(results), **io.provenance(r0.config, timings)}
    files["json"] = io.save_json(out / "verify_sweep.json", summary)
    return files
