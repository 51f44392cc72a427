"""The SPR Riccati equation, paper eq. (AREFinal), its Hamiltonian H_M and Assump:Rc.

    A_K^T Q_c + Q_c A_K + 2 Q_c R_c Q_c + C_K = 0,  A_K = A - B K,  C_K = -(K^T C + C^T K)

References used here, none of them produced by the code under test:
- agreement of the three independent routes (ordered Schur of H_M, scipy on the dual
  equation, the recursion of Lanzon et al. 2008), each with its own residual;
- a scalar plant whose Q_c, K, L and admissible alpha follow in closed form;
- scipy / python-control called on the primal equation as written (the sign trap);
- a frequency-domain characterisation of Assump:Rc (derived in
  :func:`rc_bound_frequency`), independent of any eigenvalue computation of H_M.
"""

from __future__ import annotations

import functools
from pathlib import Path
from types import SimpleNamespace

import control
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq, minimize_scalar

import phsdesign
from phsdesign.errors import AssumptionError, SolverError
from phsdesign.plant.discretize import PHSystem
from phsdesign.spec.config import resolve, weight_matrix
from phsdesign.synthesis import riccati
from phsdesign.synthesis.pipeline import admissible_alpha_bound, check_rc, design
from phsdesign.synthesis.riccati import METHODS, hamiltonian, solve_spr_are, split_indefinite

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
PAPER = ["beam.yaml", "beam_design2.yaml"]
EPS = np.finfo(float).eps



# ----------------------------------------------------------------------------- helpers
@functools.cache
def paper_problem(config: str, n_c: int | None = None) -> SimpleNamespace:
    """A_K, C_K, R_c of a shipped config, with K from python-control's lqr directly."""
    over = [f"plant.n_c={n_c}"] if n_c else []
    cfg = phsdesign.load_config(CONFIGS / config, over)
    P = phsdesign.build_plant(cfg)
    A, B, C = P.A, P.B, P.C
    lqr = cfg["design"]["lqr"]
    Qw = weight_matrix(lqr["Q"], P.n, "Q")
    Rw = weight_matrix(lqr["R"], P.m, "R")
    K, _, _ = control.lqr(A, B, Qw, Rw)
    K = np.asarray(K)
    return SimpleNamespace(cfg=cfg, P=P, A=A, B=B, C=C, K=K, A_K=A - B @ K,
                           C_K=-(K.T @ C + C.T @ K), alpha=cfg["design"]["R_c"], n=P.n)


def residual(Qc, A_K, Rc, C_K) -> float:
    """||A_K^T Q + Q A_K + 2 Q R_c Q + C_K||_F over the sum of the terms' norms."""
    t1 = A_K.T @ Qc
    t3 = 2.0 * Qc @ Rc @ Qc
    res = t1 + t1.T + t3 + C_K
    return np.linalg.norm(res) / (2 * np.linalg.norm(t1) + np.linalg.norm(t3)
                                  + np.linalg.norm(C_K))


def rel(X, Y) -> float:
    return float(np.linalg.norm(X - Y) / np.linalg.norm(Y))


def anti_stable_solution(A_K, Rc, C_K):
    """Q_c from the anti-stable invariant subspace of H_M, computed here from scratch."""
    n = A_K.shape[0]
    H = np.block([[A_K, 2.0 * Rc], [-C_K, -A_K.T]])
    _, U, sdim = sla.schur(H, output="real", sort="rhp")
    assert sdim == n
    X = U[n:, :n] @ np.linalg.inv(U[:n, :n])
    return 0.5 * (X + X.T)


@functools.cache
def solution(config: str, method: str, refine: bool):
    p = paper_problem(config)
    return solve_spr_are(p.A_K, p.alpha * np.eye(p.n), p.C_K, method, refine=refine)


# --------------------------------------------------- the three methods, paper designs
@pytest.mark.parametrize("refine", [False, True], ids=["raw", "refined"])
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("config", PAPER)
def test_method_residual_and_definiteness(config, method, refine):
    """Each method alone (refine=False: no Newton polish) solves (AREFinal) to 1e-10."""
    p = paper_problem(config)
    Rc = p.alpha * np.eye(p.n)
    r = solution(config, method, refine)
    Qc = r.Qc
    assert np.array_equal(Qc, Qc.T)
    assert residual(Qc, p.A_K, Rc, p.C_K) < 1e-10
    assert r.residual < 1e-10
    w = np.linalg.eigvalsh(Qc)
    assert w[0] > 0
    assert r.min_eig == pytest.approx(w[0], rel=1e-6)
    assert r.max_eig == pytest.approx(w[-1], rel=1e-12)
    # the wanted solution is the anti-stabilizing one (NUMERICS.md)
    assert np.linalg.eigvals(p.A_K + 2.0 * Rc @ Qc).real.min() > 0
    if not refine:
        assert r.refinement_steps == 0


@pytest.mark.parametrize("refine", [False, True], ids=["raw", "refined"])
@pytest.mark.parametrize("config", PAPER)
def test_methods_agree(config, refine):
    """Pairwise relative difference of Q_c below 1e-8 for the three routes."""
    sols = {m: solution(config, m, refine).Qc for m in METHODS}
    for i, a in enumerate(METHODS):
        for b in METHODS[i + 1:]:
            assert rel(sols[a], sols[b]) < 1e-8, (a, b)


@pytest.mark.parametrize("config", PAPER)
def test_schur_matches_independent_schur(config):
    """The schur route equals a from-scratch ordered Schur of H_M (no refinement)."""
    p = paper_problem(config)
    Rc = p.alpha * np.eye(p.n)
    assert rel(solution(config, "schur", False).Qc, anti_stable_solution(p.A_K, Rc, p.C_K)) \
        < 1e-10


def test_newton_refine_lowers_the_residual():
    """newton_refine from a perturbed Q_c returns to the solution (quadratic convergence)."""
    p = paper_problem("beam.yaml")
    Rc = p.alpha * np.eye(p.n)
    Q0 = solution("beam.yaml", "schur", True).Qc
    rng = np.random.default_rng(0)
    E = rng.standard_normal(Q0.shape)
    Qp = Q0 + 1e-7 * np.linalg.norm(Q0) * (E + E.T) / np.linalg.norm(E + E.T)
    r0 = residual(Qp, p.A_K, Rc, p.C_K)
    Qr, steps = riccati.newton_refine(Qp, p.A_K, Rc, p.C_K, max_steps=3)
    assert steps >= 1
    assert residual(Qr, p.A_K, Rc, p.C_K) < 1e-3 * r0
    assert rel(Qr, Q0) < 1e-9


def test_lanzon_takes_several_standard_ares():
    """Lanzon's recursion is an iteration (NUMERICS.md: about 13-15 AREs here)."""
    for config in PAPER:
        assert 5 <= solution(config, "lanzon", False).iterations <= 40


def test_unknown_method_is_named():
    p = paper_problem("beam.yaml")
    with pytest.raises(ValueError, match="Unknown Riccati method 'newton'"):
        solve_spr_are(p.A_K, np.eye(p.n), p.C_K, "newton")


def test_split_indefinite_inertia():
    """K^T C + C^T K = B1 B1^T - B2 B2^T with m positive and m negative directions."""
    p = paper_problem("beam.yaml")
    S = p.K.T @ p.C + p.C.T @ p.K
    B1, B2 = split_indefinite(S)
    m = p.K.shape[0]
    assert B1.shape == (p.n, m) and B2.shape == (p.n, m)
    assert rel(B1 @ B1.T - B2 @ B2.T, S) < 1e-13


def test_hamiltonian_structure():
    """H_M of eq. (HamiltonianMatrix) is Hamiltonian: J H is symmetric, J = [[0, I], [-I, 0]]."""
    p = paper_problem("beam.yaml")
    H = hamiltonian(p.A_K, p.alpha * np.eye(p.n), p.C_K)
    n = p.n
    J = np.block([[np.zeros((n, n)), np.eye(n)], [-np.eye(n), np.zeros((n, n))]])
    JH = J @ H
    assert np.linalg.norm(JH - JH.T) <= 1e-15 * np.linalg.norm(JH)
    assert np.array_equal(H[:n, :n], p.A_K) and np.array_equal(H[:n, n:], 2 * p.alpha * np.eye(n))


# --------------------------------------------------------------------- the sign trap
@pytest.mark.parametrize("solver", ["scipy", "control"])
@pytest.mark.parametrize("config", PAPER)
def test_sign_trap_primal_stabilizing_solution_is_rejected(config, solver, monkeypatch):
    """The stabilizing solution of (AREFinal) as written is not positive definite.

    In scipy's form a^T X + X a - X b r^-1 b^T X + q = 0, (AREFinal) is a = A_K, b = I,
    r = -(2 R_c)^-1, q = C_K. Both scipy and control.care return its *stabilizing*
    solution X (A_K + 2 R_c X Hurwitz), a genuine solution that is negative definite
    here. Fed to the acceptance checks of solve_spr_are in place of a method's answer it
    is refused, and so is -X (a silent sign flip: positive definite, but no solution).
    The pipeline's own Q_c is positive definite with A_K + 2 R_c Q_c anti-Hurwitz.
    """
    p = paper_problem(config)
    Rc = p.alpha * np.eye(p.n)
    r = -0.5 * np.linalg.inv(Rc)
    if solver == "scipy":
        X = sla.solve_continuous_are(p.A_K, np.eye(p.n), p.C_K, r)
    else:
        X, _, _ = control.care(p.A_K, np.eye(p.n), p.C_K, r)
    X = 0.5 * (X + X.T)
    assert residual(X, p.A_K, Rc, p.C_K) < 1e-10  # it does solve the equation
    assert np.linalg.eigvals(p.A_K + 2 * Rc @ X).real.max() < 0  # stabilizing
    assert np.linalg.eigvalsh(X)[0] < 0  # ... and not positive definite

    for candidate in (X, -X):
        monkeypatch.setitem(riccati._SOLVERS, "schur",
                            lambda A_K, Rc, C_K, _X=candidate: (_X.copy(), 1))
        for refine in (False, True):
            with pytest.raises(SolverError, match=r"not positive definite|residual"):
                solve_spr_are(p.A_K, Rc, p.C_K, "schur", refine=refine)
    monkeypatch.undo()

    d = design(p.cfg)
    Qc = d.ph.Qc
    assert np.linalg.eigvalsh(Qc)[0] > 0
    assert np.linalg.eigvals(p.A_K + 2 * Rc @ Qc).real.min() > 0
    assert rel(X, Qc) > 1.0


# ------------------------------------------------------------ closed form: one state
def scalar_plant(r, q, b) -> PHSystem:
    """x' = (j - r) q x + b u, y = b q x with j = 0 (a 1x1 skew matrix is zero)."""
    return PHSystem(J=np.zeros((1, 1)), R=np.array([[r]]), Q=np.array([[q]]),
                    B=np.array([[b]]), grid={}, h=1.0, N=1, pde=None,
                    input_names=("u",), output_names=("y",))


SCALAR_CASES = [  # r, q, b, Q_LQR, R_LQR, alpha
    (0.5, 2.0, 1.5, 3.0, 0.5, 0.7),
    (0.0, 1.0, 1.0, 1.0, 1.0, 1.0),  # lossless: A = 0
    (1.0, 4.0, -0.3, 10.0, 2.0, 25.0),  # negative b, large alpha
]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("case", SCALAR_CASES)
def test_scalar_closed_form(case, method):
    r"""One-state PHS, whole pipeline against a hand computation.

    Plant: A = a = -r q, B = b, C = b q. LQR with weights Q_w, R_w: the scalar ARE
    2 a S - S^2 b^2 / R_w + Q_w = 0 has the stabilizing root
    S = R_w (a + sqrt(a^2 + b^2 Q_w / R_w)) / b^2, so K = b S / R_w
    = (a + sqrt(a^2 + b^2 Q_w / R_w)) / b and a_K = a - b K = -sqrt(a^2 + b^2 Q_w/R_w) < 0.

    (AREFinal) with R_c = alpha: 2 a_K Q + 2 alpha Q^2 + c_K = 0, c_K = -2 K C = -2 K b q.
    Its roots are Q = (-a_K +- sqrt(a_K^2 - 2 alpha c_K)) / (2 alpha). Here
    K b q = q (a + sqrt(...)) > 0, so c_K < 0 and the square root exceeds |a_K|: the
    "+" root is positive and the "-" root negative. The "+" root is the anti-stable one,
    a_K + 2 alpha Q = +sqrt(a_K^2 - 2 alpha c_K) > 0, and H_M = [[a_K, 2 alpha],
    [-c_K, -a_K]] has the real eigenvalues +-sqrt(a_K^2 - 2 alpha c_K) for every alpha
    (Assump:Rc always holds). Then (JcBcL): J_c = 0 (scalar skew), B_c = L = K / Q_c,
    eq. (Rc) gives back R_c = -(2 a_K / Q_c + c_K / Q_c^2) / 2 = alpha, and
    A - L C = a - K b q / Q_c < 0.
    """
    r, q, b, qw, rw, alpha = case
    P = scalar_plant(r, q, b)
    a = -r * q
    root = np.sqrt(a**2 + b**2 * qw / rw)
    K = (a + root) / b
    a_K = a - b * K
    c_K = -2.0 * K * b * q
    Qc = (-a_K + np.sqrt(a_K**2 - 2 * alpha * c_K)) / (2 * alpha)
    assert Qc > 0 and a_K == pytest.approx(-root)

    cfg = resolve({"name": "scalar", "plant": {"model": "wave", "n_c": 2},
                   "design": {"lqr": {"Q": qw, "R": rw}, "R_c": alpha,
                              "riccati": {"method": method, "refine": False}}})
    d = design(cfg, plant=P)
    assert d.K[0, 0] == pytest.approx(K, rel=1e-10)
    c = d.ph
    assert c.Qc[0, 0] == pytest.approx(Qc, rel=1e-10)
    assert c.Jc[0, 0] == 0.0
    assert c.Rc[0, 0] == pytest.approx(alpha, rel=1e-10)
    assert d.L[0, 0] == pytest.approx(K / Qc, rel=1e-10)
    assert d.diagnostics["spectral_abscissa"]["A_LC"] == pytest.approx(a - K * b * q / Qc,
                                                                       rel=1e-10)
    ev = np.sort(np.linalg.eigvals(hamiltonian(np.array([[a_K]]), np.array([[alpha]]),
                                               np.array([[c_K]]))).real)
    assert ev == pytest.approx([-np.sqrt(a_K**2 - 2 * alpha * c_K),
                                np.sqrt(a_K**2 - 2 * alpha * c_K)], rel=1e-12)

    # the sign trap in miniature: the primal stabilizing solver returns the "-" root
    X = sla.solve_continuous_are(np.array([[a_K]]), np.eye(1), np.array([[c_K]]),
                                 np.array([[-0.5 / alpha]]))
    assert X[0, 0] == pytest.approx((-a_K - np.sqrt(a_K**2 - 2 * alpha * c_K)) / (2 * alpha),
                                    rel=1e-10)
    assert X[0, 0] < 0


# given (non-LQR) K with K b q < 0, so c_K > 0: a_K = -2 + 1 = -1, c_K = 2
A_K_POS = np.array([[-1.0]])
C_K_POS = np.array([[2.0]])


@pytest.mark.parametrize("method", METHODS)
def test_scalar_two_positive_roots_takes_the_anti_stable_one(method):
    r"""c_K > 0: both roots positive below the bound, the larger one is wanted.

    With a_K = -1, c_K = 2, R_c = alpha: Q = (1 +- sqrt(1 - 4 alpha)) / (2 alpha), real
    for alpha < alpha* = a_K^2 / (2 c_K) = 1/4. For alpha = 0.1 the roots are
    5 +- sqrt(15) = 8.873 and 1.127, both positive; only the larger makes
    a_K + 2 alpha Q = sqrt(1 - 4 alpha) > 0 (anti-Hurwitz, NUMERICS.md).
    """
    alpha = 0.1
    r = solve_spr_are(A_K_POS, np.array([[alpha]]), C_K_POS, method, refine=False)
    assert r.Qc[0, 0] == pytest.approx(5 + np.sqrt(15), rel=1e-10)


@pytest.mark.parametrize("method", METHODS)
def test_scalar_beyond_the_bound_every_method_refuses(method):
    """alpha = 0.3 > 1/4: H_M = [[-1, 0.6], [-2, 1]] has eigenvalues +-i sqrt(0.2).

    No real solution exists; every method must raise instead of returning a number.
    """
    H = hamiltonian(A_K_POS, np.array([[0.3]]), C_K_POS)
    ev = np.linalg.eigvals(H)
    assert np.abs(ev.real).max() < 1e-15 and np.abs(ev.imag) == pytest.approx(np.sqrt(0.2))
    assert not check_rc(A_K_POS, C_K_POS, 0.3).admissible
    with pytest.raises((AssumptionError, SolverError)):
        solve_spr_are(A_K_POS, np.array([[0.3]]), C_K_POS, method)


def test_scalar_admissible_alpha_bound_brackets_the_closed_form():
    """admissible_alpha_bound brackets alpha* = a_K^2 / (2 c_K) = 1/4 to its tolerance."""
    lo, hi = admissible_alpha_bound(A_K_POS, C_K_POS)
    assert lo <= 0.25 <= hi
    assert hi / lo < 1.01
    assert check_rc(A_K_POS, C_K_POS, 0.2499).admissible
    assert not check_rc(A_K_POS, C_K_POS, 0.2501).admissible


# ------------------------------------------ Assump:Rc, frequency-domain reference
def _popov_min(A_K, F, E, w):
    """Smallest eigenvalue of G^(1/2) E G^(1/2), G = W^H W, W = (-i w I - A_K^T)^-1 F."""
    n = A_K.shape[0]
    W = np.linalg.solve(-1j * w * np.eye(n) - A_K.T, F)
    Rr = np.linalg.cholesky(W.conj().T @ W)
    return float(np.linalg.eigvalsh(Rr.conj().T @ E @ Rr)[0])


def rc_bound_frequency(A_K, K, C):
    r"""Largest alpha for which H_M (R_c = alpha I) has no imaginary eigenvalue.

    Derivation. Write K^T C + C^T K = F E F^T with F = [K^T, C^T] (n x 2m) and
    E = [[0, I], [I, 0]]. If H_M [x; y] = i w [x; y], the second block row gives
    y = (i w I + A_K^T)^-1 F E F^T x and the first (i w I - A_K) x = 2 alpha y. With
    M = i w I - A_K one has i w I + A_K^T = -M^H, so for v = E F^T x:
    v = -2 alpha E W^H W v, W = M^-H F. (v = 0 would force x = y = 0.) Hence i w is an
    eigenvalue iff det(I + 2 alpha G E) = 0, G = W^H W >= 0, i.e. iff -1/(2 alpha) is an
    eigenvalue of the Hermitian G^(1/2) E G^(1/2). Its smallest eigenvalue mu(w) is
    continuous in w and tends to 0 as w -> inf (W -> 0), so the set of alpha with an
    imaginary eigenvalue is exactly [alpha*, inf), alpha* = -1 / (2 min_w mu(w)): the
    admissible set of Assump:Rc is an interval. The minimum is sought on a grid holding
    the eigenfrequencies of A_K (the peaks sit at its lightly damped modes), then refined
    by a bounded scalar search around the best candidates.

    Returns (alpha*, frequency of the minimum, helper mu(w)).
    """
    m = K.shape[0]
    F = np.hstack([K.T, C.T])
    E = np.block([[np.zeros((m, m)), np.eye(m)], [np.eye(m), np.zeros((m, m))]])
    mu = functools.partial(_popov_min, A_K, F, E)
    lam = np.linalg.eigvals(A_K)
    ws = np.unique(np.r_[0.0, np.abs(lam.imag), np.logspace(-2, 8, 300)])
    vals = np.array([mu(w) for w in ws])
    best_w, best = ws[np.argmin(vals)], vals.min()
    for j in np.argsort(vals)[:6]:
        k = np.argmin(np.abs(np.abs(lam.imag) - ws[j]))
        d = max(abs(lam[k].real), 1e-6 * ws[j], 1e-6)
        res = minimize_scalar(mu, bounds=(max(ws[j] - 5 * d, 0.0), ws[j] + 5 * d),
                              method="bounded", options={"xatol": 1e-12 * max(ws[j], 1.0)})
        if res.fun < best:
            best_w, best = res.x, res.fun
    assert best < 0
    return -1.0 / (2.0 * best), best_w, mu


@pytest.mark.parametrize("config", PAPER)
def test_paper_alpha_is_admissible_at_80(config):
    """Assump:Rc holds for the paper's alpha (10 and 4) at n_c = 80 (NUMERICS.md)."""
    p = paper_problem(config)
    a_star, _, _ = rc_bound_frequency(p.A_K, p.K, p.C)
    assert p.alpha < a_star
    assert check_rc(p.A_K, p.C_K, p.alpha).admissible


@pytest.fixture(scope="module")
def beam160():
    p = paper_problem("beam.yaml", 160)
    a_star, w_star, mu = rc_bound_frequency(p.A_K, p.K, p.C)
    lo, hi = admissible_alpha_bound(p.A_K, p.C_K)
    return SimpleNamespace(p=p, a_star=a_star, w_star=w_star, mu=mu, lo=lo, hi=hi)


def test_check_rc_matches_frequency_bound_at_160(beam160):
    """The eigenvalue test of Assump:Rc switches at the frequency-domain alpha* (0.1 %)."""
    b = beam160
    p = b.p
    assert b.a_star < 10.0  # the paper's alpha = 10 is inadmissible at n_c = 160
    assert not check_rc(p.A_K, p.C_K, 10.0).admissible
    assert check_rc(p.A_K, p.C_K, b.a_star * (1 - 1e-3)).admissible
    assert not check_rc(p.A_K, p.C_K, b.a_star * (1 + 1e-3)).admissible


# 6-7 s: behind -m slow; test_admissible's fresh-decomposition brackets (random problems
# and the paper's beam at n_c = 80) make the same independent checks in make test
@pytest.mark.slow
def test_admissible_bound_bracket_at_160(beam160):
    """Independent confirmation of the reported bound (lo admissible, hi not).

    - lo: H_M (built here) has exactly n eigenvalues in the open right half-plane, none
      within 1e-9 ||H_M||_F of iR, and Q_c > 0; at lo / 2 (the R_c: auto choice) all
      three methods return the same Q_c > 0.
    - 1.1 hi: an imaginary eigenvalue is exhibited. mu(w_star) < -1/(2 alpha) and
      mu -> 0 at high frequency, so mu(w0) = -1/(2 alpha) at some w0 > w_star (found by
      brentq); then H_M - i w0 I is singular: sigma_min / ||H_M|| at round-off level.
    - The admissible set cannot extend past Assump:Rc: hi <= alpha*.
    """
    b = beam160
    p = b.p
    n = p.n
    assert b.lo < b.hi <= b.a_star * (1 + 1e-3)

    H = np.block([[p.A_K, 2 * b.lo * np.eye(n)], [-p.C_K, -p.A_K.T]])
    ev = np.linalg.eigvals(H)
    assert np.sum(ev.real > 0) == n
    assert np.abs(ev.real).min() > 1e-9 * np.linalg.norm(H)
    assert np.linalg.eigvalsh(solve_spr_are(p.A_K, b.lo * np.eye(n), p.C_K).Qc)[0] > 0
    # at the alpha R_c: auto picks (safety 0.5; at lo itself Q_c is nearly singular and
    # Lanzon's recursion for P = Q_c^-1 crawls) the three methods agree
    Rc = 0.5 * b.lo * np.eye(n)
    Qs = [solve_spr_are(p.A_K, Rc, p.C_K, m, refine=False).Qc for m in METHODS]
    assert rel(Qs[1], Qs[0]) < 1e-8 and rel(Qs[2], Qs[0]) < 1e-8
    assert np.linalg.eigvalsh(Qs[0])[0] > 0

    a = 1.1 * b.hi
    target = -1.0 / (2 * a)
    assert b.mu(b.w_star) < target
    w_hi = b.w_star
    while b.mu(w_hi) <= target:
        w_hi *= 2.0
    w0 = brentq(lambda w: b.mu(w) - target, b.w_star, w_hi, xtol=1e-12 * b.w_star)
    H = np.block([[p.A_K, 2 * a * np.eye(n)], [-p.C_K, -p.A_K.T]])
    s = np.linalg.svd(H - 1j * w0 * np.eye(2 * n), compute_uv=False)
    assert s[-1] < 1e-12 * s[0]
    ev = np.linalg.eigvals(H)
    assert np.abs(ev - 1j * w0).min() < 1e-6 * w0
    assert not check_rc(p.A_K, p.C_K, a).admissible


def test_no_positive_definite_solution_between_the_bounds(beam160):
    """Between the reported bound and alpha*, Assump:Rc holds but no Q_c > 0 exists.

    For X = -Q the equation is the standard Riccati equation
    A_K^T X + X A_K - X (2 R_c) X - C_K = 0 with 2 R_c > 0, whose solutions all lie
    above its anti-stabilizing (minimal) solution. So the anti-stable Q_c is the
    *maximal* solution of (AREFinal): when it is indefinite, no solution is positive
    definite, and Prop:Main cannot be applied although Assump:A_BK and Assump:Rc hold.
    The pipeline must stop with an AssumptionError then (exit status 3), not use it.
    """
    b = beam160
    p = b.p
    # the paper's beam at n_c = 160 has the gap (the bisection stops below alpha*)
    assert b.hi < 0.99 * b.a_star, (b.hi, b.a_star)
    a = np.sqrt(b.hi * b.a_star)
    assert check_rc(p.A_K, p.C_K, a).admissible
    Qmax = anti_stable_solution(p.A_K, a * np.eye(p.n), p.C_K)
    assert residual(Qmax, p.A_K, a * np.eye(p.n), p.C_K) < 1e-9
    assert np.linalg.eigvalsh(Qmax)[0] < 0
    for m in METHODS:
        with pytest.raises(SolverError):
            solve_spr_are(p.A_K, a * np.eye(p.n), p.C_K, m)
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", ["plant.n_c=160", f"design.R_c={a}"])
    with pytest.raises(AssumptionError, match="admissible alpha <"):
        design(cfg)


def test_auto_alpha_at_160(beam160):
    """R_c: auto picks alpha below the bound it reports, and the design goes through."""
    b = beam160
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", ["plant.n_c=160", "design.R_c=auto"])
    d = design(cfg)
    dg = d.diagnostics
    assert dg["R_c_mode"] == "auto"
    assert d.alpha < dg["admissible_alpha_below"]
    assert d.alpha <= dg["admissible_alpha_certified"]
    assert dg["admissible_alpha_below"] == pytest.approx(b.hi, rel=1e-12)
    assert d.alpha < b.a_star
    assert np.linalg.eigvalsh(d.ph.Qc)[0] > 0
    assert np.allclose(d.ph.Rc, d.alpha * np.eye(160), rtol=0, atol=1e-6 * d.alpha)


# ------------------------------------------- one decomposition (issue 22, the Riccati path)
@pytest.mark.parametrize("config", PAPER)
def test_one_decomposition_is_scipys_schur_bit_for_bit(config):
    """The ordered Schur form that now serves Assump:Rc and the schur route is the one of
    scipy.linalg.schur(H, 'real', sort='rhp') exactly, and the Lyapunov solve of the
    Newton steps is scipy's solve_continuous_lyapunov exactly: the paper's Q_c cannot
    move by a bit."""
    p = paper_problem(config)
    Rc = p.alpha * np.eye(p.n)
    H = hamiltonian(p.A_K, Rc, p.C_K)
    T, U, sdim = sla.schur(H, output="real", sort="rhp")
    hs = riccati.hamiltonian_schur(p.A_K, Rc, p.C_K)
    assert np.array_equal(hs.T, T) and np.array_equal(hs.U, U) and hs.sdim == sdim
    # dgees' eigenvalues are those of T's diagonal blocks
    assert np.allclose(np.sort_complex(hs.eigenvalues), np.sort_complex(sla.eigvals(T)),
                       rtol=1e-12, atol=0)
    M = p.A_K + 2.0 * Rc @ hs.solution()
    Q = np.random.default_rng(0).standard_normal((p.n, p.n))
    X, ev = riccati.lyapunov(M.T, Q + Q.T)
    assert np.array_equal(X, sla.solve_continuous_lyapunov(M.T, Q + Q.T))
    assert np.allclose(np.sort_complex(ev), np.sort_complex(np.linalg.eigvals(M)),
                       rtol=1e-9)


@pytest.mark.parametrize("alpha", [1.0, 10.0, 40.0])
def test_axis_test_from_schur_agrees_with_eig(alpha):
    """The imaginary-axis rule from the Schur form (condition numbers of T) and from
    scipy.linalg.eig of H_M with both eigenvector sets: the same verdict and the same
    noise ratio (a similarity-invariant quantity computed two ways)."""
    from phsdesign import numerics
    from phsdesign.synthesis.pipeline import NOISE_FACTOR

    p = paper_problem("beam.yaml")
    Rc = alpha * np.eye(p.n)
    H = hamiltonian(p.A_K, Rc, p.C_K)
    ref = numerics.imaginary_axis_test(H, NOISE_FACTOR, vectors=True)
    hs = riccati.hamiltonian_schur(p.A_K, Rc, p.C_K)
    t = numerics.axis_test_from_schur(hs.T, hs.eigenvalues, hs.norm, NOISE_FACTOR,
                                      candidate_rtol=np.inf)
    assert (t.min_ratio > NOISE_FACTOR) == (ref.min_ratio > NOISE_FACTOR)
    # eigenvalues within round-off of the axis have no meaningful sign or ratio: compare
    # the others, matched by value (the admissible alphas have only those)
    off = ref.ratio > NOISE_FACTOR
    j = np.abs(t.eigenvalues[:, None] - ref.eigenvalues[None, :]).argmin(axis=1)
    mine = t.ratio > NOISE_FACTOR
    assert mine.sum() == off.sum()
    assert np.sum(mine & (t.eigenvalues.real > 0)) == np.sum(off & (ref.eigenvalues.real > 0))
    assert np.allclose(t.ratio[mine], ref.ratio[j[mine]], rtol=1e-5)
    if ref.min_ratio > NOISE_FACTOR:
        assert t.n_rhp == ref.n_rhp == p.n
        assert t.min_ratio == pytest.approx(ref.min_ratio, rel=1e-6)


def test_newton_check_measures_the_distance_to_the_solution():
    """The Newton check against a known error: from the exact anti-stable solution
    perturbed by a known symmetric E, the correction it reports is ||E|| / ||Q*|| to
    first order; and it tells the anti-stabilizing solution (margin > 0) from another
    solution of the same equation (the stabilizing one of -X, margin < 0)."""
    p = paper_problem("beam.yaml")
    Rc = p.alpha * np.eye(p.n)
    Q = anti_stable_solution(p.A_K, Rc, p.C_K)
    exact = riccati.newton_check(Q, p.A_K, Rc, p.C_K)
    assert exact["relative_difference"] < 1e-10 and exact["anti_stable_margin"] > 0
    E = np.random.default_rng(1).standard_normal((p.n, p.n))
    E = 1e-6 * np.linalg.norm(Q) * (E + E.T) / np.linalg.norm(E + E.T)
    got = riccati.newton_check(Q + E, p.A_K, Rc, p.C_K)["relative_difference"]
    assert got == pytest.approx(np.linalg.norm(E) / np.linalg.norm(Q), rel=1e-3)
    # the stabilizing invariant subspace gives another solution of (AREFinal)
    H = hamiltonian(p.A_K, Rc, p.C_K)
    _, U, sdim = sla.schur(H, output="real", sort="lhp")
    assert sdim == p.n
    X = U[p.n:, :p.n] @ np.linalg.inv(U[:p.n, :p.n])
    X = 0.5 * (X + X.T)
    assert residual(X, p.A_K, Rc, p.C_K) < 1e-10
    assert riccati.newton_check(X, p.A_K, Rc, p.C_K)["anti_stable_margin"] < 0


def test_newton_cross_check_above_the_cheap_size():
    """Above CROSS_CHECK_MAX_N the automatic check is the Newton one (no second Riccati
    solve); a second method stays available on request, and agrees."""
    from phsdesign.synthesis.pipeline import CROSS_CHECK_MAX_N

    n_c = CROSS_CHECK_MAX_N + 40
    over = [f"plant.n_c={n_c}", "design.R_c=0.1"]
    d = design(phsdesign.load_config(CONFIGS / "beam.yaml", over))
    cc = d.diagnostics["riccati"]["cross_check"]
    assert cc["method"] == "newton" and cc["relative_difference"] < 1e-8
    assert cc["anti_stable_margin"] > 0
    d2 = design(phsdesign.load_config(CONFIGS / "beam.yaml",
                                      [*over, "design.riccati.cross_check=scipy"]))
    assert d2.diagnostics["riccati"]["cross_check"]["method"] == "scipy"
    assert d2.diagnostics["riccati"]["cross_check"]["relative_difference"] < 1e-8
    assert np.array_equal(d.ph.Qc, d2.ph.Qc)
    small = design(phsdesign.load_config(CONFIGS / "beam.yaml"))
    assert small.diagnostics["riccati"]["cross_check"]["method"] == "scipy"


def test_the_config_offers_exactly_the_solvers_that_exist():
    """design.riccati.method's values (spec.config, below synthesis) and the solvers of
    synthesis.riccati are the same set: each accepted name solves, each solver is
    reachable."""
    from phsdesign.spec import config as config_mod
    from phsdesign.synthesis import riccati

    assert set(config_mod.RICCATI_METHODS) == set(riccati._SOLVERS)
