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


# A body beside force or torque ports (a payload at the tip of an arm driven at its hub)
# is merged into the end's C1 functions (hermite.merged_bodies): no state of its own.
# References: the displacement-form frequency equations with the body's inertia terms.
TIP_BODY = {"mass": 0.05, "inertia": 2.0e-6}
MERGED = [
    ({"left": ["force", "torque"], "right": {"condition": "free", "body": TIP_BODY}},
     "free", TIP_BODY),
    ({"left": {"condition": "pinned", "ports": ["torque"]},
      "right": {"condition": "free", "body": TIP_BODY}}, "pinned", TIP_BODY),
    # a point mass at the tip (no rotary inertia) beside a torque at the same tip
    ({"left": "clamped", "right": {"ports": ["force", "torque"], "body": {"mass": 0.3}}},
     "clamped", {"mass": 0.3}),
    ({"left": {"condition": "free", "body": {"mass": 0.05}}, "right": ["force", "torque"]},
     {"mass": 0.05}, "free"),
    ({"left": {"condition": "pinned", "body": {"inertia": 2.0e-4}}, "right": ["force"]},
     {"inertia": 2.0e-4, "w": 0}, "free"),
]


@pytest.mark.parametrize("bnd, rl, rr", MERGED, ids=["root-driven", "hub-torque-arm",
                                                     "tip-mass-torque", "load-left",
                                                     "hub-inertia"])
def test_bodies_beside_force_or_torque_ports_are_merged(bnd, rl, rr):
    """Spectral: the frequencies with the bodies' inertia to round-off and the rigid
    modes, with no body states; fem of degree 2: order 4 (2p)."""
    P = _plant(80, boundary=bnd)
    w, zeros = _freqs(P)
    exact = ref.timoshenko_frequencies(rl, rr, 6, T=np.inf, rho=RHO, EI=EI, I_rho=0.0, L=L)
    np.testing.assert_allclose(w, exact, rtol=1e-10)
    assert zeros == ref.rigid_modes(rl, rr)
    assert P.basis.scheme == "A" and P.body_states.stop == P.body_states.start
    assert len(P.basis.merged_bodies) == sum(
        len(e["body"]) for e in bnd.values() if isinstance(e, dict) and "body" in e)
    errs = [np.abs(_freqs(_plant(n, {"method": "fem", "degree": 2}, bnd))[0] / exact
                   - 1).max() for n in (40, 80)]
    assert 3.4 < np.log2(errs[0] / errs[1]) < 4.6, errs


@pytest.mark.parametrize("disc", ["spectral", {"method": "fem", "degree": 2}])
def test_a_merged_tip_bodys_momenta_and_energy(disc):
    """Free-free, driven at a, a body (m, J) at b: the linear momentum int z1 + m w_t(b)
    and the angular momentum about b, int (z - b) z1 + J w_zt(b), rise at the rates of
    test_ports_physical_signs and are conserved without input; a rigid translation and
    a rigid rotation about a hold the body's m v^2 / 2 and (m L^2 + J) W^2 / 2, and the
    outputs are the root's velocities."""
    m, J = TIP_BODY["mass"], TIP_BODY["inertia"]
    P = _plant(40, disc, MERGED[0][0])
    bL = np.array([L])
    v_b = np.zeros(P.n)
    w_b = np.zeros(P.n)
    v_b[P.block(0)] = P.basis.end_value(0, "right", derivative=0, L=1.0 / RHO)
    w_b[P.block(0)] = P.basis.end_value(0, "right", derivative=1, L=1.0 / RHO)
    mom, ang = np.zeros(P.n), np.zeros(P.n)
    mom[P.block(0)] = P.basis.integral(0, bL)[0]
    ang[P.block(0)] = -P.basis.integral(0, bL, order=2)[0]
    mom, ang = mom + m * v_b, ang + J * w_b
    want = {"force": (1.0, -L), "torque": (0.0, 1.0)}
    for j, name in enumerate(P.input_names):
        for row, w in zip((mom, ang), want[name], strict=True):
            assert abs(row @ P.B[:, j] - w) < 1e-10 * (abs(w) + np.abs(row).max()
                                                        * np.abs(P.B[:, j]).max()), name
    scale = np.abs(P.A).max()
    assert np.abs(mom @ P.A).max() < 1e-10 * scale * np.abs(mom).max()
    assert np.abs(ang @ P.A).max() < 1e-10 * scale * np.abs(ang).max()
    # rigid motions: the velocity field e1 = v + W z (linear: in the C1 space), z2 = 0
    z = np.linspace(0.0, L, 200)
    rows = P.basis.values(0, z) / RHO      # co-energy e1 = z1 / rho at z
    for v, W, H in [(1.3, 0.0, 0.5 * (RHO * L + m) * 1.3**2),
                    (0.0, 2.0, 0.5 * (RHO * L**3 / 3 + m * L**2 + J) * 2.0**2)]:
        x = np.zeros(P.n)
        x[P.block(0)] = np.linalg.lstsq(rows, v + W * z, rcond=None)[0]
        np.testing.assert_allclose(rows @ x[P.block(0)], v + W * z, rtol=0, atol=1e-11)
        assert P.energy(x) == pytest.approx(H, rel=1e-11)
        np.testing.assert_allclose(P.C @ x, [v, W], rtol=0, atol=1e-11)


@pytest.mark.parametrize("left", [{"condition": "free", "body": {"mass": 0.05}},
                                  {"condition": "free", "ports": ["force"],
                                   "body": {"mass": 0.05}}], ids=["load", "load-port"])
def test_a_merged_left_body_moves_with_the_beam(left):
    """simulate's left-end motion (reconstruct.left_motion) of a merged body at a: in a
    rigid translation at v and rotation at W about a the end moves at v, turns at W,
    and no input enters its rate (a port on the body is a force, not a velocity)."""
    P = _plant(40, "spectral", {"left": left, "right": ["force", "torque"]})
    assert P.basis.merged_bodies == (("left", 0),)
    z = np.linspace(0.0, L, 200)
    rows = P.basis.values(0, z) / RHO
    motion = {mo["name"]: mo for mo in rc.left_motion(P)}   # a is free: w and phi move
    assert sorted(motion) == ["phi", "w"]
    for v, W in [(1.3, 0.0), (0.0, 2.0)]:
        x = np.zeros(P.n)
        x[P.block(0)] = np.linalg.lstsq(rows, v + W * z, rcond=None)[0]
        for name, rate in (("w", v), ("phi", W)):
            assert motion[name]["x"] @ x == pytest.approx(rate, abs=1e-10)
            assert not motion[name]["u"].any()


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
    ({"left": ["velocity"], "right": ["force"]},
     ("a force port at the right end", "a velocity port at the left end")),
    # a body beside both kinds: still refused, named by its ports
    ({"left": {"condition": "clamped", "body": {"mass": 0.3}},
      "right": ["force", "angular_velocity"]},
     ("a force port at the right end", "an angular_velocity port at the right end")),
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
