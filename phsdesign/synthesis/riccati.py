"""The SPR Riccati equation of the paper, eq. (AREFinal), and its Hamiltonian H_M.

    A_K^T Q_c + Q_c A_K + 2 Q_c R_c Q_c + C_K = 0,   A_K = A - B K,
    C_K = -(K^T C + C^T K).

The symmetric positive definite solution wanted by Prop:Main is NOT the stabilizing
one: it spans the anti-stable invariant subspace of H_M (eq. HamiltonianMatrix), so
A_K + 2 R_c Q_c is anti-Hurwitz. Equivalently P = Q_c^-1 is the stabilizing solution
of the dual equation

    P A_K^T + A_K P + P C_K P + 2 R_c = 0,

which has a positive constant term and an indefinite quadratic term: the form solved by
Lanzon, Feng, Anderson & Rotkowitz (IEEE TAC 53(10), 2008). Three independent routes
are offered (``schur``, ``scipy``, ``lanzon``); none of them flips a sign to make an
answer look right, and :func:`solve_spr_are` refuses any solution that is not positive
definite or whose relative residual is above ``rtol``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .. import numerics
from ..errors import AssumptionError, SolverError
from ..spec.config import RICCATI_METHODS as METHODS  # design.riccati.method's values

RESIDUAL_RTOL = 1e-8


@dataclass(frozen=True)
class RiccatiResult:
    """Solution Q_c of (AREFinal) with its diagnostics."""

    Qc: np.ndarray
    method: str
    residual: float  # relative residual, see :func:`are_residual`
    iterations: int
    min_eig: float
    max_eig: float
    refinement_steps: int = 0

    @property
    def cond(self) -> float:
        return self.max_eig / self.min_eig


def hamiltonian(A_K: np.ndarray, Rc: np.ndarray, C_K: np.ndarray) -> np.ndarray:
    """H_M = [[A_K, 2 R_c], [-C_K, -A_K^T]], paper eq. (HamiltonianMatrix)."""
    return np.block([[A_K, 2.0 * Rc], [-C_K, -A_K.T]])


def are_residual(Qc, A_K, Rc, C_K) -> float:
    """||A_K^T Q_c + Q_c A_K + 2 Q_c R_c Q_c + C_K||_F divided by the sum of the
    norms of its four terms (a scale-free measure; 1e-16 is round-off)."""
    t1 = A_K.T @ Qc
    t3 = 2.0 * Qc @ Rc @ Qc
    res = t1 + t1.T + t3 + C_K
    scale = 2 * np.linalg.norm(t1) + np.linalg.norm(t3) + np.linalg.norm(C_K)
    return float(np.linalg.norm(res) / max(scale, 1e-300))


def split_indefinite(S: np.ndarray, rtol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """S = B1 B1^T - B2 B2^T for symmetric S, by a symmetric eigen-decomposition.

    Eigenvalues below ``rtol * max|eig|`` are dropped; for S = K^T C + C^T K the rank
    is at most 2m.
    """
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    tol = rtol * max(np.abs(w).max(), 1e-300)
    pos, neg = w > tol, w < -tol
    B1 = V[:, pos] * np.sqrt(w[pos])
    B2 = V[:, neg] * np.sqrt(-w[neg])
    return B1, B2


@dataclass(frozen=True)
class HamiltonianSchur:
    """One ordered real Schur form H_M U = U T (anti-stable eigenvalues first): the
    eigenvalues, the Assump:Rc test and the solution Q_c of (AREFinal) all come from it.

    The call is the one of ``scipy.linalg.schur(H, output='real', sort='rhp')`` (same
    LAPACK routine, workspace and selection), so Q_c is bit for bit the one of that
    route; dgees hands back the eigenvalues with it.
    """

    T: np.ndarray
    U: np.ndarray
    eigenvalues: np.ndarray  # in the order of T's diagonal
    sdim: int                # eigenvalues with Re >= 0; -1: the reordering failed
    norm: float              # ||H_M||_F

    @property
    def n(self) -> int:
        return self.T.shape[0] // 2

    def axis_test(self, noise_factor: float = numerics.NOISE_FACTOR) -> numerics.AxisTest:
        """Assump:Rc's imaginary-axis rule (:func:`phsdesign.numerics.axis_test_from_schur`)."""
        return numerics.axis_test_from_schur(self.T, self.eigenvalues, self.norm,
                                             noise_factor)

    def solution(self) -> np.ndarray:
        """Q_c = U21 U11^-1 on the anti-stable invariant subspace."""
        n = self.n
        if self.sdim < 0:
            raise AssumptionError(
                "Assumption Rc fails: the eigenvalues of H_M could not be separated at "
                "the imaginary axis (LAPACK's reordering failed: eigenvalues on or within "
                "round-off of the axis)")
        if self.sdim != n:
            raise AssumptionError(
                f"Assumption Rc fails: H_M has {self.sdim} eigenvalues in the open right "
                f"half-plane, expected {n} (eigenvalues on or near the imaginary axis)")
        U11, U21 = self.U[:n, :n], self.U[n:, :n]
        Qc = np.linalg.solve(U11.T, U21.T).T  # U21 U11^-1
        return 0.5 * (Qc + Qc.T)


class ReorderError(np.linalg.LinAlgError):
    """dgees computed the Schur form but could not order it (info = n + 1, n + 2):
    eigenvalues on, or within round-off of, the selection's boundary."""


def real_schur(a: np.ndarray, sort: bool = False):
    """(T, U, eigenvalues, sdim) of ``a`` by LAPACK dgees, called as
    ``scipy.linalg.schur(a, output='real', sort='rhp' if sort else None)`` calls it (same
    workspace and selection: the same T and U bit for bit), with the eigenvalues that
    scipy's wrapper drops."""
    gees = sla.lapack.dgees
    lwork = int(gees(lambda x, y: None, a, lwork=-1)[-2][0])
    select = (lambda x, y: x >= 0.0) if sort else (lambda x, y: None)
    T, sdim, wr, wi, U, _, info = gees(select, a, lwork=lwork, sort_t=int(sort))
    if info == a.shape[0] + 1:
        raise ReorderError("Eigenvalues could not be separated for reordering.")
    if info == a.shape[0] + 2:
        raise ReorderError("Leading eigenvalues do not satisfy sort condition.")
    if info != 0:
        raise np.linalg.LinAlgError("Schur form not found. Possibly ill-conditioned.")
    return T, U, wr + 1j * wi, int(sdim)


def hamiltonian_schur(A_K, Rc, C_K) -> HamiltonianSchur:
    """The ordered real Schur form of H_M (:class:`HamiltonianSchur`)."""
    H = hamiltonian(A_K, Rc, C_K)
    if not np.all(np.isfinite(H)):
        raise SolverError("H_M has non-finite entries")
    try:
        T, U, ev, sdim = real_schur(H, sort=True)
    except ReorderError:
        # the reordering failed: eigenvalues on (or within round-off of) the axis. The
        # unordered form still gives the eigenvalues and the axis test; no Q_c.
        T, U, ev, _ = real_schur(H)
        sdim = -1
    return HamiltonianSchur(T=T, U=U, eigenvalues=ev, sdim=sdim,
                            norm=float(np.linalg.norm(H)))


def lyapunov(a: np.ndarray, q: np.ndarray):
    """X with a X + X a^T = q, and the eigenvalues of ``a``: the arithmetic of
    ``scipy.linalg.solve_continuous_lyapunov`` (one real Schur form, then LAPACK trsyl;
    the same X bit for bit), keeping the eigenvalues that its Schur form gives."""
    r, u, ev, _ = real_schur(a)
    f = u.T.dot(q.dot(u))
    y, scale, info = sla.lapack.dtrsyl(r, r, f, tranb="T")
    if info < 0:
        raise ValueError(f"dtrsyl: illegal value in argument {-info}")
    y *= scale
    return u.dot(y).dot(u.T), ev


def _schur(A_K, Rc, C_K, decomposition: HamiltonianSchur | None = None):
    """Ordered real Schur form of H_M, keeping the anti-stable invariant subspace
    (``decomposition``: that form, when already computed)."""
    hs = hamiltonian_schur(A_K, Rc, C_K) if decomposition is None else decomposition
    return hs.solution(), 1


def _scipy(A_K, Rc, C_K):
    """Dual equation P A_K^T + A_K P + P C_K P + 2 R_c = 0 with an indefinite R.

    In scipy's form a^T X + X a - X b r^-1 b^T X + q = 0 with a = A_K^T, q = 2 R_c and
    b r^-1 b^T = -C_K = B1 B1^T - B2 B2^T, i.e. b = [B1, B2], r = diag(I, -I). The
    stabilizing P is Q_c^-1.
    """
    B1, B2 = split_indefinite(-C_K)
    b = np.hstack([B1, B2])
    r = np.diag(np.r_[np.ones(B1.shape[1]), -np.ones(B2.shape[1])])
    try:
        P = sla.solve_continuous_are(A_K.T, b, 2.0 * Rc, r)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"scipy.linalg.solve_continuous_are failed on the dual of "
                          f"(AREFinal): {exc}") from exc
    P = 0.5 * (P + P.T)
    return _inverse_spd(P, "P = Q_c^-1 (scipy route)"), 1


def _lanzon(A_K, Rc, C_K, rtol=1e-13, maxiter=100):
    """Recursive method of Lanzon et al. (2008) on the dual equation.

    R(X) = X A + A^T X + X (B1 B1^T - B2 B2^T) X + C^T C with A = A_K^T, C^T C = 2 R_c
    and B1 B1^T - B2 B2^T = C_K. Start from X_0 = 0; at step k solve the standard ARE
    Z A_k + A_k^T Z - Z B2 B2^T Z + R(X_k) = 0 (A_k = A + C_K X_k) for its stabilizing
    Z_k and set X_{k+1} = X_k + Z_k. Then R(X_{k+1}) = Z_k B1 B1^T Z_k >= 0, the
    sequence increases monotonically to the stabilizing solution P, and Q_c = P^-1.
    Stops when the relative residual reaches ``rtol`` (checked before each solve: late
    constant terms are tiny and the standard solver may refuse them). Gives up when the
    residual has not halved over ``stall`` steps: when (AREFinal) has no solution
    Q_c > 0, P does not exist as a positive semidefinite limit and X_k grows without
    bound (measured on the beam, n_c = 160, just above the admissible alpha), so
    running on to ``maxiter`` would only cost time.
    """
    stall = 10
    A = A_K.T
    B1, B2 = split_indefinite(C_K)
    n = A.shape[0]
    X = np.zeros((n, n))
    RX = 2.0 * Rc
    scale0 = np.linalg.norm(RX)
    history = []
    it = 0
    for it in range(1, maxiter + 1):
        Ak = A + C_K @ X
        if B2.shape[1] == 0:
            Z = sla.solve_continuous_lyapunov(Ak.T, -RX)
        else:
            try:
                Z = sla.solve_continuous_are(Ak, B2, RX, np.eye(B2.shape[1]))
            except (np.linalg.LinAlgError, ValueError) as exc:
                raise SolverError(f"Lanzon recursion, step {it}: standard ARE failed: {exc}"
                                  ) from exc
        Z = 0.5 * (Z + Z.T)
        X = X + Z
        ZB1 = Z @ B1
        RX = ZB1 @ ZB1.T
        XA = X @ A
        scale = 2 * np.linalg.norm(XA) + np.linalg.norm(X @ C_K @ X) + scale0
        res = np.linalg.norm(RX) / scale
        if res <= rtol:
            break
        history.append(res)
        if len(history) > stall and res > 0.5 * history[-1 - stall]:
            raise SolverError(
                f"Lanzon recursion stagnates at relative residual {res:.1e} after {it} "
                f"steps (||X_k|| = {np.linalg.norm(X):.3g} still growing): the dual "
                f"equation has no positive semidefinite stabilizing solution "
                f"P = Q_c^-1 (no Q_c > 0), or a huge one (Q_c nearly singular)")
    else:
        raise SolverError(f"Lanzon recursion did not converge in {maxiter} steps")
    return _inverse_spd(X, "P = Q_c^-1 (Lanzon route)"), it


def _inverse_spd(P, what):
    try:
        c = sla.cho_factor(P)
    except np.linalg.LinAlgError as exc:
        raise SolverError(f"{what} is not positive definite; refusing it") from exc
    Qc = sla.cho_solve(c, np.eye(P.shape[0]))
    return 0.5 * (Qc + Qc.T)


_SOLVERS = {"schur": _schur, "scipy": _scipy, "lanzon": _lanzon}


def _newton_correction(Qc, A_K, Rc, C_K):
    """The Newton correction Delta at Q_c: M^T Delta + Delta M = -Res(Q_c) with
    M = A_K + 2 R_c Q_c; returns (Delta, eigenvalues of M)."""
    M = A_K + 2.0 * Rc @ Qc
    t1 = A_K.T @ Qc
    Res = t1 + t1.T + 2.0 * Qc @ Rc @ Qc + C_K
    return lyapunov(M.T, -Res)


def newton_refine(Qc, A_K, Rc, C_K, max_steps: int = 2):
    """Newton steps on (AREFinal) from Q_c; keeps a step only if it lowers the residual.

    The Newton correction Delta solves the Lyapunov equation
    M^T Delta + Delta M = -Res(Q_c) with M = A_K + 2 R_c Q_c, which is anti-Hurwitz at
    the wanted solution, so the equation is uniquely solvable. One step removes most
    of the round-off left by the Schur route (cond(Q_c) ~ 5e5 amplifies it in R_c).
    """
    res = are_residual(Qc, A_K, Rc, C_K)
    steps = 0
    for _ in range(max_steps):
        try:
            Delta, _ = _newton_correction(Qc, A_K, Rc, C_K)
        except (np.linalg.LinAlgError, ValueError):
            break
        Qn = Qc + 0.5 * (Delta + Delta.T)
        rn = are_residual(Qn, A_K, Rc, C_K)
        if not rn < res:
            break
        Qc, res, steps = Qn, rn, steps + 1
    return Qc, steps


def newton_check(Qc, A_K, Rc, C_K) -> dict:
    """A check of Q_c that costs one Lyapunov solve instead of a second Riccati solve.

    - ``relative_difference``: ||Delta||_F / ||Q_c||_F for the Newton correction Delta
      at Q_c (:func:`newton_refine`): to first order Delta = Q* - Q_c, the distance to
      the exact solution Q*, found by another algorithm (Bartels-Stewart on the
      closed-loop matrix M = A_K + 2 R_c Q_c, not the invariant subspace of H_M);
    - ``anti_stable_margin``: min Re lambda(M) / max |lambda(M)|, > 0 when Q_c is the
      anti-stabilizing solution Prop:Main needs (M anti-Hurwitz; the Lyapunov solve
      then has a unique solution).
    """
    try:
        Delta, ev = _newton_correction(Qc, A_K, Rc, C_K)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"the Newton check of Q_c failed: {exc}") from exc
    Delta = 0.5 * (Delta + Delta.T)
    margin = float(ev.real.min() / max(np.abs(ev).max(), 1e-300)) if ev.size else 1.0
    return {"method": "newton",
            "relative_difference": float(np.linalg.norm(Delta) / np.linalg.norm(Qc)),
            "anti_stable_margin": margin}


def solve_spr_are(A_K: np.ndarray, Rc: np.ndarray, C_K: np.ndarray, method: str = "schur",
                  rtol: float = RESIDUAL_RTOL, refine: bool = False,
                  decomposition: HamiltonianSchur | None = None) -> RiccatiResult:
    """Symmetric positive definite solution Q_c of (AREFinal).

    Parameters
    ----------
    A_K : ndarray (n, n)
        A - B K, Hurwitz (Assump:A_BK).
    Rc : ndarray (n, n)
        R_c = R_c^T > 0.
    C_K : ndarray (n, n)
        -(K^T C + C^T K).
    method : {'schur', 'scipy', 'lanzon'}
    rtol : float
        Largest accepted relative residual.
    refine : bool
        Apply :func:`newton_refine` to the method's answer (reported as
        ``refinement_steps``).
    decomposition : HamiltonianSchur, optional
        The ordered Schur form of H_M for these matrices, when already computed (the
        ``schur`` route then does no decomposition of its own).

    Raises
    ------
    SolverError
        If the solution is not positive definite or its residual exceeds ``rtol``.
    AssumptionError
        If H_M has eigenvalues on the imaginary axis (schur route).
    """
    try:
        solver = _SOLVERS[method]
    except KeyError:
        raise ValueError(f"Unknown Riccati method {method!r}; expected one of {METHODS}") from None
    if method == "schur" and decomposition is not None:
        Qc, iters = _schur(A_K, Rc, C_K, decomposition)
    else:
        Qc, iters = solver(A_K, Rc, C_K)
    if not np.all(np.isfinite(Qc)):
        raise SolverError(f"Riccati method {method!r} returned non-finite entries")
    steps = 0
    if refine:
        Qc, steps = newton_refine(Qc, A_K, Rc, C_K)
    w = np.linalg.eigvalsh(Qc)
    if w[0] <= 0:
        raise SolverError(f"Riccati method {method!r}: Q_c is not positive definite "
                          f"(min eig {w[0]:.3e}); refusing it")
    res = are_residual(Qc, A_K, Rc, C_K)
    if not res <= rtol:
        raise SolverError(f"Riccati method {method!r}: relative residual {res:.2e} exceeds "
                          f"{rtol:.0e}; refusing the solution")
    return RiccatiResult(Qc=Qc, method=method, residual=res, iterations=iters,
                         min_eig=float(w[0]), max_eig=float(w[-1]), refinement_steps=steps)
