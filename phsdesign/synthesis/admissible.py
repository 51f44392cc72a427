"""Assump:Rc and the admissible R_c = alpha I: the test for one alpha, and the search for
the largest one (``design.R_c: auto``).

alpha is *admissible* when H_M(alpha) of eq. (HamiltonianMatrix) has no imaginary
eigenvalue (Assump:Rc) and the anti-stable solution Q_c of (AREFinal) is positive
definite (Prop:Main needs Q_c > 0; it can fail below the edge of Assump:Rc, see
:func:`admissible`).

**Assump:Rc in the frequency domain.** Write C_K = W S W^T (W of full column rank
r <= 2m, S = diag(+-1); a symmetric eigendecomposition) and G(w) = (i w I - A_K)^-1. If
H_M [x; y] = i w [x; y], the first block row gives y = (i w I - A_K) x / (2 alpha) and
the second -C_K x = (i w I + A_K^T) y; since i w I + A_K^T = -(i w I - A_K)^H, with
z = (i w I - A_K) x this is z = 2 alpha Phi(w) z, Phi(w) = G^H C_K G (Hermitian). So
i w is an eigenvalue of H_M(alpha) iff 1/(2 alpha) is an eigenvalue of Phi(w). The
nonzero eigenvalues of Phi are those of the r x r matrix R S R^H, G^H W = Q R.
gamma(w) = lambda_max Phi(w) is continuous and tends to 0 as w -> inf, so every level in
(0, gamma*] is attained, gamma* = sup gamma: Assump:Rc holds exactly on the interval
0 < alpha < alpha_rc = 1 / (2 gamma*) (for every alpha when gamma* <= 0).

**The search** (:func:`admissible_alpha`) needs one complex Schur form A_K = Z T Z^H for
every frequency: G^H W = Z (i w I - T)^-H Z^H W is one triangular solve with r
right-hand sides, O(n^2 r), against O(n^3) for a decomposition of H_M. gamma is
evaluated at w = 0 and at the imaginary parts of the eigenvalues of A_K (its peaks sit at
the lightly damped modes), then maximized around the best of them. The estimate is
*certified* like a level-set method (Boyd & Balakrishnan 1990; Bruinsma & Steinbuch
1990, for the H-infinity norm): at lo = 1 / (2 gamma_est (1 + rel/2)) the ordered Schur
form of H_M must have no eigenvalue on the axis by the rule of :func:`rc_test`; if it
has, those eigenvalues are frequencies where gamma >= 1/(2 lo), they and their
midpoints become candidates, and the estimate rises (a few rounds at most). The same
Schur form gives Q_c at lo: when Assump:Rc is the binding edge, the design costs two
decompositions of H_M in all (this one and the design's own at the chosen alpha), not
one per bisection step. (On every shipped config Q_c > 0 binds first; see below.)
hi = (1 + rel/2) / (2 gamma_est) is inadmissible: the level 1/(2 hi) < gamma(w_est) is
attained at two frequencies about w_est, where H_M(hi) has imaginary eigenvalues.

**Q_c > 0 below the edge.** Should Q_c(lo) not be positive definite (the paper's beam
at n_c = 160: Assump:Rc holds up to 0.2395 but Q_c > 0 only up to 0.226), the edge of
definiteness is the root of f(alpha) = lambda_min(alpha Q_c(alpha)) on (0, lo). f is
continuous there (Q_c = U21 U11^-1 exists as long as H_M has no imaginary eigenvalue)
and positive for small alpha (alpha Q_c tends to Pi_0^-1, Pi_0 > 0 the solution of
A_K Pi_0 + Pi_0 A_K^T + 2 I = 0). Q_c itself is nonincreasing in alpha:
d Q_c / d alpha = Y with M^T Y + Y M = -2 Q_c Q_c, M = A_K + 2 alpha Q_c anti-Hurwitz,
so Y <= 0 (Y = -Q_c X Q_c, X > 0 the solution of a Lyapunov equation of the Hurwitz
A_K + Q_c^-1 C_K, when Q_c is invertible); hence lambda_min(Q_c), which has the sign
of f, changes sign once. f itself is NOT monotone (tests/test_admissible.py has a
problem where it rises by 25 % from f(0+) before it falls to its root), but it is concave:
with Z = 2 alpha (-Q_c), A_K^T Z + Z A_K - Z Z - 2 alpha C_K = 0 and Z is the
anti-stabilizing solution, minus the stabilizing one of the time-reversed problem,
whose value function is concave in the constant term; so Z is convex in alpha and
f = -lambda_max(Z) / 2 concave, and its root is simple. The root is found by a
safeguarded Newton iteration on f in alpha (:func:`_definite_edge`: f' from one
Lyapunov solve, Newton steps from the bad side stay on it, the bracket by geometric
midpoints when a step leaves it), each Q_c(alpha) continued by Newton's method on
(AREFinal) from the prediction of the nearest point already solved (Lyapunov solves of
order n; an ordered Schur form of H_M only when that does not converge to the
anti-stabilizing solution).

The bisection of earlier versions (:func:`_bisect`, one ordered Schur form of H_M per
trial alpha) remains the fallback when the frequency-domain estimate does not certify.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .. import numerics
from ..errors import AssumptionError, SolverError
from .riccati import (
    HamiltonianSchur,
    are_residual,
    hamiltonian_schur,
    real_schur,
    split_indefinite,
)

#: Assump:Rc: an eigenvalue of H_M counts as imaginary when |Re lambda| is below this
#: many times its own round-off uncertainty (the rule of :mod:`phsdesign.numerics`).
NOISE_FACTOR = numerics.NOISE_FACTOR
#: Rounds of the level-set certification before falling back to bisection.
MAX_ROUNDS = 8
#: Candidate frequencies refined by a bounded scalar search, best first.
REFINED = 4
#: The continuation below the edge of Assump:Rc: Newton steps on (AREFinal) per alpha,
#: the relative residual they must reach, and the steps of the outer iteration.
NEWTON_STEPS = 8
NEWTON_RTOL = 1e-11
MAX_EDGE_STEPS = 40


@dataclass(frozen=True)
class RcCheck:
    """Result of the Assump:Rc test for one alpha."""

    alpha: float
    admissible: bool
    distance: float  # min |Re lambda(H_M)|
    relative_distance: float  # distance / ||H_M||_F
    noise_ratio: float  # min over eigenvalues of |Re lambda| / (eps ||H_M||_F kappa)
    n_rhp: int


def rc_test(hs: HamiltonianSchur, alpha: float) -> RcCheck:
    """Assump:Rc for R_c = alpha I from the ordered Schur form ``hs`` of H_M: no
    imaginary eigenvalue.

    An eigenvalue is taken as imaginary when |Re lambda| <= NOISE_FACTOR * eps *
    ||H_M||_F * kappa(lambda) (:func:`phsdesign.numerics.axis_test_from_schur`, the rule
    of :func:`phsdesign.numerics.imaginary_axis_test` on the same decomposition that
    gives Q_c); besides, exactly n eigenvalues must lie in the open right half-plane
    (the spectrum of a Hamiltonian matrix is symmetric about iR).
    """
    t = hs.axis_test(NOISE_FACTOR)
    d = float(np.abs(t.eigenvalues.real).min())
    ratio = t.min_ratio
    ok = ratio > NOISE_FACTOR and t.n_rhp == hs.n
    return RcCheck(alpha=float(alpha), admissible=bool(ok), distance=d,
                   relative_distance=d / t.norm, noise_ratio=ratio, n_rhp=t.n_rhp)


def _imaginary_frequencies(hs: HamiltonianSchur) -> np.ndarray:
    """|Im lambda| of the eigenvalues of ``hs`` that the rule of :func:`rc_test` puts on
    the axis."""
    t = hs.axis_test(NOISE_FACTOR)
    return np.abs(t.eigenvalues[t.imaginary].imag)


def check_rc(A_K, C_K, alpha: float) -> RcCheck:
    """Assump:Rc for R_c = alpha I (:func:`rc_test` on a fresh decomposition)."""
    n = A_K.shape[0]
    return rc_test(hamiltonian_schur(A_K, alpha * np.eye(n), C_K), alpha)


def _spr_admissible(A_K, C_K, alpha: float, hs: HamiltonianSchur) -> bool:
    """The Schur route's own checks on ``hs``: n anti-stable eigenvalues, Q_c > 0 and a
    small residual."""
    return _definiteness(A_K, C_K, alpha, hs)[0]


def _definiteness(A_K, C_K, alpha: float, hs: HamiltonianSchur) -> tuple[bool, float]:
    """(the checks of :func:`_spr_admissible`, lambda_min(alpha Q_c)); nan when there is
    no Q_c."""
    try:
        Qc = hs.solution()
    except (AssumptionError, np.linalg.LinAlgError):
        return False, float("nan")
    if not np.all(np.isfinite(Qc)):
        return False, float("nan")
    f = float(alpha * np.linalg.eigvalsh(Qc)[0])
    if not f > 0:
        return False, f
    ok = bool(are_residual(Qc, A_K, alpha * np.eye(A_K.shape[0]), C_K) < 1e-6)
    return ok, f


def admissible(A_K, C_K, alpha: float, fast: bool = False) -> bool:
    """alpha is admissible: Assump:Rc holds AND the anti-stable solution is Q_c > 0.

    Measured on the beam (n_c = 320, alpha = 0.05; n_c = 160, alpha in (0.226, 0.2395)):
    Assump:Rc holds (H_M has no imaginary eigenvalue for any alpha below 0.0749,
    resp. 0.2395; tests/test_riccati.py checks this in the frequency domain) but the
    anti-stable solution of (AREFinal) is indefinite (all three methods agree). That
    solution is the maximal one (for X = -Q_c, (AREFinal) is a standard Riccati equation
    whose solutions all lie above its anti-stabilizing one), so then no solution Q_c > 0
    exists. The eigenvalue test alone is therefore not enough to bracket alpha.

    One ordered Schur form of H_M serves both tests. ``fast=True`` skips the
    imaginary-axis rule (its condition numbers) and keeps the Schur route's own checks:
    n eigenvalues in the right half-plane, Q_c > 0 and a small residual. It is implied
    by the full test, so a ``fast`` rejection is a rejection.
    """
    return _admissible_at(A_K, C_K, alpha, fast)[0]


def _admissible_at(A_K, C_K, alpha, fast):
    try:
        hs = hamiltonian_schur(A_K, alpha * np.eye(A_K.shape[0]), C_K)
    except (np.linalg.LinAlgError, SolverError):
        return False, None
    if not _spr_admissible(A_K, C_K, alpha, hs):
        return False, hs
    return (True if fast else rc_test(hs, alpha).admissible), hs


class PopovFunction:
    """gamma(w) = lambda_max(G(w)^H C_K G(w)), G(w) = (i w I - A_K)^-1, from one complex
    Schur form of A_K (module docstring). ``calls`` counts the evaluations."""

    def __init__(self, A_K: np.ndarray, C_K: np.ndarray):
        self.T, Z = sla.schur(A_K, output="complex")
        B1, B2 = split_indefinite(C_K)
        self.V = Z.conj().T @ np.hstack([B1, B2])
        self.S = np.r_[np.ones(B1.shape[1]), -np.ones(B2.shape[1])]
        self.eigenvalues = np.diag(self.T).copy()
        self.calls = 0

    def __call__(self, w: float) -> float:
        self.calls += 1
        if self.V.shape[1] == 0:  # C_K = 0: Phi = 0
            return 0.0
        M = -self.T.copy()
        M[np.diag_indices_from(M)] += 1j * w
        Y = sla.solve_triangular(M, self.V, trans="C", check_finite=False)
        R = np.linalg.qr(Y, mode="r")
        return float(np.linalg.eigvalsh((R * self.S) @ R.conj().T)[-1])

    def maximize(self, ws) -> tuple[float, float]:
        """(gamma, w) at the best of the frequencies ``ws``, refined by a golden-section
        search around the REFINED best, on [w0 - 5 d, w0 + 5 d], d the damping of the
        nearest mode, down to 1e-3 d (a resonance peak is flat to 1e-6 there; the level
        test of :func:`rc_edge` checks the result in any case)."""
        ws = np.unique(np.abs(np.asarray(ws, float)))
        vals = np.array([self(w) for w in ws])
        best = int(np.argmax(vals))
        g_best, w_best = float(vals[best]), float(ws[best])
        lam = self.eigenvalues
        for j in np.argsort(vals)[::-1][:REFINED]:
            w0 = float(ws[j])
            k = int(np.argmin(np.abs(np.abs(lam.imag) - w0)))
            d = max(abs(lam[k].real), 1e-9 * w0, 1e-12)
            w, g = numerics.golden_section(lambda x: -self(x), max(w0 - 5 * d, 0.0),
                                           w0 + 5 * d, xtol=1e-3 * d)
            if -g > g_best:
                g_best, w_best = -g, w
        return g_best, w_best


@dataclass(frozen=True)
class AlphaBounds:
    """The bracket of the largest admissible alpha and how it was found.

    ``lo`` is admissible (Assump:Rc by the rule of :func:`rc_test` and Q_c > 0), ``hi``
    is not; ``rc_lo`` < ``rc_hi`` bracket the edge of Assump:Rc alone (inf when it holds
    for every alpha). ``frequency``: where H_M(rc_hi) has its imaginary eigenvalue
    (level-set search; nan for bisection). ``decompositions``: ordered Schur forms of
    H_M computed; ``evaluations``: of the frequency function."""

    lo: float
    hi: float
    rc_lo: float
    rc_hi: float
    frequency: float
    method: str
    decompositions: int
    evaluations: int
    schur: HamiltonianSchur | None = None  # the decomposition at lo, when kept
    newton_points: int = 0  # alphas solved by continuation (Lyapunov solves, no Schur)

    def info(self) -> dict:
        return {"method": self.method, "rc_edge": [self.rc_lo, self.rc_hi],
                "frequency": self.frequency, "schur_forms": self.decompositions,
                "frequency_evaluations": self.evaluations,
                "continuation_points": self.newton_points}


def rc_edge(A_K, C_K, rel: float = 5e-3):
    """The edge of Assump:Rc by the certified frequency-domain search of the module
    docstring: (lo, hi, w, hs_lo, schur forms, evaluations), hs_lo the ordered Schur form
    of H_M at lo; None when it does not certify, or finds no positive gamma (then
    Assump:Rc may hold for every alpha; the caller bisects)."""
    n = A_K.shape[0]
    pf = PopovFunction(A_K, C_K)
    gamma, w = pf.maximize(np.r_[0.0, pf.eigenvalues.imag])
    forms = 0
    margin = 1.0 + 0.5 * rel
    for _ in range(MAX_ROUNDS):
        if not gamma > 0:  # no positive level found: nothing to certify from (bisect)
            return None
        lo = 1.0 / (2.0 * gamma * margin)
        try:
            hs = hamiltonian_schur(A_K, lo * np.eye(n), C_K)
        except (np.linalg.LinAlgError, SolverError):
            return None
        forms += 1
        if rc_test(hs, lo).admissible:
            # at hi the level 1/(2 hi) lies below gamma(w) by rel/2: attained on both
            # sides of w whatever the round-off of gamma(w)
            return lo, (1.0 + 0.5 * rel) / (2.0 * gamma), w, hs, forms, pf.calls
        # eigenvalues on the axis: frequencies where gamma >= 1/(2 lo) > gamma_est
        wi = np.sort(_imaginary_frequencies(hs))
        cand = np.r_[wi, 0.5 * (wi[1:] + wi[:-1])] if wi.size else wi
        g2, w2 = pf.maximize(np.r_[cand, w]) if cand.size else (gamma, w)
        if g2 > gamma * (1.0 + 0.25 * rel):
            gamma, w = g2, w2
        else:  # no higher peak found: eigenvalues near the axis by the noise rule alone
            margin *= 1.0 + 4.0 * rel
    return None


def admissible_alpha(A_K, C_K, rel: float = 5e-3, start: float = 1.0,
                     max_expand: int = 60) -> AlphaBounds:
    """The bracket [lo, hi] of the largest admissible alpha (R_c = alpha I) with
    hi / lo <= 1 + rel (about), by the search of the module docstring; the bisection of
    :func:`_bisect` (from ``start``) when that does not certify."""
    edge = rc_edge(A_K, C_K, rel)
    if edge is None:
        return _bisection_bounds(A_K, C_K, start, rel, max_expand)
    rc_lo, rc_hi, w, hs, forms, calls = edge
    if _spr_admissible(A_K, C_K, rc_lo, hs):
        return AlphaBounds(rc_lo, rc_hi, rc_lo, rc_hi, w, "level set", forms, calls, hs)
    try:
        Qb = hs.solution()
    except (AssumptionError, np.linalg.LinAlgError):
        Qb = None
    edge = _definite_edge(A_K, C_K, rc_lo, Qb, rel) if Qb is not None else None
    if edge is None:
        b = _bisection_bounds(A_K, C_K, start, rel, max_expand)
        return AlphaBounds(b.lo, b.hi, rc_lo, rc_hi, w, "level set + bisection",
                           forms + b.decompositions, calls, b.schur)
    lo, hi, f_forms, steps = edge
    return AlphaBounds(lo, hi, rc_lo, rc_hi, w, "level set + Newton continuation",
                       forms + f_forms, calls, None, steps)


def _kept_fast(A_K, C_K, a, kept):
    good, hs = _admissible_at(A_K, C_K, a, fast=True)
    kept["forms"] = kept.get("forms", 0) + 1
    if good:
        kept[a] = hs
    return good


@dataclass
class _Point:
    """Q_c at one alpha with f = lambda_min(alpha Q_c), f' and Y = d Q_c / d alpha."""

    alpha: float
    Q: np.ndarray
    Y: np.ndarray
    f: float
    df: float

    @property
    def ok(self) -> bool:
        return self.f > 0


def _lyapunov_solver(M: np.ndarray):
    """X -> the solution of M^T X + X M = q for any q from one real Schur form of M^T
    (the arithmetic of :func:`phsdesign.synthesis.riccati.lyapunov`), and the
    eigenvalues of M."""
    r, u, ev, _ = real_schur(M.T)

    def solve(q):
        y, scale, info = sla.lapack.dtrsyl(r, r, u.T @ q @ u, tranb="T")
        if info < 0:
            raise ValueError(f"dtrsyl: illegal value in argument {-info}")
        return u @ (y * scale) @ u.T

    return solve, ev


def _point(A_K, C_K, a: float, Q0: np.ndarray | None):
    """Q_c(a) by Newton's method on (AREFinal) from ``Q0`` (a Lyapunov equation a step,
    M^T D + D M = -Res(Q), M = A_K + 2 a Q), or from an ordered Schur form of H_M when
    ``Q0`` is None or Newton does not converge to the anti-stabilizing solution (M
    anti-Hurwitz). The Schur form of M at the final Q also gives Y = d Q_c / d alpha
    (M^T Y + Y M = -2 Q Q). Returns (_Point, Schur forms of H_M used), (None, forms)
    when there is no anti-stabilizing solution."""
    n = A_K.shape[0]
    forms = 0
    Q = Q0
    for _attempt in range(2):
        if Q is None:
            forms += 1
            try:
                Q = hamiltonian_schur(A_K, a * np.eye(n), C_K).solution()
            except (AssumptionError, np.linalg.LinAlgError, SolverError):
                return None, forms
        try:
            for step in range(NEWTON_STEPS + 1):
                solve, evM = _lyapunov_solver(A_K + 2.0 * a * Q)
                t1 = A_K.T @ Q
                t3 = 2.0 * a * Q @ Q
                Res = t1 + t1.T + t3 + C_K
                scale = 2 * np.linalg.norm(t1) + np.linalg.norm(t3) + np.linalg.norm(C_K)
                if np.linalg.norm(Res) < NEWTON_RTOL * scale:
                    break
                if step == NEWTON_STEPS:
                    raise np.linalg.LinAlgError("no convergence")
                D = solve(-Res)
                Q = Q + 0.5 * (D + D.T)
            ok = bool(np.all(evM.real > 0))  # the anti-stabilizing solution
            Y = solve(-2.0 * Q @ Q) if ok else None
        except (np.linalg.LinAlgError, ValueError):
            ok = False
        if ok and np.all(np.isfinite(Y)):
            break
        if forms:
            return None, forms
        Q = None  # Newton failed or found another solution: the Schur form decides
    w, V = np.linalg.eigh(a * Q)
    v = V[:, 0]
    Y = 0.5 * (Y + Y.T)
    return _Point(a, Q, Y, float(w[0]), float(v @ (Q + a * Y) @ v)), forms


def _definite_edge(A_K, C_K, b: float, Qb: np.ndarray, rel: float):
    """The edge of Q_c > 0 below ``b`` (Q_c(b) = ``Qb`` is not positive definite;
    Assump:Rc holds on (0, b]): (lo, hi, forms, Newton points) with lo admissible
    (Q_c > 0, the anti-stabilizing solution to NEWTON_RTOL) and hi not, hi / lo <=
    1 + rel; None when the iteration does not converge (the caller bisects).

    A safeguarded Newton iteration on f(alpha) = lambda_min(alpha Q_c(alpha)) (module
    docstring) with f' = v^T (Q_c + alpha Y) v, Y = d Q_c / d alpha from one Lyapunov
    solve; each Q_c(alpha) by Newton's method on (AREFinal) from the prediction
    Q_c + (alpha - alpha_0) Y of the nearest point already computed: the continuation
    reuses every solution, and costs Lyapunov solves of order n instead of a Schur form
    of H_M (order 2n) at each trial alpha."""
    forms = 0
    cur, forms = _point(A_K, C_K, b, Qb)
    if cur is None or cur.ok:
        return None
    good, bad = None, cur

    def at(c):
        nonlocal forms
        near = min((p for p in (good, bad) if p is not None),
                   key=lambda p: abs(np.log(p.alpha / c)))
        new, k = _point(A_K, C_K, c, near.Q + (c - near.alpha) * near.Y)
        forms += k
        return new

    for it in range(MAX_EDGE_STEPS):
        if good is None:  # a point below the edge first: Newton from there overshoots
            new = at(0.5 * bad.alpha)  # at most to just above the edge (f is concave)
        else:
            if bad.alpha / good.alpha <= 1.0 + rel:
                return good.alpha, bad.alpha, forms, it
            c = cur.alpha - cur.f / cur.df if cur.df < 0 else float("nan")
            if abs(c - cur.alpha) < 0.25 * rel * cur.alpha:  # converged: straddle the root
                c = c * (1.0 - 0.5 * rel) if not cur.ok else c * (1.0 + 0.5 * rel)
            if not good.alpha < c < bad.alpha:
                c = float(np.sqrt(good.alpha * bad.alpha))
            new = at(c)
        if new is None:
            return None
        if new.ok:
            good = new
        else:
            bad = new
        cur = new
    return None


def _bisection_bounds(A_K, C_K, start, rel, max_expand) -> AlphaBounds:
    kept = {}
    lo, hi = _bisect(lambda a: _kept_fast(A_K, C_K, a, kept), start, rel, max_expand)
    hs = kept.get(lo)
    forms = kept.get("forms", 0)
    if not (lo == 0.0 or (hs is not None and rc_test(hs, lo).admissible)):
        lo, hi = _bisect(lambda a: admissible(A_K, C_K, a), start, rel, max_expand)
        hs = None
    return AlphaBounds(lo, hi, float("nan"), float("nan"), float("nan"), "bisection",
                       forms, 0, hs)


def admissible_alpha_bound(A_K, C_K, start: float = 1.0, rel: float = 5e-3,
                           max_expand: int = 60, criterion: str = "spr"
                           ) -> tuple[float, float]:
    """Bracket (lo, hi) of the largest admissible alpha (R_c = alpha I): lo admissible,
    hi not, hi / lo about 1 + rel; hi = inf when no inadmissible alpha exists.

    ``criterion="spr"``: admissible means :func:`admissible` (Assump:Rc and Q_c > 0),
    by :func:`admissible_alpha`; ``criterion="rc"``: Assump:Rc alone
    (:func:`check_rc`), by :func:`rc_edge`. Both fall back to bisection from ``start``
    (:func:`_bisect`) when the frequency-domain search does not certify.
    """
    if criterion == "spr":
        b = admissible_alpha(A_K, C_K, rel, start, max_expand)
        return b.lo, b.hi
    if criterion == "rc":
        edge = rc_edge(A_K, C_K, rel)
        if edge is not None:
            return edge[0], edge[1]
        return _bisect(lambda a: check_rc(A_K, C_K, a).admissible, start, rel, max_expand)
    raise ValueError(f"unknown criterion {criterion!r}")


def _bisect(ok, start, rel, max_expand) -> tuple[float, float]:
    """Bracket the edge of {a : ok(a)} = (0, a*) in log scale: from ``start``, expand the
    bracket by factors of 4, then bisect until hi/lo < 1 + rel. Returns (lo, hi) with
    ok(lo) and not ok(hi); (lo, inf) when no failing a was found, (0, hi) when no
    passing one."""
    lo, hi = None, None
    a = float(start)
    if ok(a):
        lo = a
        for _ in range(max_expand):
            a *= 4.0
            if not ok(a):
                hi = a
                break
            lo = a
        else:
            return lo, float("inf")
    else:
        hi = a
        for _ in range(max_expand):
            a /= 4.0
            if ok(a):
                lo = a
                break
            hi = a
        else:
            return 0.0, hi
    while hi / lo > 1.0 + rel:
        mid = np.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def bounds_text(A_K, C_K, alpha) -> str:
    """The admissible range for an error message: Assump:Rc alone, and with Q_c > 0."""
    b = admissible_alpha(A_K, C_K, start=alpha)
    hi_rc = b.rc_hi if b.method != "bisection" else \
        admissible_alpha_bound(A_K, C_K, start=alpha, criterion="rc")[1]
    return (f"Assump:Rc holds for alpha < {hi_rc:.3g} and Q_c > 0 exists for alpha < "
            f"{b.hi:.3g}: admissible alpha < {b.hi:.3g} (alpha = {b.lo:.3g} passes); use "
            f"design.R_c: auto")
