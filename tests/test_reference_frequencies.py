"""Self-test of tests/reference_frequencies.py (independent reference eigenfrequencies).

Checks the boundary-determinant root finder against closed forms (Euler-Bernoulli,
strings, pinned-pinned Timoshenko including the mode at the cut-off) and against a
second, independent method: Chebyshev collocation of the same PDEs in displacement
form, solved as a dense generalized eigenproblem. Nothing from phsdesign is used.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_frequencies as RF
import scipy.linalg as sla
from scipy.optimize import brentq

PAPER = dict(T=3.4531e5, rho=0.0643, EI=37.0116, I_rho=2.1485e-6, L=0.3)
# a thick beam (slenderness sqrt(EI/T)/L = 0.1) whose cut-off 70.7 rad/s lies at mode ~4
THICK = dict(T=100.0, rho=1.0, EI=1.0, I_rho=0.02, L=1.0)
TIP = {"mass": 0.05, "inertia": 2.0e-6}
HUB = {"inertia": 2.0e-4, "w": 0}


# ----------------------------------------------------------- second method: Chebyshev
def _cheb(N):
    """Trefethen's Chebyshev differentiation matrix on x_j = cos(pi j / N)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    dX = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dX + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return D


_SPEC = {"clamped": {"w": 0, "phi": 0}, "free": {}, "pinned": {"w": 0}, "sliding": {"phi": 0},
         "fixed": {"w": 0}}


def _solve(K, M):
    """Finite eigenvalues omega^2 of K x = omega^2 M x (rows and columns balanced)."""
    r = 1.0 / np.max(np.abs(K), axis=1)
    K, M = K * r[:, None], M * r[:, None]
    c = 1.0 / np.max(np.abs(K), axis=0)
    lam = sla.eig(K * c, M * c, right=False)
    return lam[np.isfinite(lam)]


def cheb_timoshenko(left, right, N, T, rho, EI, I_rho, L):
    """omega^2 of the Timoshenko beam by Chebyshev collocation (unknowns w, phi)."""
    D1 = -(2.0 / L) * _cheb(N)  # node 0 is z = 0, node N is z = L
    D2 = D1 @ D1
    n = N + 1
    Id, Z = np.eye(n), np.zeros((n, n))
    # -rho w_tt = -(T (w' - phi))' , -I phi_tt = -(EI phi')' - T (w' - phi)
    K = np.block([[-T * D2, T * D1], [-T * D1, -EI * D2 + T * Id]])
    M = np.block([[rho * Id, Z], [Z, I_rho * Id]])
    for end, node, sgn in ((left, 0, -1.0), (right, N, 1.0)):
        spec = _SPEC[end] if isinstance(end, str) else end
        rw, rp = node, n + node
        K[[rw, rp]] = 0.0
        M[[rw, rp]] = 0.0
        if "w" in spec:
            K[rw, node] = 1.0
        else:  # sgn Q = m omega^2 w
            K[rw, :n] = sgn * T * D1[node]
            K[rw, n + node] -= sgn * T
            M[rw, node] = spec.get("mass", 0.0)
        if "phi" in spec:
            K[rp, n + node] = 1.0
        else:  # sgn M = J omega^2 phi
            K[rp, n:] = sgn * EI * D1[node]
            M[rp, n + node] = spec.get("inertia", 0.0)
    return _solve(K, M)


def cheb_string(left, right, N, T, rho, L):
    D1 = -(2.0 / L) * _cheb(N)
    K = -T * (D1 @ D1)
    M = rho * np.eye(N + 1)
    for end, node, sgn in ((left, 0, -1.0), (right, N, 1.0)):
        spec = _SPEC[end] if isinstance(end, str) else end
        K[node] = 0.0
        M[node] = 0.0
        if "w" in spec:
            K[node, node] = 1.0
        else:
            K[node] = sgn * T * D1[node]
            M[node, node] = spec.get("mass", 0.0)
    return _solve(K, M)


def split(lam, omega_ref, k):
    """(number of zero eigenvalues, lowest k positive omegas) of Chebyshev omega^2."""
    tol = 1e-6 * omega_ref**2
    zero = int(np.sum(np.abs(lam) < tol))
    pos = np.sort(lam[np.abs(lam) >= tol].real)
    return zero, np.sqrt(pos[:k])


# ------------------------------------------------------------------ closed forms
def eb_beta(char, n):
    """First n roots beta L of an Euler-Bernoulli characteristic function, by brentq."""
    xs = np.linspace(0.5, 4 * n + 4, 20000)
    v = char(xs)
    idx = np.where(np.sign(v[:-1]) != np.sign(v[1:]))[0][:n]
    return np.array([brentq(char, xs[i], xs[i + 1], xtol=1e-15) for i in idx])


def pp_branches(n, T, rho, EI, I_rho, L):
    """Pinned-pinned Timoshenko mode n: w = sin(n pi z/L), phi = cos(n pi z/L); 2x2."""
    s = n * math.pi / L
    K = np.array([[T * s * s, -T * s], [-T * s, EI * s * s + T]])
    return np.sqrt(sla.eigvalsh(K, np.diag([rho, I_rho])))


def pp_exact(k, T, rho, EI, I_rho, L):
    """Pinned-pinned spectrum: n = 0 gives w = 0, phi = const exactly at the cut-off."""
    out = [math.sqrt(T / I_rho)]
    for n in range(1, k + 1):
        out.extend(pp_branches(n, T, rho, EI, I_rho, L))
    return np.sort(out)[:k]


# ------------------------------------------------------------------------- tests
def test_euler_bernoulli_anchors():
    eb = dict(T=math.inf, rho=1.0, EI=1.0, I_rho=0.0, L=1.0)  # omega = (beta L)^2
    cases = [
        ("clamped", "free", lambda b: np.cos(b) * np.cosh(b) + 1, [1.8751, 4.6941, 7.8548]),
        ("free", "free", lambda b: np.cos(b) * np.cosh(b) - 1, [4.7300, 7.8532]),
        ("pinned", "free", lambda b: np.tan(b) - np.tanh(b), [3.9266, 7.0686]),
        ("clamped", "clamped", lambda b: np.cos(b) * np.cosh(b) - 1, [4.7300, 7.8532]),
    ]
    for left, right, char, anchor in cases:
        beta = np.sqrt(RF.timoshenko_frequencies(left, right, 5, **eb))
        np.testing.assert_allclose(beta[: len(anchor)], anchor, atol=6e-5)
        if left == "pinned":  # tan - tanh: drop the poles of tan, keep true roots
            exact = [b for b in eb_beta(char, 14) if abs(np.cos(b)) > 1e-3][:5]
        else:
            exact = eb_beta(char, 5)
        np.testing.assert_allclose(beta, exact, rtol=1e-11)
    assert RF.rigid_modes("pinned", "free") == 1
    assert RF.rigid_modes("free", "free") == 2
    # the Timoshenko beam tends to it: very stiff in shear, negligible rotary inertia
    near = RF.timoshenko_frequencies("clamped", "free", 3, T=1e10, rho=1.0, EI=1.0,
                                     I_rho=1e-12, L=1.0)
    np.testing.assert_allclose(np.sqrt(near), [1.87510407, 4.69409113, 7.85475744], rtol=1e-7)


def test_strings_closed_forms():
    T, rho, L = 2.0, 0.5, 1.5
    c = math.sqrt(T / rho)
    n = np.arange(1, 7)
    f = RF.string_frequencies
    np.testing.assert_allclose(f("fixed", "free", 6, T, rho, L), (n - 0.5) * np.pi * c / L,
                               rtol=1e-13)
    np.testing.assert_allclose(f("free", "fixed", 6, T, rho, L), (n - 0.5) * np.pi * c / L,
                               rtol=1e-13)
    np.testing.assert_allclose(f("free", "free", 6, T, rho, L), n * np.pi * c / L, rtol=1e-13)
    np.testing.assert_allclose(f("fixed", "fixed", 6, T, rho, L), n * np.pi * c / L,
                               rtol=1e-13)
    assert RF.string_rigid_modes("free", "free") == 1
    assert RF.string_rigid_modes("fixed", "free") == 0
    assert RF.string_rigid_modes({"mass": 1.0}, "free") == 1
    # fixed + tip mass m: beta tan(beta) = rho L / m with beta = omega L / c
    m = 0.3
    beta = [brentq(lambda b: b * np.tan(b) - rho * L / m, j * np.pi + 1e-12,
                   j * np.pi + np.pi / 2 - 1e-12, xtol=1e-15) for j in range(6)]
    got = f("fixed", {"mass": m}, 6, T, rho, L)
    np.testing.assert_allclose(got, np.array(beta) * c / L, rtol=1e-12)
    np.testing.assert_allclose(f({"mass": m}, "fixed", 6, T, rho, L), got, rtol=1e-12)
    # masses at both ends (unequal): against Chebyshev collocation
    left, right = {"mass": 0.2}, {"mass": 0.7}
    got = f(left, right, 6, T, rho, L)
    zero, cheb = split(cheb_string(left, right, 40, T, rho, L), got[0], 6)
    assert zero == RF.string_rigid_modes(left, right) == 1
    np.testing.assert_allclose(got, cheb, rtol=1e-9)


def test_rigid_mode_counts():
    table = [
        ("free", "free", 2), ("pinned", "free", 1), ("free", "pinned", 1),
        ("sliding", "free", 1), ("sliding", "sliding", 1), ("pinned", "pinned", 0),
        ("pinned", "sliding", 0), ("clamped", "free", 0), ("clamped", TIP, 0),
        (HUB, "free", 1), (HUB, TIP, 1), (TIP, TIP, 2), ("free", TIP, 2),
        (HUB, "pinned", 0), ({"mass": 1.0, "phi": 0}, "free", 1),
    ]
    for left, right, count in table:
        assert RF.rigid_modes(left, right) == count, (left, right)


CASES = [
    ("clamped", "free"), ("free", "free"), ("pinned", "free"), ("sliding", "free"),
    ("clamped", TIP), (HUB, "free"), ("pinned", "pinned"), ("sliding", "sliding"),
    ("free", {"mass": 0.02, "inertia": 1e-5}), ("clamped", "clamped"),
]


@pytest.mark.parametrize(("left", "right"), CASES)
def test_paper_beam_against_chebyshev(left, right):
    got = RF.timoshenko_frequencies(left, right, 6, **PAPER)
    assert np.all(np.diff(got) > 0) and got[0] > 0
    zero, cheb = split(cheb_timoshenko(left, right, 48, **PAPER), got[0], 6)
    assert zero == RF.rigid_modes(left, right)
    np.testing.assert_allclose(got, cheb, rtol=1e-8)


@pytest.mark.parametrize(("left", "right"), [
    ("clamped", "free"), ("free", "free"), ("pinned", "free"), ("sliding", "free"),
    ("clamped", {"mass": 0.5, "inertia": 0.02}), ({"inertia": 0.3, "w": 0}, "free"),
    ("clamped", "pinned"),
])
def test_thick_beam_above_cutoff_against_chebyshev(left, right):
    got = RF.timoshenko_frequencies(left, right, 16, **THICK)
    assert np.sum(got > RF.cutoff_frequency(THICK["T"], THICK["I_rho"])) >= 10
    zero, cheb = split(cheb_timoshenko(left, right, 64, **THICK), got[0], 16)
    assert zero == RF.rigid_modes(left, right)
    np.testing.assert_allclose(got, cheb, rtol=1e-8)


def test_pinned_pinned_closed_form_and_cutoff_mode():
    for params in (THICK, dict(THICK, I_rho=0.01), PAPER):
        k = 20 if params is not PAPER else 8
        got = RF.timoshenko_frequencies("pinned", "pinned", k, **params)
        np.testing.assert_allclose(got, pp_exact(k, **params), rtol=1e-12)
    oc = RF.cutoff_frequency(THICK["T"], THICK["I_rho"])
    got = RF.timoshenko_frequencies("pinned", "pinned", 20, **THICK)
    assert np.min(np.abs(got / oc - 1)) < 1e-13  # the w = 0, phi = const mode
    # sliding-sliding: same n >= 1 pairs, the n = 0 mode is the rigid translation instead
    np.testing.assert_allclose(RF.timoshenko_frequencies("sliding", "sliding", 8, **THICK),
                               [w for w in pp_exact(9, **THICK) if abs(w - oc) > 1e-9][:8],
                               rtol=1e-12)


@pytest.mark.parametrize("split_rel", [1e-3, 1e-6, 0.0])
def test_near_double_root_is_counted_twice(split_rel):
    """Pinned-pinned separates into modes n, so branch 2 of n = 1 can cross branch 1 of
    n = 6: tune I_rho to put them split_rel apart (0: coincident, an even-order zero)."""
    base = dict(T=100.0, rho=1.0, EI=1.0, L=1.0)

    def gap(ir):
        return (pp_branches(1, I_rho=ir, **base)[1]
                - pp_branches(6, I_rho=ir, **base)[0] * (1 + split_rel))

    params = dict(base, I_rho=brentq(gap, 0.002, 0.005, xtol=1e-18))
    got = RF.timoshenko_frequencies("pinned", "pinned", 14, **params)
    np.testing.assert_allclose(got, pp_exact(14, **params), rtol=max(split_rel, 1e-10))


def test_exponential_basis_keeps_the_sign():
    """Below cut-off with kappa L > 2 the cosh/sinh pair is swapped for decaying
    exponentials; the determinant must have the same sign either way."""
    omega = np.linspace(2e3, 2e5, 400)  # kappa L from ~3 to ~30 for the paper beam
    for left, right in CASES:
        d_exp = RF.timoshenko_determinant(omega, left, right, **PAPER)
        old = RF._EXP_SWITCH
        try:
            RF._EXP_SWITCH = math.inf
            d_cosh = RF.timoshenko_determinant(omega, left, right, **PAPER)
        finally:
            RF._EXP_SWITCH = old
        ok = np.abs(d_cosh) > 1e-9  # away from the roots
        assert np.all(np.sign(d_exp[ok]) == np.sign(d_cosh[ok])), (left, right)


def test_grid_density_does_not_change_the_roots():
    for left, right in [("clamped", TIP), ("free", "free"), (HUB, "free")]:
        a = RF.timoshenko_frequencies(left, right, 30, **PAPER)
        b = RF.timoshenko_frequencies(left, right, 30, **PAPER, points_per_pi=256)
        np.testing.assert_allclose(a, b, rtol=1e-12)


def test_issue_tip_body_value():
    """Issue: clamped at z = 0, body (m 0.05, J 2e-6) at z = L: 'about 273.9 rad/s'."""
    w1 = RF.timoshenko_frequencies("clamped", TIP, 1, **PAPER)[0]
    assert abs(w1 - 273.9006) < 1e-3
    # sanity: massless-beam estimate with a quarter of the beam mass lumped at the tip
    k_tip = 3 * PAPER["EI"] / PAPER["L"] ** 3
    assert abs(w1 / math.sqrt(k_tip / (0.05 + 0.2357 * PAPER["rho"] * PAPER["L"])) - 1) < 0.01


def test_bad_input():
    with pytest.raises(ValueError):
        RF.timoshenko_frequencies("hinged", "free", 3, **PAPER)
    with pytest.raises(ValueError):
        RF.timoshenko_frequencies({"mass": 1.0, "spring": 2.0}, "free", 3, **PAPER)
    with pytest.raises(ValueError):
        RF.string_frequencies("clamped", "free", 3, 1.0, 1.0, 1.0)
    assert RF.timoshenko_frequencies("free", "free", 0, **PAPER).size == 0
