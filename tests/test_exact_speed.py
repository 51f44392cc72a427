"""phsdesign exact on varying coefficients, issue 22 item 3: the faster Magnus steps and
the cheaper phases of the spectra, each against what it replaces or an independent
reference.

References (none from the code under test):
- scipy.linalg.expm, matrix by matrix (the Taylor exponential);
- the Magnus exponent written out from M at the Gauss points (the step polynomial);
- a spectral Galerkin model of the tapered beam whose low eigenvalues converge
  exponentially (two sizes agreeing far below the exact roots' error estimates), and
  the Timoshenko cantilever's classical frequency equation for the uniform beam;
- identities: G + G^H = 0 on the axis of a lossless plant, for any Magnus product.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from conftest import ROOT

from phsdesign.analysis import pde_spectrum as PS
from phsdesign.plant import magnus as M4
from phsdesign.plant.exact import exact_plant
from phsdesign.spec import config as C

#: The tapered beam of benchmarks/bench_exact.py (rho, EI, I_rho thinning to the tip).
TAPERED = ['plant.parameters.rho="0.0643 * (1 - z)"',
           'plant.parameters.EI="37.0116 * (1 - z)**3"',
           'plant.parameters.I_rho="2.1485e-6 * (1 - z)**3"']


def _tapered(extra=()):
    return C.load_config(ROOT / "configs" / "beam.yaml", TAPERED + list(extra))


@pytest.fixture(scope="module")
def tapered():
    return exact_plant(_tapered())


# ------------------------------------------------------------------ the kernels
@pytest.mark.parametrize("scale", [1e-9, 1e-3, 0.3, 1.0, 2.0, 6.0, 40.0])
def test_taylor18_exponential_against_scipy(scale):
    """The degree-18 Taylor exponential with scaling and squaring, matrix by matrix,
    from tiny norms to far above its bound (several squarings), and the chunked
    stack (EXPM_CHUNK_ENTRIES) the same as one call."""
    rng = np.random.default_rng(11)
    A = scale * (rng.standard_normal((300, 4, 4)) + 1j * rng.standard_normal((300, 4, 4)))
    ref = np.array([sla.expm(a) for a in A])
    got = M4.expm_taylor18(A)
    nrm = np.abs(A).sum(axis=-2).max(axis=-1)
    err = np.abs(got - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))
    # the squarings' rounding grows with the norm (scipy's Pade as well); the Magnus
    # steps' norms are 1 to 2
    assert np.all(err < 1e-14 * (1.0 + nrm) ** 2)
    small = nrm <= 2.2
    assert np.all(err[small] < 2e-14)
    chunked = M4.exponentials(np.broadcast_to(A, (5, *A.shape)).copy())
    assert np.abs(chunked - got[None]).max() <= 1e-15 * np.abs(got).max()
    # real input stays exact as well (a real exponent: a damped plant at real s)
    R = A.real
    ref = np.array([sla.expm(a) for a in R])
    err = np.abs(M4.expm_taylor18(R) - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))
    assert np.all(err < 1e-14 * (1.0 + np.abs(R).sum(axis=-2).max(axis=-1)) ** 2)


def test_taylor18_scales_each_matrix_of_a_stack_on_its_own():
    """A stack mixing small and large norms (one batch of frequencies and segments)
    gives each matrix the accuracy it has alone, against scipy.linalg.expm: one
    scaling for the whole stack would square the small ones' exp(A 2^-q) ~ I q times
    and double their rounding each time (1e-10 beside a norm of 1e6)."""
    rng = np.random.default_rng(5)
    A = rng.standard_normal((6, 4, 4)) + 1j * rng.standard_normal((6, 4, 4))
    A /= np.abs(A).sum(axis=-2).max(axis=-1)[:, None, None]
    A *= np.array([1e-2, 0.5, 1.0, 1e3, 1e5, 1e6])[:, None, None]
    with np.errstate(over="ignore", invalid="ignore"):
        got = M4.expm_taylor18(A)
    for a, g in zip(A[:3], got[:3], strict=True):
        ref = sla.expm(a)
        assert np.abs(g - ref).max() <= 2e-15 * np.abs(ref).max()
    ref = sla.expm(A[3])
    assert np.abs(got[3] - ref).max() <= 1e-11 * np.abs(ref).max()


@pytest.mark.parametrize("case", ["tapered", "string", "full_L"])
def test_step_polynomial_is_the_magnus_exponent(case):
    """Omega(s) = s^2 W2 + s W1 + W0 equals the fourth-order Magnus exponent
    h/2 (A1 + A2) + sqrt(3)/12 h^2 [A2, A1] written out from M at the Gauss points,
    at complex s on and off the axis, with the balancing applied (viscous damping:
    the general string; a coupled L)."""
    if case == "tapered":
        P = exact_plant(_tapered())
    elif case == "string":
        P = exact_plant(C.load_config(ROOT / "configs" / "general_string.yaml"))
    else:
        P = exact_plant(C.load_config(ROOT / "configs" / "general_string.yaml",
                                      ['plant.L=[["1 + 0.5*z", "0.2*z"], ["0.2*z", 1.0]]',
                                       "plant.discretization=spectral"]))
    assert not P.constant
    s = np.array([3j, 40.0 + 400j, -2.0 + 5e3j, 7.0 - 1j]) * (1e3 if case == "tapered" else 1)
    K = 37
    d = P._balance(s)
    bal = d[None, :] / d[:, None]
    W = M4.step_polynomial(P, P.a, P.b, K, bal)
    assert W is not None
    Om = M4.exponents(s, W, 0, K)
    h = P.length / K
    zg = M4.gauss_points(P.a, P.b, K)
    A = P.M(s, zg) * bal
    A1, A2 = A[:, 0::2], A[:, 1::2]
    ref = 0.5 * h * (A1 + A2) + np.sqrt(3.0) / 12.0 * h * h * (A2 @ A1 - A1 @ A2)
    err = np.abs(Om - ref).max(axis=(-2, -1)) / np.abs(ref).max(axis=(-2, -1))
    assert err.max() < 1e-12
    # a slice of the segments is the same slice of the exponents
    np.testing.assert_allclose(M4.exponents(s, W, 5, 9), Om[:, 5:9], rtol=0, atol=1e-15
                               * np.abs(Om).max())


def test_kelvin_voigt_keeps_the_direct_exponent():
    """Kelvin-Voigt damping makes M rational in s: no step polynomial, and the
    propagation (the direct exponent) is the same function of s as before: its
    characteristic function at K segments matches the one written out here."""
    cfg = _tapered(["plant.damping.kelvin_voigt.shear=1e-7"])
    P = exact_plant(cfg)
    assert np.any(P.taus > 0)
    d = np.ones(P.n)
    assert M4.step_polynomial(P, P.a, P.b, 8, d[None, :] / d[:, None]) is None
    s = np.array([2e4j - 50.0, 5e4j])
    K = 24
    h = P.length / K
    zg = M4.gauss_points(P.a, P.b, K)
    Phi = np.broadcast_to(np.eye(P.n, dtype=complex), (s.size, P.n, P.n)).copy()
    A = P.M(s, zg)
    for j in range(K):
        A1, A2 = A[:, 2 * j], A[:, 2 * j + 1]
        Om = 0.5 * h * (A1 + A2) + np.sqrt(3.0) / 12.0 * h * h * (A2 @ A1 - A1 @ A2)
        Phi = np.array([sla.expm(o) for o in Om]) @ Phi
    X = Phi @ P.S
    ref = np.linalg.det(P.rows_at(s) @ X)
    got = np.exp(P.log_char(s, K))
    np.testing.assert_allclose(got, ref, rtol=1e-9)


# ------------------------------------------------------------------ the phases
def test_one_to_one_pairs_and_rejects():
    """Richardson partners pair one to one; a missing partner, a partner shared by two
    roots or one as far as the spacing do not."""
    r1 = np.array([1.0j, 2.0j, 3.5j, 3.6j]) - 0.01
    ok = r1 + 1e-4 * np.array([1, -1, 1j, -1j])
    assert PS.one_to_one(r1, ok)
    assert not PS.one_to_one(r1, ok[:3])
    assert not PS.one_to_one(r1, np.array([ok[0], ok[1], ok[2], ok[2] + 1e-6]))
    assert not PS.one_to_one(r1, np.array([ok[0], ok[1], ok[2], 3.58j - 0.01]))
    assert PS.one_to_one(np.zeros(0), np.zeros(0))


def test_axis_strip_follows_the_local_spacing():
    """A rectangle's half-width is a quarter of the smallest spacing among its roots
    and their neighbours (the first one's with 0 too), never wider."""
    im = np.array([1.0, 10.0, 20.0, 30.0, 31.0, 45.0, 60.0])
    strip = PS.axis_strip(im)
    assert strip(-0.5, 15.0) == (-0.25, 0.25)        # 0 .. 1: the first root's distance
    assert strip(15.0, 25.0) == (-2.5, 2.5)          # 10, 20, 30: spacing 10
    assert strip(25.0, 40.0) == (-0.25, 0.25)        # 30, 31 inside
    assert strip(50.0, 70.0) == (-3.75, 3.75)        # 45, 60: spacing 15


def test_axis_roots_near_are_the_roots_of_the_grid_search(tapered):
    """Lossless varying coefficients: the roots at K found next to those at K / 4
    (3 points per root) are the roots that the grid search over the whole band finds
    at K itself, to the Illinois tolerance; a root left out of the seeds is found
    between its neighbours' midpoints, and what a search misses the count (on the
    strips of axis_strip) finds missing."""
    P = tapered
    w_max = 1e6
    K = P.band_segments(w_max)
    assert PS.coarse_segments(P, K) < K / 3
    grid = PS.axis_roots(P, w_max, K)
    coarse = PS.axis_roots(P, w_max, PS.coarse_segments(P, K))
    near = PS.axis_roots_near(P, w_max, 1j * coarse, K)
    assert grid.size == near.size == coarse.size >= 8
    assert np.all(np.abs(near - grid) <= 1e-13 * grid)
    # the coarse roots are off by much less than the spacing (the brackets' premise)
    assert np.all(np.abs(coarse - grid) <= 1e-2 * np.diff(np.r_[0.0, grid]))
    # a root left out of the seeds still changes the sign between the midpoints of
    # its neighbours: found as well
    less = PS.axis_roots_near(P, w_max, 1j * np.delete(coarse, [3, 20]), K)
    assert np.all(np.abs(less - grid) <= 1e-13 * grid)
    # what a search misses, the count (on the axis strips) finds missing
    fewer = np.delete(grid, [3, 4, 30])
    logf = lambda s: P.log_char(s, K)  # noqa: E731
    _, counts, found = PS.certify(logf, 1j * fewer, w_max, rate=P.phase_rate,
                                  reseed=False, strip=PS.axis_strip(grid))
    assert all(c.certified for c in counts)
    assert sum(c.count for c in counts) == sum(found) + 3


def test_tapered_spectrum_against_a_spectral_model():
    """The tapered beam's certified exact spectrum (coarse search, refined at K where
    it is counted, partners at 2K, Richardson) against an independent method: the
    spectral Galerkin model at 120 and 160 states, whose low eigenfrequencies agree to
    1e-12, far below the exact roots' error estimates (measured: they agree with a
    Magnus product 8 and 16 times finer to 5e-14). Each exact root is within its own
    error estimate of them, and the estimates are small."""
    w_max = 1.5e5
    P = exact_plant(_tapered())
    zs = PS.plant_spectrum(P, w_max)
    assert zs.certified and "counted at K" in zs.method
    r, est = zs.roots, zs.error_estimate
    ev = {}
    for n in (120, 160):
        cfg = _tapered(["plant.discretization=spectral", f"plant.n_c={n}"])
        e = np.linalg.eigvals(C.build_plant(cfg).A)
        ev[n] = np.sort(e.imag[(e.imag > 0) & (e.imag <= 1.2 * w_max)])[:r.size]
    ref = ev[160]
    assert ref.size == r.size >= 8
    assert np.all(np.abs(ev[120] - ref) <= 1e-12 * ref)     # converged
    assert np.all(np.abs(r.real) == 0.0)
    assert np.all(np.abs(r.imag - ref) <= est + 1e-12 * ref)
    assert np.all(est <= 1e-6 * ref)
    # and the roots at K and 2K are not the same function's: the estimate measures
    assert np.all(est > 0)


def test_port_check_of_one_product_is_lossless(tapered):
    """G + G^H = 0 on the axis of the lossless tapered beam for one Magnus product at
    each point's base segments (what exact's port check now evaluates), as for the
    extrapolated G of transfer; and the product is transfer's first level."""
    P = tapered
    w = np.geomspace(50.0, 2e6, 40)
    G = P.transfer_product(1j * w)
    H = G + np.conj(np.swapaxes(G, 1, 2))
    assert np.all(np.linalg.norm(H, 2, axis=(1, 2)) <= 1e-12 * np.linalg.norm(G, 2,
                                                                               axis=(1, 2)))
    for idx, K in P._segment_groups(1j * w):
        np.testing.assert_allclose(G[idx], P._transfer_at(1j * w[idx], K), rtol=1e-13)
    R, _ = P.transfer(1j * w, rtol=1e-8)
    HR = R + np.conj(np.swapaxes(R, 1, 2))
    assert np.all(np.linalg.norm(HR, 2, axis=(1, 2)) <= 1e-12 * np.linalg.norm(R, 2,
                                                                                axis=(1, 2)))


def test_pairing_failure_recounts_at_2K(tapered):
    """The fallback of the count at K: a band whose top lies between a root's position
    at K and at 2K Magnus segments has one root more at 2K than at K (the pairing
    fails), so the count is made again at 2K. The result holds every root of the PDE
    below the top, against the spectral Galerkin model (converged: two sizes agree to
    1e-12), each within its error estimate."""
    P = tapered
    K = P.band_segments(1.5e5)
    rK, r2K = PS.axis_roots(P, 1.5e5, K), PS.axis_roots(P, 1.5e5, 2 * K)
    w = 0.5 * (rK[-1] + r2K[-1])
    assert P.band_segments(w) == K
    # the premise: one root in the band at 2K that is above it at K
    assert PS.axis_roots(P, w, K).size + 1 == PS.axis_roots(P, w, 2 * K).size
    zs = PS.plant_spectrum(P, w)
    assert zs.certified and f"counted at 2K = {2 * K}" in zs.method
    ev = {}
    for n in (120, 160):
        e = np.linalg.eigvals(C.build_plant(_tapered(["plant.discretization=spectral",
                                                      f"plant.n_c={n}"])).A)
        ev[n] = np.sort(e.imag[(e.imag > 0) & (e.imag <= w)])
    assert ev[120].size == ev[160].size == zs.roots.size
    assert np.all(np.abs(ev[120] - ev[160]) <= 1e-12 * ev[160])
    assert np.all(np.abs(zs.roots.imag - ev[160]) <= zs.error_estimate + 1e-12 * ev[160])


def test_damped_root_entering_the_band_at_2K_is_kept():
    """Damped varying coefficients (Kelvin-Voigt): a band whose top lies between a
    root's Im at 2K and at K Magnus segments (below at 2K, above at K). The PDE's root
    is in the band (its extrapolated Im is below the top by several error estimates),
    and the certified set holds it, against the spectral Galerkin model with the same
    damping (converged: two sizes agree to 1e-10). Before, the root at K was left out
    by the count at K, its partner at 2K never sought, and the set was certified one
    root short."""
    P = exact_plant(_tapered(["plant.damping.kelvin_voigt.shear=1e-7"]))
    assert not P.lossless
    K = P.band_segments(1.5e5)
    ev = {}
    for n in (120, 160):
        e = np.linalg.eigvals(C.build_plant(_tapered([
            "plant.damping.kelvin_voigt.shear=1e-7", "plant.discretization=spectral",
            f"plant.n_c={n}"])).A)
        e = e[(e.imag > 0) & (e.imag <= 1.5e5)]
        ev[n] = e[np.argsort(e.imag)]
    assert ev[120].size == ev[160].size
    assert np.all(np.abs(ev[120] - ev[160]) <= 1e-10 * np.abs(ev[160]))
    top = ev[160][-1]
    rK = PS._refine(lambda s: P.log_char(s, K), [top], 2e5)[0]
    r2K = PS._refine(lambda s: P.log_char(s, 2 * K), [top], 2e5)[0]
    w = 0.5 * (rK.imag + r2K.imag)
    # the premise: the PDE's root below the top, the one at K above it
    assert P.band_segments(w) == K and r2K.imag < w < rK.imag and top.imag < w
    ref = ev[160][ev[160].imag <= w]
    zs = PS.plant_spectrum(P, w)
    assert zs.certified
    assert zs.roots.size == ref.size
    assert np.all(np.abs(zs.roots - ref) <= zs.error_estimate + 1e-10 * np.abs(ref))
