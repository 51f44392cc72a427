"""phsdesign exact: the PDE itself, against closed forms and independent derivations.

References (none from the code under test):
- the string's transfer function in closed form (tanh), constant and exponential
  ("horn") coefficients; damped strings' eigenvalues from their characteristic
  polynomials;
- the clamped-free Timoshenko cantilever's classical frequency equation, derived below
  from the cosh/sinh/cos/sin solutions of the second-order equations (no first-order
  system, no matrix exponential);
- identities: losslessness Re(u^H G(jw) u) = 0, the output offset h / (2 l) of the
  staggered grid's torque port;
- the asymptotic count of modes (Weyl's law) at high frequency;
- convergence of refined discretizations at the scheme's order 2.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.optimize
from conftest import ROOT
from typer.testing import CliRunner

import phsdesign
from phsdesign.analysis import exact as X
from phsdesign.analysis import pde_spectrum as PS
from phsdesign.analysis import zeros as Z
from phsdesign.cli import app
from phsdesign.numerics import FrequencyResponse
from phsdesign.plant import models
from phsdesign.plant.exact import ExactPlant, exact_plant
from phsdesign.spec import config as C

BEAM = {"T": 3.4531e5, "rho": 0.0643, "EI": 37.0116, "I_rho": 2.1485e-6}
LENGTH = 0.3
runner = CliRunner()


@pytest.fixture(scope="module")
def beam_result(beam1):
    return X.exact(beam1, band=3e5)


# ------------------------------------------------------------------ closed forms
def string_G(s, T, rho, length):
    """Fixed-free string, force in, tip velocity out.

    With w(0) = 0 and rho s^2 w = T w'', w = A sinh(k z), k = s / c, c = sqrt(T / rho).
    u = T w'(l) = T A k cosh(k l) and y = s w(l) = s A sinh(k l), so
    G(s) = s tanh(k l) / (T k) = tanh(s l / c) / sqrt(T rho).
    """
    c = np.sqrt(T / rho)
    return np.tanh(s * length / c) / np.sqrt(T * rho)


def horn_G(s, T0, rho0, alpha, length):
    """String with T = T0 e^{2 alpha z}, rho = rho0 e^{2 alpha z} (constant speed c).

    rho s^2 w = (T w')' becomes w'' + 2 alpha w' - (s / c)^2 w = 0, so
    w = e^{r1 z} - e^{r2 z}, r = -alpha +- sqrt(alpha^2 + s^2 / c^2), and
    G = s w(l) / (T(l) w'(l)).
    """
    c = np.sqrt(T0 / rho0)
    q = np.sqrt(alpha**2 + (s / c) ** 2 + 0j)
    r1, r2 = -alpha + q, -alpha - q
    w = np.exp(r1 * length) - np.exp(r2 * length)
    dw = r1 * np.exp(r1 * length) - r2 * np.exp(r2 * length)
    return s * w / (T0 * np.exp(2 * alpha * length) * dw)


def timoshenko_frequency_equation(w, T, rho, EI, I_rho, length):
    """The clamped-free Timoshenko cantilever below the cutoff sqrt(T / I_rho).

    rho w_tt = T (w'' - phi'), I_rho phi_tt = EI phi'' + T (w' - phi). With e^{lambda x}:
    T EI lambda^4 + w^2 (T I_rho + rho EI) lambda^2 + rho w^2 (I_rho w^2 - T) = 0, one
    root lambda^2 = a^2 > 0 and one -b^2 < 0. Then
    w = C1 ch + C2 sh + C3 c + C4 s, phi = ka (C1 sh + C2 ch) + kb (C3 s - C4 c) with
    ka = (T a^2 + rho w^2) / (T a), kb = (rho w^2 - T b^2) / (T b). w(0) = phi(0) = 0
    give C3 = -C1, C4 = ka C2 / kb; the free end EI phi'(l) = 0, T (w' - phi)(l) = 0
    gives a 2 x 2 determinant (here divided by cosh(a l)^2).
    """
    A = T * EI
    B = w**2 * (T * I_rho + rho * EI)
    Cc = rho * w**2 * (I_rho * w**2 - T)
    disc = np.sqrt(B * B - 4 * A * Cc)
    a = np.sqrt((-B + disc) / (2 * A))
    b = np.sqrt((B + disc) / (2 * A))
    ka = (T * a**2 + rho * w**2) / (T * a)
    kb = (rho * w**2 - T * b**2) / (T * b)
    ch, sh = 1.0, np.tanh(a * length)        # divided by cosh(a l)
    cs, sn = np.cos(b * length) / np.cosh(a * length), np.sin(b * length) / np.cosh(a * length)
    m11 = ka * a * ch - kb * b * cs
    m12 = ka * (a * sh + b * sn)
    m21 = (a - ka) * sh + (b + kb) * sn
    m22 = (a - ka) * ch + (b + kb) * (ka / kb) * cs
    return m11 * m22 - m12 * m21


def timoshenko_roots(count, w_max):
    ws = np.linspace(10.0, w_max, 20001)
    f = timoshenko_frequency_equation(ws, **BEAM, length=LENGTH)
    idx = np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:]))[:count]
    assert len(idx) == count
    return np.array([scipy.optimize.brentq(timoshenko_frequency_equation, ws[i], ws[i + 1],
                                           args=(*BEAM.values(), LENGTH), xtol=1e-12,
                                           rtol=1e-15) for i in idx])


# ------------------------------------------------------------------ transfer matrices
@pytest.mark.parametrize("T,rho,length", [(1.0, 1.0, 1.0), (2.0, 0.5, 1.5)])
def test_string_transfer_function_matches_closed_form(T, rho, length):
    P = ExactPlant(models.wave(T=T, rho=rho, domain=(0.0, length)))
    s = np.array([0.3j, 2 + 1j, 50j + 1e-3, 0.5 + 30j, -0.2 + 7j, 3 + 1e4j, 1e5j + 0.5])
    G, est = P.transfer(s)
    ref = string_G(s, T, rho, length)
    # the phase s l / c is itself only known to |s l / c| eps: tolerance to match
    tol = 1e-13 + 50 * np.finfo(float).eps * np.abs(s) * length / np.sqrt(T / rho)
    assert np.all(np.abs(G[:, 0, 0] - ref) <= tol * np.abs(ref))
    assert np.all(est == 0)          # constant coefficients: exact up to round-off


def test_horn_error_estimate_bounds_the_true_error():
    """Varying coefficients: Richardson's estimate bounds the true error of the
    extrapolated G, and the tolerance is met."""
    T0 = rho0 = 1.0
    alpha = 0.8
    pde = models.wave(T=lambda z: T0 * np.exp(2 * alpha * z),
                      rho=lambda z: rho0 * np.exp(2 * alpha * z), domain=(0.0, 1.0))
    P = ExactPlant(pde, segments=16)
    assert not P.constant
    s = np.array([0.5j, 1 + 2j, 10j + 0.1, -0.3 + 25j])
    G, est = P.transfer(s, rtol=1e-9)
    err = np.abs(G[:, 0, 0] - horn_G(s, T0, rho0, alpha, 1.0))
    assert np.all(err <= est)
    assert np.all(est <= 1e-8 * np.abs(G[:, 0, 0]))
    # one level of the midpoint rule alone is much worse: the estimate is not vacuous
    G1 = P._transfer_at(s, 16)[:, 0, 0]
    assert np.all(np.abs(G1 - horn_G(s, T0, rho0, alpha, 1.0)) > 10 * err)


def test_exact_beam_is_lossless_and_passive():
    """Re(u^H G(jw) u) = 0 for every u (round-off), and Re G(s) >= 0 for Re s > 0."""
    P = ExactPlant(models.timoshenko(**BEAM))
    w = np.geomspace(1.0, 1e7, 400)
    G, _ = P.transfer(1j * w)
    rng = np.random.default_rng(0)
    u = rng.standard_normal((2, 5)) + 1j * rng.standard_normal((2, 5))
    q = np.einsum("ik,wij,jk->wk", u.conj(), G, u)
    scale = np.linalg.norm(G, 2, axis=(1, 2))[:, None] * np.sum(np.abs(u) ** 2, 0)[None]
    assert np.abs(q.real / scale).max() < 1e-12
    Gr, _ = P.transfer(w * (0.01 + 1j))
    H = Gr + np.conj(np.swapaxes(Gr, 1, 2))
    assert np.linalg.eigvalsh(H).min() > -1e-12 * np.abs(Gr).max()


def test_torque_port_error_of_the_grid_is_the_output_offset(beam_result):
    """The staggered grid measures the angular velocity at b - h/2, not at b. For a
    static tip torque the rotation grows linearly, so the torque channel's low-frequency
    relative error is h / (2 l) (order 1), while the force channel's converges faster."""
    cfg = beam_result.config
    P = exact_plant(cfg)
    s = np.array([1e-2j + 1e-3])
    Ge, _ = P.transfer(s)
    errs = []
    for n in (80, 160, 320):
        m = C.build_plant(cfg, n)
        Gm = FrequencyResponse(m.A, m.B, m.C, np.zeros((2, 2)))(s)
        rel = np.abs((Gm - Ge) / Ge)[0]
        np.testing.assert_allclose(rel[1, 1], m.h / (2 * LENGTH), rtol=0.03)
        errs.append(rel[0, 0])
    assert errs[0] / errs[2] > 8  # at least order 1.5 in the force channel


# ------------------------------------------------------------------ open-loop spectra
def test_timoshenko_eigenfrequencies_match_the_frequency_equation():
    ref = timoshenko_roots(6, 1.1e5)
    P = ExactPlant(models.timoshenko(**BEAM))
    zs = PS.plant_spectrum(P, 1.1e5)
    assert zs.certified
    np.testing.assert_allclose(zs.roots.imag[:6], ref, rtol=1e-10)
    assert np.abs(zs.roots.real).max() == 0.0


def test_discretized_eigenfrequencies_converge_at_order_two(beam_result):
    conv = beam_result.convergence
    np.testing.assert_allclose(np.array(conv["order"]), 2.0, atol=0.1)
    assert not conv["at_roundoff"]


def test_a_spectral_model_at_round_off_shows_no_order():
    """The spectral cantilever's lowest modes are exact to round-off from n_c = 40 (its
    errors then grow with n, like eps ||A||): no order is observed, and the table says
    why. Its round-off bound is eps rho(A) / |lambda| with rho(A) = ||A||_2 (A = J is
    normal), computed here from the matrix itself."""
    from phsdesign.analysis.exact import convergence_table

    cfg = C.load_config(ROOT / "configs" / "euler_bernoulli.yaml")
    exact = 1j * PS.plant_spectrum(exact_plant(cfg), 2e4).roots.imag
    conv = convergence_table(cfg, exact, (40, 80, 160), modes=2)
    assert conv["at_roundoff"]
    assert np.isnan(conv["observed_order"]) and np.isnan(np.array(conv["order"])).all()
    for r in conv["rows"]:
        A = C.build_plant(cfg, r["n_c"]).A
        level = np.finfo(float).eps * np.linalg.norm(A, 2) / np.abs(exact[exact != 0][:2])
        np.testing.assert_allclose(r["noise_floor"], level, rtol=1e-8)
        assert np.all(np.array(r["relative_error"]) <= level)


def test_a_damped_fem_model_still_shows_its_order():
    """Kelvin-Voigt damping adds an overdamped real branch that sets rho(A) (it grows
    like n^4): the bound must not hide a real convergence. fem of degree 2 converges at
    order 2p = 4 (README, measured on the lossless cantilever): the orders that are
    observed, between errors above their bounds, are 4."""
    from phsdesign.analysis.exact import convergence_table

    cfg = C.load_config(ROOT / "configs" / "euler_bernoulli.yaml",
                        ["plant.n_c=160", "plant.discretization={method: fem, degree: 2}",
                         "plant.damping.kelvin_voigt.bending=1e-5"])
    E = exact_plant(cfg)
    assert not E.lossless
    conv = convergence_table(cfg, PS.plant_spectrum(E, 2e4).roots, (160, 320),
                             lossless=False)
    assert not conv["at_roundoff"]
    orders = np.array(conv["order"][0], float)
    assert np.isfinite(orders).sum() >= 2
    assert np.all((orders[np.isfinite(orders)] > 3.7) & (orders[np.isfinite(orders)] < 4.3))
    assert 3.7 < conv["observed_order"] < 4.3
    lo, hi = conv["rows"]
    for k, o in enumerate(orders):  # an order exactly where both errors pass the bound
        above = (lo["relative_error"][k] > lo["noise_floor"][k]
                 and hi["relative_error"][k] > hi["noise_floor"][k])
        assert np.isfinite(o) == above


def test_no_roots_go_missing_at_high_frequency():
    """Up to 3e6 rad/s one expm over the beam has cond ~ 1e21, yet every root is found:
    the certified count follows Weyl's law N(w) ~ w l (1/c_s + 1/c_r) / pi (each
    branch's modes are spaced pi c / l), and the unit string's roots are (k - 1/2) pi."""
    from scipy.linalg import expm

    P = ExactPlant(models.timoshenko(**BEAM))
    W = 3e6
    M = P.M(np.array([1j * 1e5]), [0.15])[0, 0]
    assert np.linalg.cond(expm(M * LENGTH)) > 1e15
    zs = PS.plant_spectrum(P, W)
    assert zs.certified
    cs, cr = np.sqrt(BEAM["T"] / BEAM["rho"]), np.sqrt(BEAM["EI"] / BEAM["I_rho"])
    weyl = W * LENGTH * (1 / cs + 1 / cr) / np.pi
    assert abs(zs.roots.size - weyl) <= 3
    S = ExactPlant(models.wave())
    zw = PS.plant_spectrum(S, 2e3)
    k = np.arange(1, zw.roots.size + 1)
    assert zw.roots.size == int(2e3 / np.pi + 0.5)
    np.testing.assert_allclose(zw.roots.imag, (k - 0.5) * np.pi, rtol=1e-12)


@pytest.mark.parametrize("kind", ["viscous", "kelvin_voigt"])
def test_damped_string_eigenvalues_match_their_polynomials(kind):
    """Unit string, w_k = (k - 1/2) pi. Viscous c: s^2 + c s + w_k^2 = 0.
    Kelvin-Voigt tau: s^2 + tau w_k^2 s + w_k^2 = 0."""
    damping = {"viscous": {"momentum": 0.3}} if kind == "viscous" else \
        {"kelvin_voigt": {"strain": 2e-3}}
    P = ExactPlant(models.wave(damping=damping))
    zs = PS.plant_spectrum(P, 60.0)
    assert zs.certified
    wk = (np.arange(1, 40) - 0.5) * np.pi
    if kind == "viscous":
        ref = [np.roots([1, 0.3, w * w]) for w in wk]
    else:
        ref = [np.roots([1, 2e-3 * w * w, w * w]) for w in wk]
    ref = np.array([r[np.argmax(r.imag)] for r in ref])
    ref = ref[ref.imag <= 60.0]
    assert zs.roots.size == ref.size
    np.testing.assert_allclose(zs.roots, ref, rtol=1e-11)


def test_damped_beam_spectrum_is_complete():
    """Kelvin-Voigt damping moves the beam's roots by up to 14 % at 2.8e6 rad/s; two
    branches interleave, and a homotopy path can land on its neighbour's root. The
    certificate catches it and the deflated search finds the missing root."""
    P = ExactPlant(models.timoshenko(**BEAM, damping={"kelvin_voigt": {"shear": 1e-7,
                                                                       "bending": 1e-7}}))
    zs = PS.plant_spectrum(P, 2.833e6)
    assert zs.certified
    assert sum(zs.found) == sum(c.count for c in zs.counts) == zs.roots.size
    # the same tau on every strain scales L by (1 + tau s): s^2 / (1 + tau s) = -w_k^2
    # with w_k the lossless eigenfrequencies, i.e. s^2 + tau w_k^2 s + w_k^2 = 0
    wk = PS.plant_spectrum(ExactPlant(models.timoshenko(**BEAM)), 3.2e6).roots.imag
    ref = np.array([np.roots([1.0, 1e-7 * w * w, w * w]) for w in wk])
    ref = ref[np.arange(ref.shape[0]), np.argmax(ref.imag, axis=1)]
    ref = ref[ref.imag <= 2.833e6]
    assert ref.size == zs.roots.size
    np.testing.assert_allclose(zs.roots, ref, rtol=1e-10)


def test_argument_count_against_cosh():
    """cosh has its zeros at j (k - 1/2) pi: counts on rectangles, with and without a
    phase-rate bound, and a rectangle with a zero near its edge."""
    def logf(s):
        return np.log(np.cosh(s))

    for top, n in ((10.0, 3), (40.0, 13), (100.0, 32)):
        c = Z.argument_count(logf, (-0.5, 0.7, -0.3, top), rate=lambda s: np.ones(s.size))
        assert c.certified and c.count == n
    # zeros at j pi/2 inside, j 3pi/2 at 1e-7 below the top edge, 1e-6 from the left one
    c = Z.argument_count(logf, (-1e-6, 1.0, 1.0, 3 * np.pi / 2 + 1e-7))
    assert c.certified and c.count == 2


def test_certify_stays_right_of_a_pole_and_leaves_out_roots_beyond_it():
    """A meromorphic f with a pole at s = -1/tau (a Kelvin-Voigt plant's chi) and a
    spurious root far beyond it among the known ones (a refined model's overdamped
    mode, Muller's seed): without re_min the rectangle reaches past the pole, where
    the argument principle counts zeros minus poles; with it, the region ends at
    re_min, the roots in it are certified and the spurious one is left out."""
    zeros = np.array([-3.0 + 40.0j, -8.0 + 95.0j, -20.0 + 160.0j])
    pole = -1.0e4  # -1/tau
    far = -5.0e4 + 30.0j

    def logf(s):
        s = np.asarray(s, complex)
        return (np.log(s[:, None] - zeros[None, :]).sum(axis=1)
                + np.log(s[:, None] - np.conj(zeros)[None, :]).sum(axis=1)
                - np.log(s - pole))

    w_max, known = 200.0, np.concatenate([zeros, [far]])
    _, counts, found = PS.certify(logf, known, w_max, reseed=False)
    assert min(c.rect[0] for c in counts) < pole  # past the pole: not a count of zeros
    assert not all(c.certified and c.count == f for c, f in zip(counts, found, strict=True))
    re_min = 0.5 * pole
    assert PS.left_of(known, re_min, w_max) == 1
    roots, counts, found = PS.certify(logf, known, w_max, reseed=False, re_min=re_min)
    assert all(c.rect[0] >= re_min for c in counts)
    assert all(c.certified and c.count == f for c, f in zip(counts, found, strict=True))
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(zeros))
    # a root of the region near its end: the left edge the roots alone would give
    # (1.3 x the leftmost) lies past re_min; it is held at re_min, the root inside
    near_end = np.concatenate([zeros, [0.9 * re_min + 60.0j]])

    def logf2(s):
        s = np.asarray(s, complex)
        return logf(s) + np.log(s - near_end[-1]) + np.log(s - np.conj(near_end[-1]))

    roots, counts, found = PS.certify(logf2, near_end, w_max, reseed=False, re_min=re_min)
    assert 1.3 * near_end.real.min() < re_min
    assert min(c.rect[0] for c in counts) >= re_min
    assert all(c.certified and c.count == f for c, f in zip(counts, found, strict=True))
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(near_end))


def test_analytic_left_is_half_way_to_the_nearest_kelvin_voigt_pole():
    cfg = phsdesign.load_config(ROOT / "configs" / "beam.yaml", [
        "plant.damping.kelvin_voigt.shear=1e-7", "plant.damping.kelvin_voigt.bending=4e-7"])
    assert PS.analytic_left(exact_plant(cfg)) == pytest.approx(-0.5 / 4e-7, rel=1e-12)
    assert PS.analytic_left(exact_plant(phsdesign.load_config(
        ROOT / "configs" / "beam.yaml"))) is None


# ------------------------------------------------------------------ closed loop
def test_closed_loop_pde_poles(beam1, beam_result):
    """Muller converges on every pole, the certified counts equal the poles found, the
    lowest poles are well damped, and the refined discretizations' eigenvalues approach
    the PDE's poles at order 2."""
    cl = beam_result.closed_loop
    assert cl.certified
    assert sum(c.count for c in cl.counts) == sum(cl.found)
    assert np.all(cl.roots.real < 0)
    assert cl.error_estimate.max() < 1e-6 * cl.w_max
    P = exact_plant(beam1.config)
    c = beam1.controller()
    lam_c = np.linalg.eigvals(c.Ac)
    fr = FrequencyResponse(c.Ac, c.By, c.Cc, c.Dc)
    m = Z.muller(lambda s: P.log_char_closed(s, fr, lam_c), cl.roots[:10] * (1 + 1e-6))
    assert m.converged.all()
    np.testing.assert_allclose(m.roots, cl.roots[:10], rtol=1e-10)
    conv = beam_result.closed_convergence
    orders = np.array(conv["order"])
    assert np.all(orders > 1.5)
    assert np.median(orders) == pytest.approx(2.0, abs=0.35)
    low = cl.roots[:2]
    assert np.all(low.real < -10)


def test_closed_loop_of_the_string_with_a_static_gain():
    """A static controller u = -k y on the unit string: s^2 w = w'', w(0) = 0 and
    w'(1) = -k s w(1) give w = sinh(s z) with tanh(s) = -1/k, i.e. e^{2s} = (k - 1) /
    (k + 1): real part (1/2) ln|(1 - k) / (1 + k)| for every mode, spaced pi."""
    from phsdesign.controller import Controller

    k = 0.5
    ctrl = Controller(Ac=np.zeros((0, 0)), By=np.zeros((0, 1)), Br=np.zeros((0, 1)),
                      Cc=np.zeros((1, 0)), Dc=np.array([[k]]), dt=0.0, name="gain",
                      kind="static", input_names=("force",), output_names=("force",),
                      ports=("force",))
    P = ExactPlant(models.wave())
    cl = PS.closed_loop_poles(P, ctrl, 30.0)
    assert cl.certified
    re = 0.5 * np.log(abs((1 - k) / (1 + k)))
    np.testing.assert_allclose(cl.roots.real, re, rtol=1e-11)
    np.testing.assert_allclose(np.diff(cl.roots.imag), np.pi, rtol=1e-11)


def test_decay_law_and_refined_abscissae(beam1):
    """Above the design model's frequencies the damping decays like a power of w (the
    strictly proper controller), and each refined loop's abscissa sits at the end of a
    branch of its grid's dispersion relation, 2 c / h."""
    res = X.exact(beam1, band=1.5e6, refined=(100, 200))
    d = res.decay
    assert d is not None and 1.5 < d["p"] < 4.0 and d["meaningful"], d.get("reason")
    assert d["envelope"]["spread_decades"] < 0.3
    for r in res.refined:
        assert abs(r["abscissa_over_nearest_branch_end"] - 1) < 0.05


def test_verify_exact_and_low_band(beam1):
    """The low band (modes below the design model's largest frequency) is well damped
    while the abscissa of the refined loop is small; --exact adds the PDE's poles."""
    from phsdesign.analysis.verify import verify

    r = verify(beam1, 200, exact=2e5)
    assert r.low_band["max_real"] <= r.loop.max_real
    assert r.low_band["max_real"] < -1e-2
    e = r.exact
    assert e["certified"] and e["stable_in_band"]
    s = r.summary()
    assert s["exact"]["lowest_poles"][0][1] == pytest.approx(e["lowest_poles"][0][1])
    assert s["low_band"]["w_max"] > 0


# ------------------------------------------------------------------ CLI
def test_cli_exact_config_and_design(tmp_path, beam1):
    out = tmp_path / "ex"
    r = runner.invoke(app, ["exact", str(ROOT / "configs" / "wave.yaml"), "--out", str(out),
                            "--band", "40"])
    assert r.exit_code == 0, r.output
    d = json.loads((out / "exact.json").read_text())
    for key in ("eigenfrequencies", "convergence", "validity_range", "validity_table"):
        assert key in d
    np.testing.assert_allclose(d["eigenfrequencies"],
                               (np.arange(1, len(d["eigenfrequencies"]) + 1) - 0.5) * np.pi,
                               rtol=1e-12)
    assert (out / "frequency_response.png").exists()
    assert (out / "spectrum_convergence.png").exists()
    with np.load(out / "exact.npz", allow_pickle=False) as z:
        assert z["G_exact"].shape == (2000, 1, 1)
    dd = tmp_path / "design"
    from phsdesign.files import write_design

    write_design(beam1, dd, plot=False, update_latest=False)
    r = runner.invoke(app, ["exact", str(dd), "--band", "2e5", "--no-plot"])
    assert r.exit_code == 0, r.output
    d = json.loads((dd / "exact.json").read_text())
    poles = np.array(d["closed_loop_poles"])
    assert np.all(poles[:, 1] >= 0) and np.all(np.diff(poles[:, 1]) >= 0)
    assert d["closed_loop"]["certified"] and d["band"] == 2e5
    assert "decay_law" in d


@pytest.mark.parametrize("args,key", [
    (["--omega", "1:2"], "--omega"),
    (["--omega", "10:1:5"], "--omega"),
    (["--band", "-1"], "--band"),
    (["--tol", "0"], "--tol"),
])
def test_cli_exact_bad_input(args, key):
    r = runner.invoke(app, ["exact", str(ROOT / "configs" / "wave.yaml"), *args])
    assert r.exit_code == 2
    assert key in r.output


# -------------------------------------------- the fast Magnus kernels (issue 22, item 3)
def test_segment_exponentials_against_scipy():
    """The closed-form 2 x 2 exponential and the degree-adaptive Pade stack against
    scipy.linalg.expm, matrix by matrix, from tiny to large norms (and a defective
    2 x 2 block, where the closed form's sinh(d)/d is at its limit)."""
    import scipy.linalg as sla

    from phsdesign.numerics import expm_2x2, expm_stack

    rng = np.random.default_rng(3)
    for scale in (1e-6, 1e-2, 0.5, 2.0, 8.0):
        A = scale * (rng.standard_normal((60, 4, 4)) + 1j * rng.standard_normal((60, 4, 4)))
        ref = np.array([sla.expm(a) for a in A])
        err = np.abs(expm_stack(A) - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))
        assert err.max() < 1e-13 * max(1.0, scale)
        B = A[:, :2, :2]
        ref2 = np.array([sla.expm(b) for b in B])
        err2 = np.abs(expm_2x2(B) - ref2).max(axis=(1, 2)) / np.abs(ref2).max(axis=(1, 2))
        assert err2.max() < 1e-13 * max(1.0, scale)
    J = np.array([[[2.0, 5.0], [0.0, 2.0]], [[1e-9, 1.0], [-1e-9, -1e-9]]], complex)
    np.testing.assert_allclose(expm_2x2(J), [sla.expm(j) for j in J], rtol=1e-14,
                               atol=1e-14)


def test_product_tree_and_gram_schmidt_are_the_products_they_replace():
    """The scaled product tree is the ordered product Phi_{B-1} ... Phi_0 (times
    exp(logs)); the two-column Gram-Schmidt step spans the columns' space with
    |det R| = sqrt(det(Y^H Y))."""
    from phsdesign.plant.exact import _product_tree

    rng = np.random.default_rng(4)
    Phi = rng.standard_normal((5, 7, 2, 2)) + 1j * rng.standard_normal((5, 7, 2, 2))
    P, logs = _product_tree(Phi)
    ref = np.broadcast_to(np.eye(2, dtype=complex), (5, 2, 2)).copy()
    for b in range(7):
        ref = Phi[:, b] @ ref
    np.testing.assert_allclose(np.exp(logs)[:, None, None] * P, ref, rtol=1e-13)
    Y = rng.standard_normal((6, 4, 2)) + 1j * rng.standard_normal((6, 4, 2))
    Q, ld = ExactPlant._qr_step(Y, np.zeros(6, complex))
    np.testing.assert_allclose(np.conj(np.swapaxes(Q, 1, 2)) @ Q,
                               np.broadcast_to(np.eye(2), (6, 2, 2)), atol=1e-14)
    proj = Q @ (np.conj(np.swapaxes(Q, 1, 2)) @ Y)          # Y lies in span(Q)
    np.testing.assert_allclose(proj, Y, rtol=1e-13, atol=1e-13)
    gram = np.linalg.det(np.conj(np.swapaxes(Y, 1, 2)) @ Y).real
    np.testing.assert_allclose(ld.real, 0.5 * np.log(gram), rtol=1e-13)


def test_varying_damped_spectrum_against_a_fine_spectral_model():
    """configs/general_string.yaml (tension 1 + z/2, viscous damping): the certified
    exact spectrum (Magnus, Richardson, counts at each rectangle's own segments) against
    an independent method, a spectral Galerkin model of 160 states, whose low
    eigenvalues converge exponentially (160 and 240 states agree to 7e-15)."""
    cfg = C.load_config(ROOT / "configs" / "general_string.yaml",
                        ["plant.discretization=spectral", "plant.n_c=160"])
    zs = PS.plant_spectrum(exact_plant(cfg), 40.0)
    assert zs.certified and sum(zs.found) == sum(c.count for c in zs.counts)
    ev = np.linalg.eigvals(C.build_plant(cfg).A)
    ev = ev[(ev.imag > 0) & (ev.imag <= 40.0)]
    ev = ev[np.argsort(ev.imag)]
    assert zs.roots.size == ev.size
    order = np.argsort(zs.roots.imag)
    r, est = zs.roots[order], zs.error_estimate[order]
    # the exact roots' own error estimates (Richardson on K and 2K Magnus segments)
    # bound their distance to the converged spectral ones, and are small
    assert np.all(np.abs(r - ev) <= est + 1e-12 * np.abs(ev))
    assert np.all(est <= 1e-7 * np.abs(ev))


def test_a_decay_law_only_where_the_fit_means_something():
    """Issue 20, item 5: a power law fitted to 12 poles, or one whose |Re| grows with w,
    or to a damped plant's poles (their own damping floor) is no decay law. Synthetic
    pole sets of known shape decide each case."""
    from phsdesign.analysis.pde_spectrum import DECAY_MIN_POLES, decay_law

    w = np.geomspace(1e3, 1e5, 60)
    law = decay_law(-2.0 * w ** -1.5 + 1j * w, 1e3)  # |Re| = 2 w^-1.5 exactly
    assert law["meaningful"] and law["p"] == pytest.approx(1.5, rel=1e-9)
    few = decay_law(-2.0 * w[:12] ** -1.5 + 1j * w[:12], 1e3)
    assert not few["meaningful"] and "12 poles" in few["reason"]
    grows = decay_law(-1e-6 * w + 1j * w, 1e3)
    assert not grows["meaningful"] and "does not decay" in grows["reason"]
    damped = decay_law(-2.0 * w ** -1.5 + 1j * w, 1e3, lossless=False)
    assert not damped["meaningful"] and "damping floor" in damped["reason"]
    assert DECAY_MIN_POLES > 12
