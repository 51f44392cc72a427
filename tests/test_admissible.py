"""The search for the largest admissible R_c = alpha I (phsdesign.synthesis.admissible).

References from outside the search: the frequency function evaluated by dense solves,
fresh decompositions of H_M (check_rc, admissible), the bisection of earlier versions
on the same problems, finite differences, and the Schur route's Q_c.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import phsdesign
from phsdesign.synthesis import admissible as ad
from phsdesign.synthesis.pipeline import design, state_feedback
from phsdesign.synthesis.riccati import hamiltonian_schur

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def _problem(seed, n=12, m=2, damping=0.05):
    """A_K Hurwitz with lightly damped modes (peaks of gamma), C_K = -(K^T C + C^T K)."""
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(1.0, 20.0, n // 2))
    blocks = [np.array([[-damping * wi, wi], [-wi, -damping * wi]]) for wi in w]
    D = np.zeros((n, n))
    for i, b in enumerate(blocks):
        D[2 * i:2 * i + 2, 2 * i:2 * i + 2] = b
    T = np.eye(n) + 0.3 * rng.standard_normal((n, n))
    A_K = T @ D @ np.linalg.inv(T)
    K = rng.standard_normal((m, n))
    C = rng.standard_normal((m, n))
    return A_K, -(K.T @ C + C.T @ K)


def _gamma_dense(A_K, C_K, w):
    """lambda_max(G^H C_K G), G = (i w I - A_K)^-1, by a dense solve and eigvalsh."""
    G = np.linalg.inv(1j * w * np.eye(A_K.shape[0]) - A_K)
    return float(np.linalg.eigvalsh(G.conj().T @ C_K @ G)[-1])


@pytest.mark.parametrize("seed", range(4))
def test_popov_function_matches_dense_evaluation(seed):
    A_K, C_K = _problem(seed)
    pf = ad.PopovFunction(A_K, C_K)
    for w in (0.0, 0.7, 3.1, 11.0, 250.0):
        ref = _gamma_dense(A_K, C_K, w)
        assert pf(w) == pytest.approx(ref, rel=1e-9, abs=1e-12 * abs(ref) + 1e-300)


@pytest.mark.parametrize("seed", range(6))
def test_rc_edge_is_where_fresh_decompositions_switch(seed):
    """lo passes Assump:Rc on a fresh decomposition, hi fails; hi / lo ~ 1 + rel; and
    the imaginary eigenvalue at hi is exhibited: H_M(hi) - i w I is singular for a w at
    which gamma(w) = 1 / (2 hi) (found by the dense evaluation and brentq)."""
    from scipy.optimize import brentq

    A_K, C_K = _problem(seed)
    lo, hi, w, _, forms, _ = ad.rc_edge(A_K, C_K)
    assert 1.0 < hi / lo < 1.0 + 1.1 * 5e-3
    assert ad.check_rc(A_K, C_K, lo).admissible
    assert not ad.check_rc(A_K, C_K, hi).admissible
    assert forms <= 2
    level = 1.0 / (2.0 * hi)
    g = lambda x: _gamma_dense(A_K, C_K, x) - level  # noqa: E731
    assert g(w) > 0
    w1 = w + 0.01
    while g(w1) > 0:
        w1 = 2.0 * w1
    w0 = brentq(g, w, w1, xtol=1e-13 * max(w, 1.0))
    n = A_K.shape[0]
    H = np.block([[A_K, 2 * hi * np.eye(n)], [-C_K, -A_K.T]])
    s = np.linalg.svd(H - 1j * w0 * np.eye(2 * n), compute_uv=False)
    assert s[-1] < 1e-11 * s[0]


@pytest.mark.parametrize("seed", range(6))
def test_bounds_agree_with_bisection(seed):
    """The search and the bisection of earlier versions bracket the same edge: both
    lows admissible (full test), both highs not, and the brackets overlap."""
    A_K, C_K = _problem(seed)
    new = ad.admissible_alpha(A_K, C_K)
    old = ad._bisection_bounds(A_K, C_K, 1.0, 5e-3, 60)
    for b in (new, old):
        assert ad.admissible(A_K, C_K, b.lo)
        assert not ad.admissible(A_K, C_K, b.hi)
    assert max(new.lo, old.lo) <= min(new.hi, old.hi)
    assert new.hi / new.lo < 1.0 + 1.1 * 5e-3
    assert new.method != "bisection"


def test_missed_peak_is_recovered(monkeypatch):
    """A first estimate far below the peak (only w = 0 searched) is corrected by the
    level-set rounds: the edge found is the one of the full search."""
    A_K, C_K = _problem(1)
    full = ad.rc_edge(A_K, C_K)
    real = ad.PopovFunction.maximize
    calls = []

    def first_blind(self, ws):
        calls.append(len(ws))
        if len(calls) == 1:
            return real(self, [0.0])
        return real(self, ws)

    monkeypatch.setattr(ad.PopovFunction, "maximize", first_blind)
    blind = ad.rc_edge(A_K, C_K)
    assert len(calls) > 1 and blind[4] > 1  # it needed more than one round
    assert blind[0] == pytest.approx(full[0], rel=6e-3)
    assert ad.check_rc(A_K, C_K, blind[0]).admissible
    assert not ad.check_rc(A_K, C_K, blind[1]).admissible


@pytest.fixture(scope="module")
def beam80():
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", ["design.R_c=auto"])
    P = phsdesign.build_plant(cfg)
    K = state_feedback(cfg, P)
    return P.A - P.B @ K, -(K.T @ P.C + P.C.T @ K)


def test_continuation_point_matches_schur_route_and_finite_differences(beam80):
    """Q_c(alpha) by Newton from a predicted start equals the ordered Schur route's, and
    f' = v^T (Q + alpha Y) v equals a central difference of f = lambda_min(alpha Q_c)."""
    A_K, C_K = beam80
    n = A_K.shape[0]
    a0, a = 8.0, 9.0
    p0, _ = ad._point(A_K, C_K, a0, None)
    p, forms = ad._point(A_K, C_K, a, p0.Q + (a - a0) * p0.Y)
    assert forms == 0  # Newton converged from the prediction
    Qs = hamiltonian_schur(A_K, a * np.eye(n), C_K).solution()
    assert np.linalg.norm(p.Q - Qs) < 1e-8 * np.linalg.norm(Qs)

    def f(x):
        Q = hamiltonian_schur(A_K, x * np.eye(n), C_K).solution()
        return np.linalg.eigvalsh(x * Q)[0]

    h = 1e-4 * a
    assert p.df == pytest.approx((f(a + h) - f(a - h)) / (2 * h), rel=1e-4)


def test_beam_edge_below_assumption_rc(beam80):
    """On the paper's beam (n_c = 80, the LQR of beam.yaml) Q_c > 0 ends below the edge
    of Assump:Rc; the search brackets it (fresh full tests at both ends) with at most two
    Schur forms of H_M."""
    A_K, C_K = beam80
    b = ad.admissible_alpha(A_K, C_K)
    assert b.hi < b.rc_lo  # the binding edge is definiteness, not Assump:Rc
    assert ad.admissible(A_K, C_K, b.lo)
    assert not ad.admissible(A_K, C_K, b.hi)
    assert b.hi / b.lo < 1.0 + 1.1 * 5e-3
    assert b.decompositions <= 2


def test_design_auto_records_the_search():
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", ["design.R_c=auto"])
    d = design(cfg)
    s = d.diagnostics
    search = s["R_c_auto_search"]
    assert search["method"].startswith("level set")
    assert s["admissible_alpha_certified"] <= search["rc_edge"][0]
    assert d.alpha == pytest.approx(s["R_c_auto_safety"] * s["admissible_alpha_certified"])


def test_definiteness_function_is_concave_not_monotone():
    """The module docstring's claims on f(alpha) = lambda_min(alpha Q_c(alpha)), checked
    with the ordered Schur route's Q_c on fresh decompositions and scipy's Lyapunov
    solver: alpha Q_c -> Pi_0^-1 as alpha -> 0; f is not monotone (it rises by more than
    10 % before it falls to its root), but concave on a uniform grid, and
    lambda_min(Q_c) is nonincreasing; the search brackets the root (fresh full tests)."""
    import scipy.linalg as sla

    A_K, C_K = _problem(7)
    n = A_K.shape[0]

    def f_and_q(a):
        Q = hamiltonian_schur(A_K, a * np.eye(n), C_K).solution()
        return np.linalg.eigvalsh(a * Q)[0], np.linalg.eigvalsh(Q)[0], a * Q

    Pi0 = sla.solve_continuous_lyapunov(A_K, -2.0 * np.eye(n))
    ref = np.linalg.inv(Pi0)
    assert np.linalg.norm(f_and_q(1e-7)[2] - ref) < 1e-4 * np.linalg.norm(ref)
    b = ad.admissible_alpha(A_K, C_K)
    assert b.hi < b.rc_lo and b.method == "level set + Newton continuation"
    assert ad.admissible(A_K, C_K, b.lo) and not ad.admissible(A_K, C_K, b.hi)
    grid = np.linspace(0.0, b.lo, 41)[1:]
    vals = np.array([f_and_q(a)[:2] for a in grid])
    f, qmin = vals[:, 0], vals[:, 1]
    assert f.max() > 1.1 * f[0] and f[-1] < f[0]  # up, then down: not monotone
    assert np.all(np.diff(f, 2) < 1e-9 * f.max())  # concave
    assert np.all(np.diff(qmin) < 0)


def test_golden_max_finds_a_resonance_peak():
    """The refinement's golden-section search on a Lorentzian peak sampled off-centre."""
    w0, d = 1234.5, 0.7
    f = lambda w: 1.0 / ((w - w0) ** 2 + d * d)  # noqa: E731
    from phsdesign.numerics import golden_section

    w, g = golden_section(lambda x: -f(x), w0 - 3.3 * d, w0 + 5 * d, xtol=1e-6 * d)
    assert abs(w - w0) < 1e-5 * d
    assert -g == pytest.approx(1.0 / (d * d), rel=1e-10)


def test_no_admissible_alpha_is_a_clear_assumption_error(monkeypatch):
    """Should the search find no admissible alpha (lo = 0), the design stops with exit
    status 3's error instead of designing with R_c = 0."""
    from phsdesign.errors import AssumptionError
    from phsdesign.synthesis import pipeline

    def nothing(A_K, C_K, *a, **k):
        return ad.AlphaBounds(0.0, 1e-9, float("nan"), float("nan"), float("nan"),
                              "bisection", 61, 0)

    monkeypatch.setattr(pipeline, "admissible_alpha", nothing)
    cfg = phsdesign.load_config(CONFIGS / "wave.yaml", ["design.R_c=auto"])
    with pytest.raises(AssumptionError, match="no admissible alpha"):
        pipeline.design(cfg)


def test_auto_design_needs_no_scipy_optimize():
    """The search imports nothing beyond scipy.linalg (scipy.optimize costs 0.1-0.2 s of
    start-up): checked in a fresh interpreter."""
    import subprocess
    import sys

    code = ("import sys, phsdesign\n"
            "from phsdesign.synthesis.pipeline import design\n"
            f"design(phsdesign.load_config({str(CONFIGS / 'wave.yaml')!r}, "
            "['design.R_c=auto']))\n"
            "print('scipy.optimize' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-1] == "False"
