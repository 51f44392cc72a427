"""The mixed Galerkin discretizations (plant.discretization: fem, spectral).

Identities to round-off (structure, energy balance, static equilibrium), convergence
orders against the analytic string frequencies (2k - 1) pi c / (2 l) and the PDE's own
spectrum (phsdesign.plant.exact, an independent method), the coordinates (the same
energy weight gives the same closed loop as n_c grows), and the paper's guarantee
across families (a spectral design on a staggered plant and back).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sps
from conftest import ROOT

import phsdesign
from phsdesign.errors import ConfigError
from phsdesign.plant import galerkin, models
from phsdesign.plant import reconstruct as rc
from phsdesign.plant.discretize import discretize as staggered
from phsdesign.plant.quadrature import gauss, lagrange, lagrange_dx, lobatto
from phsdesign.spec import config as config_mod

METHODS = [("spectral", None, "consistent"), ("spectral", None, "lumped"),
           ("fem", 1, "lumped"), ("fem", 2, "lumped"), ("fem", 3, "lumped"),
           ("fem", 2, "consistent")]


def _pdes():
    kv = {"kelvin_voigt": {"shear": lambda z: 1e-6 + 0 * z, "bending": lambda z: 2e-6 + 0 * z},
          "viscous": {"momentum": lambda z: 0.1 + z}}
    cfg = config_mod.load_config(ROOT / "configs" / "general_string.yaml")
    return {"beam": models.timoshenko(),
            "damped tapered beam": models.timoshenko(EI=lambda z: 37.0 * (1 - z), damping=kv),
            "wave": models.wave(),
            "general string": config_mod.build_pde(cfg["plant"])}


def _wave_frequencies(k):
    return (2 * np.arange(1, k + 1) - 1) * np.pi / 2.0  # c = 1, l = 1, fixed-free


def _lowest(P, k):
    ev = np.linalg.eigvals(P.A.toarray() if sps.issparse(P.A) else P.A)
    return np.sort(ev.imag[ev.imag > 1e-6])[:k]


# ------------------------------------------------------------------ quadrature
@pytest.mark.parametrize("n", [2, 3, 7, 30, 120])
def test_quadrature_rules_are_exact(n):
    """Gauss: exact to degree 2n - 1; Lobatto: to 2n - 3 (against int x^k = 2/(k+1))."""
    for (x, w), top in ((gauss(n), 2 * n - 1), (lobatto(n), 2 * n - 3)):
        for k in range(0, min(top, 40) + 1, 2):
            assert abs(w @ x**k - 2.0 / (k + 1)) < 1e-13
        assert abs(w @ x**(top + 1) - 2.0 / (top + 2)) > 1e-10 or n > 25


def test_lagrange_basis_interpolates_and_differentiates():
    """A degree-8 polynomial is reproduced, with its derivative, by the 9-point basis."""
    x = lobatto(9)[0]
    t = np.linspace(-1, 1, 13)
    V, D = lagrange(x, t), lagrange_dx(x, t)
    assert np.allclose(V.sum(axis=1), 1.0, atol=1e-14)
    assert np.allclose(lagrange(x, x), np.eye(9), atol=1e-14)
    f = x**8 - 3 * x**5 + x
    assert np.abs(V @ f - (t**8 - 3 * t**5 + t)).max() < 1e-13
    assert np.abs(D @ f - (8 * t**7 - 15 * t**4 + 1)).max() < 1e-11
    g = gauss(5)[0]
    assert np.abs(lagrange_dx(g, t) @ g**4 - 4 * t**3).max() < 1e-12


# ------------------------------------------------------------------ structure
@pytest.mark.parametrize("method,degree,mass", METHODS)
@pytest.mark.parametrize("which", ["beam", "damped tapered beam", "wave", "general string"])
def test_structure_and_energy_balance(which, method, degree, mass):
    """As assembled (before any symmetrization): J = -J^T and R = R^T >= 0 to round-off,
    Q = I (energy coordinates), and dH/dt = y^T u - e^T R e for random states and
    inputs."""
    pde = _pdes()[which]
    P = galerkin.discretize(pde, 12, method=method, degree=degree, mass=mass,
                            symmetrize=False)
    J, R = P.J, P.R
    nJ, nR = np.abs(J).max(), max(np.abs(R).max(), 1e-300)
    assert np.abs(J + J.T).max() <= 1e-14 * nJ
    assert np.abs(R - R.T).max() <= 1e-14 * nR
    assert np.linalg.eigvalsh(0.5 * (R + R.T)).min() >= -1e-12 * nR
    assert np.array_equal(P.Q, np.eye(P.n)) and np.allclose(P.C, P.B.T)
    rng = np.random.default_rng(1)
    x, u = rng.standard_normal(P.n), rng.standard_normal(P.m)
    dH = x @ P.Q @ (P.A @ x + P.B @ u)
    e = P.Q @ x
    rhs = (P.C @ x) @ u - e @ R @ e
    assert abs(dH - rhs) <= 1e-12 * (abs(dH) + np.abs(P.A @ x).max() * np.abs(x).max())
    if which.startswith("damped"):
        assert np.abs(P.R).max() > 0
    S = galerkin.discretize(pde, 12, method=method, degree=degree, mass=mass)
    assert np.abs(S.J - J).max() <= 1e-14 * nJ  # the symmetrization moves round-off only


def _pde_error(P, w):
    from phsdesign.plant.fidelity import model_error

    return model_error(P, np.atleast_1d(w), rtol=1e-12)[0]


@pytest.mark.parametrize("which,w", [("damped tapered beam", [50.0, 500.0, 2e3]),
                                     ("general string", [0.3, 1.0, 3.0]),
                                     ("wave", [0.3, 1.0, 3.0])])
def test_galerkin_models_against_the_pde(which, w):
    """G(s) of the Galerkin models against the PDE's own transfer matrix (its
    fundamental matrix, phsdesign.plant.exact: an independent route, damping and
    varying coefficients included): spectral to 1e-9 at N = 24, fem of degree 3 with
    an error falling at least 2^5 times when the elements double."""
    pde = _pdes()[which]
    assert _pde_error(galerkin.discretize(pde, 24, "spectral"), w).max() < 1e-9
    e1 = _pde_error(galerkin.discretize(pde, 12, "fem", 3), w).max()
    e2 = _pde_error(galerkin.discretize(pde, 24, "fem", 3), w).max()
    assert e2 < e1 / 2**5 and e2 < 1e-4


def test_general_plant_in_another_variable_order_and_sign():
    """A string written as [momentum, strain] with P1 = -[[0, 1], [1, 0]] is the same
    plant up to the sign convention of its port: its G matches its own PDE."""
    pde = models.general(["p", "q"], ["momentum", "strain"], -np.array([[0, 1], [1, 0]]),
                         np.zeros((2, 2)), np.zeros((2, 2)), [1.0, 2.0], (0.0, 1.0), {"q": "q"})
    for method, degree in (("spectral", None), ("fem", 2)):
        P = galerkin.discretize(pde, 16, method, degree)
        assert _pde_error(P, [0.5, 2.0]).max() < (1e-10 if method == "spectral" else 1e-3)


def test_lumped_fem_is_sparse_and_matches_dense():
    pde = _pdes()["damped tapered beam"]
    D = galerkin.discretize(pde, 30, "fem", 3)
    S = galerkin.discretize(pde, 30, "fem", 3, sparse=True)
    assert S.sparse and not D.sparse
    # banded: each element couples its own functions and the shared end node
    assert S.J.nnz < 0.1 * S.n**2
    assert np.abs(S.J.toarray() - D.J).max() == 0 and np.abs(S.R.toarray() - D.R).max() == 0


def test_inputs_are_boundary_efforts_outputs_boundary_velocities():
    """B^T e for a field of constant velocity v is v at b (the exact boundary velocity),
    and the input enters only the momentum equations (strains see it through J)."""
    pde = models.timoshenko()
    for method, degree in (("spectral", None), ("fem", 2)):
        P = galerkin.discretize(pde, 10, method, degree)
        # momentum z2 = rho v with v = 0.3 z / l (in the space: v(a) = 0), z4 = 0
        x = np.zeros(P.n)
        x[P.block(1)] = P.basis.load(1, lambda z: 0.3 * z / 0.3)
        assert abs((P.C @ x)[0] - 0.3) < 1e-12 and abs((P.C @ x)[1]) < 1e-14
        assert np.all(P.B[P.block(0)] == 0) and np.all(P.B[P.block(2)] == 0)


# ------------------------------------------------------------------ convergence orders
def _order(hs, errs):
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_fem_eigenvalue_order_is_2p_on_the_string(degree):
    """Lowest 3 string frequencies (2k - 1) pi / 2: error ~ h^(2p)."""
    pde = models.wave()
    ref = _wave_frequencies(3)
    Ns = [degree * e for e in (4, 8, 16)] if degree < 3 else [3 * e for e in (3, 6, 12)]
    hs, errs = [], []
    for N in Ns:
        P = galerkin.discretize(pde, N, "fem", degree)
        hs.append(P.h)
        errs.append(np.abs(_lowest(P, 3) - ref).max() / ref[-1])
    assert errs[-1] > 1e-13  # still above round-off: the fit measures the scheme
    assert abs(_order(hs, errs) - 2 * degree) < 0.3


def test_staggered_eigenvalue_order_is_2_on_the_string():
    pde = models.wave()
    ref = _wave_frequencies(3)
    hs, errs = [], []
    for N in (10, 20, 40, 80):
        P = staggered(pde, N)
        hs.append(P.h)
        errs.append(np.abs(_lowest(P, 3) - ref).max() / ref[-1])
    assert abs(_order(hs, errs) - 2.0) < 0.15


def test_spectral_converges_faster_than_any_power():
    """Errors of the lowest 3 string frequencies fall by orders of magnitude each time N
    grows by 4 (a power law h^q would give a fixed ratio), down to round-off."""
    pde = models.wave()
    ref = _wave_frequencies(3)
    errs = [np.abs(_lowest(galerkin.discretize(pde, N, "spectral"), 3) - ref).max() / ref[-1]
            for N in (4, 8, 12)]
    rates = [np.log(errs[i] / errs[i + 1]) / np.log((N + 4) / N)
             for i, N in enumerate((4, 8))]
    assert errs[-1] < 1e-10
    assert rates[1] > rates[0] > 8  # the apparent order grows: faster than any power


@pytest.mark.parametrize("method,degree", [("fem", 2), ("fem", 3), ("spectral", None)])
def test_timoshenko_frequencies_against_the_frequency_equation(method, degree):
    """The beam's lowest 4 frequencies against the classical clamped-free Timoshenko
    frequency equation (cosh/sinh/cos/sin, solved by brentq in tests/test_exact.py):
    fem at order 2p, spectral to 1e-10 at n_c = 80."""
    from test_exact import BEAM, timoshenko_roots

    pde = models.timoshenko(**BEAM)
    ref = timoshenko_roots(4, 3.5e4)
    if method == "spectral":
        got = _lowest(galerkin.discretize(pde, 20, "spectral"), 4)
        assert np.abs(got - ref).max() / ref.max() < 1e-10
        return
    hs, errs = [], []
    for E in (5, 10, 20):
        P = galerkin.discretize(pde, E * degree, "fem", degree)
        hs.append(P.h)
        errs.append(np.abs(_lowest(P, 4) - ref).max() / ref.max())
    assert errs[-1] > 1e-12  # above the reference's own accuracy: the fit measures fem
    assert abs(_order(hs, errs) - 2 * degree) < 0.4


# ------------------------------------------------------------------ reconstruction
@pytest.mark.parametrize("method,degree", [("spectral", None), ("fem", 2), ("fem", 3)])
def test_static_tip_load_is_the_discrete_equilibrium_and_the_cantilever(method, degree):
    """Under a tip force F the projected stresses give A x + B u = 0 to round-off, and
    the exact integrals of the fields give the Timoshenko cantilever's tip deflection
    F L / T + F L^3 / (3 EI) (a polynomial field the basis holds exactly)."""
    pde = models.timoshenko()
    P = galerkin.discretize(pde, 12, method, degree)
    F = 10.0
    x = rc.static_tip_load(P, F)
    r = P.A @ x + P.B @ np.array([F, 0.0])
    assert np.abs(r).max() < 1e-12 * np.abs(P.B * F).max() * np.abs(P.A).max() ** 0 * 1e3
    w = rc.tip_displacement_operator(P) @ x
    assert abs(w - rc.static_tip_deflection(pde, F)) < 1e-13 * abs(w)


def test_fem1_tip_deflection_converges_at_order_2():
    pde = models.timoshenko()
    ref = rc.static_tip_deflection(pde, 10.0)
    hs, errs = [], []
    for N in (8, 16, 32):
        P = galerkin.discretize(pde, N, "fem", 1)
        hs.append(P.h)
        errs.append(abs(rc.tip_displacement_operator(P) @ rc.static_tip_load(P, 10.0) - ref))
    assert abs(_order(hs, errs) - 2.0) < 0.1


def test_displacement_field_of_the_string():
    """w(z) = int_0^z F / T for the string under a tip force: exact at every node."""
    pde = models.wave(T=2.0)
    P = galerkin.discretize(pde, 9, "fem", 3)
    x = rc.static_tip_load(P, 1.0)
    f = rc.fields(P, x)
    z, w = f["displacement"]
    assert np.abs(w - z / 2.0).max() < 1e-15
    assert np.abs(f["force"][1] - 1.0).max() < 1e-13


# ------------------------------------------------------------------ config
def test_config_forms_and_errors():
    r = config_mod.resolve_discretization
    assert r(None) == {"method": "staggered"}
    assert r("spectral") == {"method": "spectral", "mass": "consistent"}
    assert r({"method": "fem"}) == {"method": "fem", "degree": 2, "mass": "lumped"}
    with pytest.raises(ConfigError, match=r"plant\.discretization: .*found 'spectal'.*spectral"):
        r("spectal")
    with pytest.raises(ConfigError, match=r"plant\.discretization\.degree"):
        r({"method": "staggered", "degree": 2})
    with pytest.raises(ConfigError, match=r"plant\.discretization\.mass"):
        r({"method": "fem", "mass": "lump"})
    with pytest.raises(ConfigError, match=r"plant\.discretization\.degree"):
        r({"method": "fem", "degree": 0})


def test_paper_config_stays_staggered(beam1):
    """The paper's configs resolve to its own scheme, and build_plant dispatches the
    default to the staggered grid itself (the same matrices, bit for bit). The paper's
    figures are checked against its stated settings in test_paper.py."""
    assert beam1.config["plant"]["discretization"] == {"method": "staggered"}
    P = staggered(beam1.plant.pde, 20)
    assert np.array_equal(beam1.plant.J, P.J) and np.array_equal(beam1.plant.Q, P.Q)
    assert beam1.plant.basis is None and beam1.plant.method == "staggered"


# ------------------------------------------------------------------ coordinates
@pytest.mark.parametrize("disc", ["staggered", "spectral", "{method: fem, degree: 2}"])
def test_same_energy_weight_same_closed_loop(disc):
    """Q_LQR = {energy: w} means w Q (2 w H) in every discretization: the lowest
    closed-loop eigenvalues of A - B K converge as n_c grows, and for the Galerkin
    models (Q = I) the plain scalar weight is the same weight."""
    cfg = phsdesign.load_config(ROOT / "configs" / "wave.yaml",
                                [f"plant.discretization={disc}",
                                 "design.lqr.Q={energy: 2.0}"])
    from phsdesign.synthesis.pipeline import state_feedback

    lows = []
    for n in (24, 48, 96):
        P = config_mod.build_plant(cfg, n)
        K = state_feedback(cfg, P)
        ev = np.linalg.eigvals(P.A - P.B @ K)
        ev = ev[ev.imag > 0]
        lows.append(ev[np.argsort(np.abs(ev))][:4])
        if P.basis is not None:
            scalar = config_mod.apply_overrides(cfg, ["design.lqr.Q=2.0"])
            assert np.allclose(state_feedback(scalar, P), K, rtol=1e-12, atol=1e-14)
    d1 = np.abs(lows[1] - lows[0]).max() / np.abs(lows[2]).max()
    d2 = np.abs(lows[2] - lows[1]).max() / np.abs(lows[2]).max()
    assert d2 < 0.5 * d1 or d2 < 1e-9
    assert d2 < {"staggered": 1e-2, "spectral": 1e-8}.get(disc, 1e-3)
    assert np.all(lows[2].real < -1e-3)  # the weight damps the low modes


# ------------------------------------------------------------------ designs and targets
@pytest.fixture(scope="module")
def spectral_beam():
    cfg = phsdesign.load_config(ROOT / "configs" / "beam.yaml",
                                ["plant.discretization=spectral", "design.R_c=5000"])
    return phsdesign.design(cfg)


def test_spectral_beam_design_model_is_within_1e6_of_the_pde(spectral_beam):
    """The issue's target: at n_c = 80 the spectral model's G is within 1e-6 of the PDE
    up to 1e5 rad/s (PDE transfer matrix: phsdesign.plant.exact)."""
    from phsdesign.plant.fidelity import model_error

    w = np.geomspace(90.0, 1e5, 120)
    err, est = model_error(spectral_beam.plant, w)
    assert err.max() < 1e-6 and est.max() < 1e-8
    v = spectral_beam.diagnostics["model_validity"]
    assert v["valid_up_to"]["1e-06"] >= 1e5 and v["valid_up_to"]["0.01"] >= 1e5
    assert spectral_beam.diagnostics["discretization"]["coordinates"] == "energy (Q = I)"


def test_staggered_model_validity_is_reported_as_nowhere(beam1):
    """The paper's grid at n_c = 80 is 2.4 % off at low frequency (the torque channel at
    b - h/2): its 1 % band is empty, and design says so."""
    v = beam1.diagnostics["model_validity"]
    assert v["valid_up_to"]["0.01"] is None and 0.01 < v["max_error"]


def test_cross_family_verification(beam1, spectral_beam):
    """The SPR guarantee holds for any passive plant: a spectral design on a staggered
    plant and the paper's staggered design on a spectral plant are both stable, with
    the certificate."""
    from phsdesign.analysis.verify import verify

    a = verify(spectral_beam, 200, overrides=["plant.discretization=staggered"],
               with_passivity=False)
    b = verify(beam1, 200, overrides=["plant.discretization=spectral"],
               with_passivity=False)
    for r in (a, b):
        assert r.stable and r.loop.certificate["holds"]
    assert a.loop.max_real < 0 and b.loop.max_real < 0


def test_pde_loop_poles_match_the_spectral_design_loop(spectral_beam):
    """What the designer sees is what the beam does: the 8 lowest closed-loop poles of
    the PDE (its own characteristic function with the controller) within 1e-6 of the
    spectral design loop's."""
    from phsdesign.analysis.exact import design_loop_distance
    from phsdesign.analysis.loop import closed_loop
    from phsdesign.analysis.pde_spectrum import closed_loop_poles
    from phsdesign.plant.exact import ExactPlant

    ctrl = spectral_beam.controller()
    P = ExactPlant(spectral_beam.plant.pde)
    seeds = np.linalg.eigvals(closed_loop(spectral_beam.plant, ctrl)[0])
    cl = closed_loop_poles(P, ctrl, 4e4, seeds[np.abs(seeds.imag) < 6e4])
    assert cl.certified
    d = design_loop_distance(cl.roots, spectral_beam.plant, ctrl)
    assert d["modes"] == 8 and d["max_relative_distance"] < 1e-6


def test_sizes_and_overrides_of_the_family():
    """Every size is checked against the fem degree where it is built, naming its key
    (a design verified on another family keeps its own sizes); an override below a
    discretization given by name keeps the name as the method; the spectral model's h
    is (b - a) / N (so that orders fitted against h see N)."""
    from phsdesign.analysis.simulate import plant_for, scenario
    from phsdesign.analysis.verify import check_size

    beam = ROOT / "configs" / "beam.yaml"
    fem3 = phsdesign.load_config(beam, ["plant.discretization={method: fem, degree: 3}"])
    with pytest.raises(ConfigError, match=r"^plant\.n_c: expected a multiple of 12"):
        config_mod.build_plant(fem3)
    with pytest.raises(ConfigError, match=r"^verify\.n_c: expected a multiple of 12"):
        check_size(fem3, fem3["verify"]["n_c"], "verify.n_c")
    with pytest.raises(ConfigError, match=r"^--nc: expected a multiple of 12.*use 84"):
        check_size(fem3, 80, "--nc")
    with pytest.raises(ConfigError, match=r"simulate\.plant_n_c \(--nc\): expected a "
                       r"multiple of 12"):
        plant_for(fem3, scenario(fem3))
    assert check_size(fem3, 96, "--nc") == 96
    cfg = phsdesign.load_config(ROOT / "configs" / "beam_spectral.yaml",
                                ["plant.discretization.mass=lumped"])
    assert cfg["plant"]["discretization"] == {"method": "spectral", "mass": "lumped"}
    assert galerkin.discretize(models.wave(), 10, "spectral").h == pytest.approx(0.1)


def test_exact_refined_sizes_fit_the_family():
    from phsdesign.analysis.exact import REFINED, refined_sizes

    fem2 = phsdesign.load_config(ROOT / "configs" / "beam.yaml",
                                 ["plant.discretization={method: fem, degree: 2}"])
    assert refined_sizes(fem2, REFINED) == [104, 200, 400]
    assert refined_sizes(phsdesign.load_config(ROOT / "configs" / "beam.yaml"),
                         REFINED) == list(REFINED)


def test_dense_families_are_estimated_dense(spectral_beam):
    """verify's estimate of a spectral (dense) plant counts its assembly and its dense
    loop: 40000 states are refused at once instead of running for hours, while the
    banded staggered plant of the same size is not."""
    from phsdesign import limits
    from phsdesign.analysis.verify import estimate

    ctrl = spectral_beam.controller()
    dense = estimate(ctrl, [40000], cfg=spectral_beam.config)
    banded = estimate(ctrl, [40000], cfg=phsdesign.load_config(ROOT / "configs" / "beam.yaml"))
    assert dense.seconds > limits.max_seconds() > banded.seconds
