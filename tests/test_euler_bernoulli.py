"""Issue 20, item 1: the Euler-Bernoulli beam (a second-order operator) by the mixed
Galerkin method with a C1 space.

References from outside the code: the cantilever's frequency equation
1 + cos(bl) cosh(bl) = 0 (solved here), the independent displacement-form frequency
equations of ``tests/reference_frequencies.py`` in their Euler-Bernoulli limit
(T = inf, I_rho = 0), the cantilever's static deflection F l^3 / (3 EI), and the
Timoshenko beam converging to Euler-Bernoulli as its shear stiffness grows.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_frequencies as ref
from scipy.optimize import brentq

from phsdesign.errors import ConfigError
from phsdesign.plant import reconstruct as rc
from phsdesign.spec import config as config_mod

RHO, EI, L = 0.0643, 37.0116, 0.3


def _cantilever(k=6):
    """Roots of 1 + cos(x) cosh(x) = 0 (written as cos x + 1/cosh x to stay finite),
    mapped to w = x^2 sqrt(EI / rho) / l^2."""
    def f(x):
        return np.cos(x) + 1.0 / np.cosh(x)

    xs = np.linspace(0.5, (k + 1) * np.pi, 20000)
    v = f(xs)
    x = [brentq(f, xs[i], xs[i + 1]) for i in range(len(xs) - 1) if v[i] * v[i + 1] < 0]
    return np.array(x[:k]) ** 2 * np.sqrt(EI / RHO) / L**2


def _plant(n_c=80, disc="spectral", boundary=None, **params):
    plant = {"model": "euler_bernoulli", "n_c": n_c, "discretization": disc,
             "parameters": {"rho": RHO, "EI": EI, **params}}
    if boundary is not None:
        plant["boundary"] = boundary
    cfg = config_mod.resolve({"plant": plant})
    return config_mod.build_plant(cfg)


def _freqs(P, k=6):
    ev = np.linalg.eigvals(P.A)
    zeros = int(np.sum(np.abs(ev) < 1e-3))
    return np.sort(ev.imag[ev.imag > 1e-6])[:k], zeros


def test_cantilever_against_its_frequency_equation():
    w, _ = _freqs(_plant(80))
    np.testing.assert_allclose(w, _cantilever(), rtol=1e-10)


@pytest.mark.parametrize("bnd, rl, rr", [
    ({"left": "free", "right": ["force", "torque"]}, "free", "free"),
    ({"left": "pinned", "right": ["force"]}, "pinned", "free"),
    ({"left": "sliding", "right": ["force"]}, "sliding", "free"),
    ({"left": ["force", "torque"], "right": ["force", "torque"]}, "free", "free"),
    ({"left": "free", "right": ["velocity", "angular_velocity"]}, "free", "clamped"),
    ({"left": "clamped", "right": {"ports": ["force", "torque"],
                                   "body": {"mass": 0.05, "inertia": 2.0e-6}}},
     "clamped", {"mass": 0.05, "inertia": 2.0e-6}),
    ({"left": {"condition": "pinned", "ports": ["torque"], "body": {"inertia": 2.0e-4}},
      "right": "free"}, {"inertia": 2.0e-4, "w": 0}, "free"),
], ids=["free-free", "pinned-free", "sliding-free", "both-ends", "free-velocity",
        "tip-body", "hub"])
def test_every_boundary_against_the_frequency_equations(bnd, rl, rr):
    w, zeros = _freqs(_plant(80, boundary=bnd))
    exact = ref.timoshenko_frequencies(rl, rr, 6, T=np.inf, rho=RHO, EI=EI, I_rho=0.0, L=L)
    np.testing.assert_allclose(w, exact, rtol=1e-9)
    assert zeros == ref.rigid_modes(rl, rr)


@pytest.mark.parametrize("degree, sizes", [(2, (40, 80, 160)), (3, (60, 120, 240))])
def test_fem_converges_at_order_2p(degree, sizes):
    exact = _cantilever(4)
    errs = [np.abs(_freqs(_plant(n, {"method": "fem", "degree": degree}), 4)[0] / exact
                   - 1).max() for n in sizes]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 2 * degree - 0.4), rates


def test_timoshenko_tends_to_euler_bernoulli():
    """Shear stiffness T -> inf and rotary inertia -> 0: the Timoshenko cantilever's
    frequencies approach Euler-Bernoulli's (the gap falls like 1/T)."""
    eb = _cantilever(3)
    gaps = []
    for T in (3.4531e7, 3.4531e8, 3.4531e9):
        cfg = config_mod.resolve({"plant": {"model": "timoshenko", "discretization": "spectral",
                                            "n_c": 120, "parameters": {
                                                "T": T, "rho": RHO, "EI": EI,
                                                "I_rho": 2.1485e-6 * 3.4531e5 / T}}})
        w, _ = _freqs(config_mod.build_plant(cfg), 3)
        gaps.append(np.abs(w / eb - 1).max())
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[0] / gaps[1] > 5 and gaps[2] < 1e-4


def test_static_tip_load_is_the_cantilevers_deflection():
    P = _plant(40)
    x = rc.static_tip_load(P, force=10.0)
    u = np.array([10.0, 0.0])
    assert np.abs(P.A @ x + P.B @ u).max() < 1e-12 * np.abs(P.A).max() * np.abs(x).max()
    assert rc.tip_displacement_operator(P) @ x == pytest.approx(10.0 * L**3 / (3 * EI),
                                                                 rel=1e-12)


def test_ports_physical_signs():
    """From rest, a force at either end raises the total momentum int z1 at rate u; the
    angular momentum about b, int (z - b) z1, rises at rate (lever x force) + torque:
    (a - b) u for the force at a, 0 for the force at b, +u for a torque at either end."""
    P = _plant(40, boundary={"left": ["force", "torque"], "right": ["force", "torque"]})
    mom, ang = np.zeros(P.n), np.zeros(P.n)
    mom[P.block(0)] = P.basis.integral(0, [L])[0]
    ang[P.block(0)] = -P.basis.integral(0, [L], order=2)[0]   # int (z - b) z1
    want = {"left.force": (1.0, -L), "right.force": (1.0, 0.0),
            "left.torque": (0.0, 1.0), "right.torque": (0.0, 1.0)}
    for j, name in enumerate(P.input_names):
        for row, w in zip((mom, ang), want[name], strict=True):
            tol = 1e-11 * np.linalg.norm(row) * np.linalg.norm(P.B[:, j])   # round-off
            assert abs(row @ P.B[:, j] - w) < tol, name


def test_staggered_grid_does_not_apply():
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": {"model": "euler_bernoulli",
                                      "discretization": "staggered"}})
    assert str(exc.value).startswith("plant.discretization") and "second" in str(exc.value)


def test_no_lumped_mass():
    with pytest.raises(ConfigError) as exc:
        _plant(40, {"method": "fem", "degree": 2, "mass": "lumped"})
    assert str(exc.value).startswith("plant.discretization.mass")


@pytest.mark.parametrize("boundary, named", [
    ({"left": {"condition": "clamped", "body": {"mass": 0.3}}, "right": ["force"]},
     ("a force port at the right end", "a body's mass at the left end")),
    # a tip mass without rotary inertia: its torque port is an effort port
    ({"left": "clamped", "right": {"ports": ["force", "torque"], "body": {"mass": 0.3}}},
     ("a torque port at the right end", "a body's mass at the right end")),
])
def test_mixed_causality_names_what_it_found(boundary, named):
    with pytest.raises(ConfigError) as exc:
        _plant(40, "spectral", boundary)
    msg = str(exc.value)
    assert msg.startswith("plant.boundary") and "one causality" in msg
    for what in named:
        assert what in msg, msg


def test_exact_cantilever_and_the_design_loop():
    """exact, by the first-order form: the cantilever's eigenfrequencies within 1e-9 of
    1 + cos(bl) cosh(bl) = 0; the transfer matrix matches the spectral model's; a design
    on n_c = 40 is stable on n = 80."""
    from phsdesign.analysis.exact import plant_spectrum
    from phsdesign.analysis.verify import verify
    from phsdesign.plant.exact import exact_plant
    from phsdesign.synthesis.pipeline import design

    cfg = config_mod.load_config("configs/euler_bernoulli.yaml", ["plant.n_c=40"])
    E = exact_plant(cfg)
    r = plant_spectrum(E, 7e4).roots
    w = np.sort(r.imag[r.imag > 0])[:5]
    np.testing.assert_allclose(w, _cantilever(5), rtol=1e-9)
    P = config_mod.build_plant(cfg)
    s = np.array([300.0 + 2000.0j])
    G, _ = E.transfer(s)
    Gm = P.C @ np.linalg.solve(s[0] * np.eye(P.n) - P.A, P.B)
    assert np.abs(G[0] - Gm).max() < 1e-9 * np.abs(G[0]).max()
    res = verify(design(cfg), 80)
    assert res.stable
