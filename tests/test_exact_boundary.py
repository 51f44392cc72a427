"""The exact plant (phsdesign.plant.exact) for every boundary of ``plant.boundary``:
held, free, force- or velocity-driven, rigid bodies, at either end or both.

References, none from the code under test:
- the uniform string (T = rho = l = 1) in closed form: eigenfrequencies (k - 1/2) pi and
  k pi, w tan w = 1 / m with a tip mass m, and transfer functions from the solutions
  sinh(s z), sinh(s (1 - z)), cosh(s z) of s^2 w = w'' (derived in the docstrings);
- the independent Timoshenko and string frequency equations of
  ``tests/reference_frequencies.py`` (displacement form, no first-order system);
- mirror symmetry zeta -> l - zeta (the beam's w keeps its sign, phi flips: G of the
  mirrored beam is D G D with D = diag(1, -1));
- energy: a lossless plant's transfer matrix is positive real, G(jw) + G(jw)^H = 0 and
  G(s) + G(s)^H >= 0 for Re s > 0, with the sign conventions of
  :mod:`phsdesign.spec.boundary` (ports physical at both ends).

Eigenvalues at s = 0: a rigid motion the ends do not hold (free-free: translation, the
beam also rotation; pinned-free: rotation) is one each; and in the energy variables a
pair whose flow both ends hold keeps a static strain (the fixed-fixed string's uniform
stretch w = eps z, stationary because w_t = 0 at both ends: an eigenvalue 0 that the
displacement form, with w itself held, does not have).
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_frequencies as RF
import scipy.optimize

from phsdesign.analysis import pde_spectrum as PS
from phsdesign.controller import Controller
from phsdesign.plant.exact import ExactPlant
from phsdesign.spec import config as C

BEAM = {"T": 3.4531e5, "rho": 0.0643, "EI": 37.0116, "I_rho": 2.1485e-6}
LENGTH = 0.3
TIP = {"mass": 0.05, "inertia": 2e-6}
BAND_BEAM = 1.1e5
#: complex frequencies off the axis (both half-planes)
S_OFF = np.array([0.3 + 0.2j, 2 + 1j, 0.5 + 30j, -0.2 + 7j, 3 - 40j, 0.05 + 0.5j])


def plant(model: str, boundary, **extra) -> ExactPlant:
    raw = {"model": model, "discretization": "fem", "boundary": boundary, **extra}
    if model == "timoshenko":
        raw.setdefault("parameters", BEAM)
        raw.setdefault("domain", [0.0, LENGTH])
    cfg = C.resolve({"plant": raw})
    return ExactPlant(C.build_pde(cfg["plant"]))


def nonzero(roots):
    return roots[roots != 0]


# ------------------------------------------------------------------ string spectra
def _half(k):
    return (np.arange(1, k + 1) - 0.5) * np.pi


def _whole(k):
    return np.arange(1, k + 1) * np.pi


STRING_CASES = [
    # boundary, eigenfrequencies, zeros at s = 0, fast path
    ({"left": "fixed", "right": ["force"]}, _half, 0, True),
    ({"left": ["force"], "right": "fixed"}, _half, 0, False),
    ({"left": "free", "right": ["force"]}, _whole, 1, True),       # rigid translation
    ({"left": ["force"], "right": "free"}, _whole, 1, False),
    ({"left": ["force"], "right": ["force"]}, _whole, 1, False),
    # velocity-driven: with u = 0 the end is held, fixed-fixed; the uniform stretch
    ({"left": "fixed", "right": ["velocity"]}, _whole, 1, True),
    ({"left": ["velocity"], "right": "fixed"}, _whole, 1, False),
]


@pytest.mark.parametrize("boundary,ref,zeros,fast", STRING_CASES,
                         ids=[f"{c[0]['left']}-{c[0]['right']}" for c in STRING_CASES])
def test_string_eigenfrequencies(boundary, ref, zeros, fast):
    P = plant("wave", boundary)
    assert P.fast == fast
    assert P.zero_order() == zeros
    zs = PS.plant_spectrum(P, 40.0)
    assert zs.certified and zs.method.startswith("sign changes")  # chi(jw) real
    assert zs.zeros == zeros and np.all(zs.roots[:zeros] == 0)
    w = nonzero(zs.roots)
    assert np.all(w.real == 0)
    np.testing.assert_allclose(w.imag, ref(w.size), rtol=1e-12)
    assert w.size == ref(40).searchsorted(40.0)


def _tip_mass_roots(m, count):
    """Fixed at one end, a mass m at the other (T = rho = l = 1): w = A sinh(s z) and
    m s^2 w(1) = -w'(1) give m s sinh s + cosh s = 0, at s = jw: m w sin w = cos w,
    i.e. w tan w = 1 / m, one root in each (k pi, k pi + pi / 2)."""
    def f(w):
        return m * w * np.sin(w) - np.cos(w)

    return np.array([scipy.optimize.brentq(f, k * np.pi + 1e-12, k * np.pi + np.pi / 2,
                                           xtol=1e-15, rtol=1e-15) for k in range(count)])


@pytest.mark.parametrize("side", ["right", "left"])
def test_string_mass_at_a_free_end(side):
    """A mass at one end of a free-free string (one end undriven, the other
    force-driven): the rigid translation, and the frequencies of the reference's
    string with a mass at that end and the other free."""
    body = {"body": {"mass": 0.7}}
    bnd = {"left": body, "right": ["force"]} if side == "left" else \
        {"left": ["force"], "right": {"ports": ["force"], "body": {"mass": 0.7}}}
    P = plant("wave", bnd)
    assert P.fast == (side == "left") and P.zero_order() == 1
    zs = PS.plant_spectrum(P, 30.0)
    assert zs.certified and zs.zeros == 1
    ends = ({"mass": 0.7}, "free") if side == "left" else ("free", {"mass": 0.7})
    w = nonzero(zs.roots).imag
    np.testing.assert_allclose(w, RF.string_frequencies(*ends, w.size, 1.0, 1.0, 1.0),
                               rtol=1e-10)


@pytest.mark.parametrize("m", [0.5, 2.0])
@pytest.mark.parametrize("side", ["right", "left"])
def test_string_tip_mass(m, side):
    body = {"ports": ["force"], "body": {"mass": m}}
    bnd = {"left": "fixed", "right": body} if side == "right" else \
        {"left": body, "right": "fixed"}
    P = plant("wave", bnd)
    assert P.fast == (side == "right") and P.zero_order() == 0
    zs = PS.plant_spectrum(P, 40.0)
    assert zs.certified and zs.zeros == 0
    ref = _tip_mass_roots(m, zs.roots.size)
    np.testing.assert_allclose(zs.roots.imag, ref, rtol=1e-12)
    assert ref[-1] <= 40.0 < _tip_mass_roots(m, zs.roots.size + 1)[-1]
    ends = ("fixed", {"mass": m}) if side == "right" else ({"mass": m}, "fixed")
    np.testing.assert_allclose(zs.roots.imag[:6],
                               RF.string_frequencies(*ends, 6, 1.0, 1.0, 1.0), rtol=1e-10)


def test_heavy_tip_mass_mode_below_the_first_grid_step():
    """A mass 1000 at the end of a unit string: the lowest mode, w tan w = 1e-3
    (w ~ 0.0316), lies below the first step w_max / n of the sign-change grid at a band
    of 2000 rad/s; the grid's geometric start finds it, and the count agrees."""
    P = plant("wave", {"left": "fixed", "right": {"ports": ["force"], "body": {"mass": 1e3}}})
    zs = PS.plant_spectrum(P, 2e3)
    assert zs.certified
    np.testing.assert_allclose(zs.roots.imag[:4], _tip_mass_roots(1e3, 4), rtol=1e-12)


def test_axis_roots_finds_close_pairs():
    """Two zeros 2e-4 apart, at k pi +- asin(1e-4) (g = sin^2 w - 1e-8; and asin(1e-4)
    itself), with a grid step of 0.01: no sign change between samples; the refinement
    about the minima of |g| finds both of every pair."""
    from types import SimpleNamespace

    d = 1e-4

    def char(s, segments=None):
        w = (np.asarray(s) / 1j).real
        return np.sin(w) ** 2 - d * d + 0j

    fake = SimpleNamespace(char_normalized=char,
                           phase_rate=lambda s: np.full(np.size(s), 2000.0 / 8 / 20.0))
    r = PS.axis_roots(fake, 20.0)
    k = np.arange(1, 7) * np.pi
    ref = np.sort(np.concatenate([[np.arcsin(d)], k - np.arcsin(d), k + np.arcsin(d)]))
    assert r.size == ref.size
    np.testing.assert_allclose(r, ref, rtol=1e-12)


# ------------------------------------------------------------------ string transfer
def _tanh(s):
    return np.tanh(s)


def _coth(s):
    return 1.0 / np.tanh(s)


TRANSFER_CASES = [
    # fixed at 0, force u = w'(1) at 1: w = A sinh(s z), y = s w(1) -> tanh s
    ({"left": "fixed", "right": ["force"]}, _tanh),
    # fixed at 1, force u = -w'(0) at 0: w = A sinh(s (1 - z)) -> tanh s (mirror)
    ({"left": ["force"], "right": "fixed"}, _tanh),
    # velocity-driven, u = s w(1), y = w'(1) = A s cosh s -> coth s (the impedance)
    ({"left": "fixed", "right": ["velocity"]}, _coth),
    # velocity at 0, y = -w'(0) = A s cosh s -> coth s
    ({"left": ["velocity"], "right": "fixed"}, _coth),
    # free at 0: w = A cosh(s z), u = A s sinh s, y = s A cosh s -> coth s (rigid pole)
    ({"left": "free", "right": ["force"]}, _coth),
    ({"left": ["force"], "right": "free"}, _coth),
    # a mass 0.7 driven by the force: 0.7 s v = u - w'(1) -> tanh s / (1 + 0.7 s tanh s)
    ({"left": "fixed", "right": {"ports": ["force"], "body": {"mass": 0.7}}},
     lambda s: np.tanh(s) / (1 + 0.7 * s * np.tanh(s))),
    ({"left": {"ports": ["force"], "body": {"mass": 0.7}}, "right": "fixed"},
     lambda s: np.tanh(s) / (1 + 0.7 * s * np.tanh(s))),
    # an undriven mass 0.7 at 0 (0.7 s v(0) = w'(0)): w = cosh(s z) + 0.7 s sinh(s z),
    # a force at 1
    ({"left": {"body": {"mass": 0.7}}, "right": ["force"]},
     lambda s: (np.cosh(s) + 0.7 * s * np.sinh(s)) / (np.sinh(s) + 0.7 * s * np.cosh(s))),
]


@pytest.mark.parametrize("boundary,ref", TRANSFER_CASES,
                         ids=[f"{c[0]['left']}-{c[0]['right']}" for c in TRANSFER_CASES])
def test_string_transfer_functions(boundary, ref):
    P = plant("wave", boundary)
    G, est = P.transfer(S_OFF)
    r = ref(S_OFF)
    np.testing.assert_allclose(G[:, 0, 0], r, rtol=1e-10)
    assert np.all(est == 0)


def test_string_driven_at_both_ends():
    """Forces at both ends, u_a = -w'(0), u_b = w'(1), outputs the end velocities:
    w = alpha cosh(s z) + beta sinh(s z) gives beta = -u_a / s,
    alpha = (u_b + u_a cosh s) / (s sinh s), so y_a = coth s u_a + csch s u_b and
    y_b = csch s u_a + coth s u_b."""
    P = plant("wave", {"left": ["force"], "right": ["force"]})
    assert P.pde.input_names == ("left.force", "right.force") and not P.fast
    G, _ = P.transfer(S_OFF)
    c, h = 1 / np.tanh(S_OFF), 1 / np.sinh(S_OFF)
    ref = np.stack([np.stack([c, h], -1), np.stack([h, c], -1)], -2)
    np.testing.assert_allclose(G, ref, rtol=1e-10)
    # a force at one end and a velocity at the other: u_b = s w(1), y_b = w'(1);
    # beta = -u_a / s and alpha = (u_b / s - beta sinh s) / cosh s give
    # y_a = s alpha = u_b / cosh s + u_a tanh s, y_b = s (alpha sinh s + beta cosh s)
    # = u_b tanh s - u_a / cosh s
    P = plant("wave", {"left": ["force"], "right": ["velocity"]})
    G, _ = P.transfer(S_OFF)
    t, e = np.tanh(S_OFF), 1 / np.cosh(S_OFF)
    ref = np.stack([np.stack([t, e], -1), np.stack([-e, t], -1)], -2)
    np.testing.assert_allclose(G, ref, rtol=1e-10)


@pytest.mark.parametrize("right,ref", [(["q"], _coth), (["phi"], _tanh)])
def test_lossless_line_with_a_negative_pairing(right, ref):
    """The general class with sigma = P1[q, p] = -1 (telegrapher's equations, L' = C' = 1:
    dq/dt = -I', dphi/dt = -V'), shorted at 0 (V = 0): V = A sinh(s z),
    I = -A cosh(s z). Voltage-driven at 1 (u = V(1), y = sigma I(1) = the current into
    the line): G = coth s; current-driven (u = sigma I(1), y = V(1)): G = tanh s."""
    raw = {"model": "general", "domain": [0.0, 1.0], "variables": ["q", "phi"],
           "kinds": ["strain", "momentum"], "P1": [[0, -1], [-1, 0]],
           "P0": [[0, 0], [0, 0]], "G0": [[0, 0], [0, 0]], "L": [1.0, 1.0],
           "discretization": "fem", "n_c": 40,
           "boundary": {"left": {"zero": ["q"]}, "right": right}}
    P = ExactPlant(C.build_pde(C.resolve({"plant": raw})["plant"]))
    G, _ = P.transfer(S_OFF)
    np.testing.assert_allclose(G[:, 0, 0], ref(S_OFF), rtol=1e-10)


# ------------------------------------------------------------------ Timoshenko
BEAM_CASES = [
    # boundary, reference ends (left, right) of reference_frequencies, fast path
    ({"left": "clamped", "right": ["force", "torque"]}, ("clamped", "free"), True),
    ({"left": ["force", "torque"], "right": "clamped"}, ("free", "clamped"), False),
    ({"left": "free", "right": ["force", "torque"]}, ("free", "free"), True),
    ({"left": ["force", "torque"], "right": "free"}, ("free", "free"), False),
    ({"left": "pinned", "right": ["force", "torque"]}, ("pinned", "free"), True),
    ({"left": "sliding", "right": ["force"]}, ("sliding", "free"), True),
    ({"left": "free", "right": {"ports": ["force", "torque"], "body": TIP}},
     ("free", TIP), True),
    ({"left": {"ports": ["force"], "body": TIP}, "right": ["torque"]}, (TIP, "free"), False),
    ({"left": {"body": TIP}, "right": ["force", "torque"]}, (TIP, "free"), True),
]


@pytest.mark.parametrize("boundary,ends,fast", BEAM_CASES,
                         ids=["clamped-free", "free-clamped", "free-free", "free-free-general",
                              "pinned-free", "sliding-free", "free-body", "body-free",
                              "body-free-fast"])
def test_timoshenko_eigenfrequencies(boundary, ends, fast):
    P = plant("timoshenko", boundary)
    assert P.fast == fast
    k0 = RF.rigid_modes(*ends, L=LENGTH)
    assert P.zero_order() == k0
    zs = PS.plant_spectrum(P, BAND_BEAM)
    assert zs.certified and zs.method.startswith("sign changes")
    assert zs.zeros == k0 and np.all(zs.roots[:k0] == 0)
    w = nonzero(zs.roots).imag
    ref = RF.timoshenko_frequencies(*ends, w.size + 1, **BEAM, L=LENGTH)
    np.testing.assert_allclose(w, ref[:-1], rtol=1e-9)
    assert ref[-1] > BAND_BEAM                    # none missing in the band


def test_mirrored_beam():
    """Clamped at a with the ports at b, and the mirror image (ports at a, clamped at b):
    the same eigenfrequencies, and G_mirror = D G D, D = diag(1, -1) (under
    zeta -> l - zeta the displacement keeps its sign and the rotation flips)."""
    A = plant("timoshenko", {"left": "clamped", "right": ["force", "torque"]})
    B = plant("timoshenko", {"left": ["force", "torque"], "right": "clamped"})
    ra = PS.plant_spectrum(A, 3e5).roots
    rb = PS.plant_spectrum(B, 3e5).roots
    assert ra.size == rb.size > 10
    np.testing.assert_allclose(rb.imag, ra.imag, rtol=1e-12)
    s = np.array([10 + 1e2j, 1 + 3e3j, -50 + 2e4j, 1e3 + 3e5j, 2e3 - 2e6j])
    Ga, _ = A.transfer(s)
    Gb, _ = B.transfer(s)
    D = np.diag([1.0, -1.0])
    err = np.abs(D @ Gb @ D - Ga).max(axis=(1, 2)) / np.abs(Ga).max(axis=(1, 2))
    assert err.max() < 1e-10


def test_zero_order_is_the_order_of_the_zero_of_chi():
    """|chi(eps)| ~ eps^k near 0, k = zero_order: the slope of log |chi| between eps
    and 2 eps (eps far below the lowest mode)."""
    for model, bnd, k in (("timoshenko", {"left": "free", "right": ["force", "torque"]}, 2),
                          ("timoshenko", {"left": ["force", "torque"], "right": "free"}, 2),
                          ("timoshenko", {"left": "pinned", "right": ["force"]}, 1),
                          ("timoshenko", {"left": "clamped", "right": ["force"]}, 0),
                          ("wave", {"left": ["force"], "right": "free"}, 1),
                          ("wave", {"left": "fixed", "right": ["velocity"]}, 1)):
        P = plant(model, bnd)
        eps = 1e-3 * (1.0 if model == "wave" else 100.0) * np.exp(0.3j)
        slope = (P.log_char(2 * eps) - P.log_char(eps)).real[0] / np.log(2.0)
        assert P.zero_order() == k
        assert slope == pytest.approx(k, abs=1e-3)


# ------------------------------------------------------------------ energy signs
PASSIVE_CASES = [
    ("wave", {"left": "fixed", "right": ["force"]}),
    ("wave", {"left": ["force"], "right": "fixed"}),
    ("wave", {"left": ["velocity"], "right": "free"}),
    ("wave", {"left": ["force"], "right": ["velocity"]}),
    ("wave", {"left": {"ports": ["force"], "body": {"mass": 0.3}},
              "right": {"ports": ["force"], "body": {"mass": 2.0}}}),
    ("timoshenko", {"left": "clamped", "right": ["force", "torque"]}),
    ("timoshenko", {"left": ["force", "torque"], "right": "clamped"}),
    ("timoshenko", {"left": "clamped", "right": ["velocity", "angular_velocity"]}),
    ("timoshenko", {"left": ["angular_velocity"], "right": ["force"]}),
    ("timoshenko", {"left": "free", "right": {"ports": ["force", "torque"], "body": TIP}}),
    ("timoshenko", {"left": {"ports": ["force", "torque"], "body": TIP}, "right": "pinned"}),
    ("timoshenko", {"left": {"ports": ["force"], "body": TIP}, "right": ["velocity"]}),
]


@pytest.mark.parametrize("model,boundary", PASSIVE_CASES)
def test_lossless_plant_is_positive_real(model, boundary):
    """The sign table of phsdesign.spec.boundary makes dH/dt = y^T u: G(jw) is skew
    Hermitian, and G(s) + G(s)^H >= 0 for Re s > 0 (an energy sign error anywhere,
    a port at the left end or a body, would show up as a negative eigenvalue)."""
    P = plant(model, boundary)
    scale = 1.0 if model == "wave" else 1e4
    w = scale * np.geomspace(0.05, 300.0, 60)
    G, _ = P.transfer(1j * w)
    H = G + np.conj(np.swapaxes(G, 1, 2))
    assert (np.linalg.norm(H, 2, axis=(1, 2)) / np.linalg.norm(G, 2, axis=(1, 2))).max() \
        < 1e-10
    s = w * np.exp(1j * np.linspace(-1.4, 1.4, w.size))   # Re s > 0, both half-planes
    G, _ = P.transfer(s)
    lam = np.linalg.eigvalsh(G + np.conj(np.swapaxes(G, 1, 2)))
    assert lam.min(axis=1).min() > -1e-12 * np.abs(G).max()
    assert np.all(lam.max(axis=1) > 0)


# ------------------------------------------------------------------ damping, closed loop
@pytest.mark.parametrize("boundary", [{"left": "free", "right": ["force"]},
                                      {"left": ["force"], "right": "free"}])
def test_viscous_damping_moves_the_rigid_mode(boundary):
    """Free-free string with viscous damping c: the rigid translation decays, s = -c;
    the elastic modes solve s^2 + c s + (k pi)^2 = 0."""
    c = 0.3
    P = plant("wave", boundary, damping={"viscous": {"momentum": c}})
    assert P.zero_order() == 0 and P.scaled(0.0).zero_order() == 1
    zs = PS.plant_spectrum(P, 30.0)
    assert zs.certified and zs.zeros == 0
    ref = [complex(-c)] + [r[np.argmax(r.imag)] for r in
                           (np.roots([1, c, (k * np.pi) ** 2]) for k in range(1, 10))]
    ref = np.array(ref)
    ref = ref[ref.imag <= 30.0]
    assert zs.roots.size == ref.size
    np.testing.assert_allclose(zs.roots, ref, rtol=1e-11)


@pytest.mark.parametrize("boundary", [{"left": "free", "right": ["force"]},
                                      {"left": ["force"], "right": "free"}])
def test_static_gain_on_the_free_free_string(boundary):
    """u = -k y on the free-free string: w = cosh(s z) (or cosh(s (1 - z))) and
    w'(1) = -k s w(1) give tanh s = -k, e^2s = (1 - k) / (1 + k): every pole, the
    damped rigid mode included (Im 0), at Re = 1/2 ln((1 - k) / (1 + k)), spaced pi."""
    k = 0.5
    ctrl = Controller(Ac=np.zeros((0, 0)), By=np.zeros((0, 1)), Br=np.zeros((0, 1)),
                      Cc=np.zeros((1, 0)), Dc=np.array([[k]]), dt=0.0, name="gain",
                      kind="static", input_names=("force",), output_names=("force",),
                      ports=("force",))
    P = plant("wave", boundary)
    cl = PS.closed_loop_poles(P, ctrl, 30.0)
    assert cl.certified and cl.zeros == 0
    np.testing.assert_allclose(cl.roots.real, 0.5 * np.log((1 - k) / (1 + k)), rtol=1e-11)
    np.testing.assert_allclose(cl.roots.imag, np.pi * np.arange(cl.roots.size), atol=1e-10)
    assert cl.roots.size == 10


def test_exact_command_on_a_free_free_string():
    """phsdesign exact's open-loop part on a plant with a rigid mode: frequency 0 first,
    and the convergence table compares the elastic modes only."""
    from phsdesign.analysis import exact as X

    cfg = C.resolve({"name": "ff", "plant": {"model": "wave", "discretization": "fem",
                                             "boundary": {"left": "free",
                                                          "right": ["force"]},
                                             "n_c": 40},
                     "design": {"lqr": {"Q": 1.0, "R": 1.0}, "R_c": 1.0}})
    res = X.exact(cfg, band=20.0, sizes=[40, 80])
    s = res.summary()
    assert s["certified"] and s["open_loop"]["zero_roots"] == 1
    w = np.array(s["eigenfrequencies"])
    assert w[0] == 0.0
    np.testing.assert_allclose(w[1:], _whole(w.size - 1), rtol=1e-12)
    np.testing.assert_allclose(s["convergence"]["exact"], _whole(5), rtol=1e-12)
    assert s["frequency_response"]["port_check"] < 1e-10
