"""Issue 20, item 3: piecewise coefficients, element boundaries on the breaks, no loss
of order at a material interface.

Reference: the two-segment string (fixed at 0, free at 1, T = 1, rho = 1 on [0, 1/2)
and 4 on [1/2, 1]) solved by hand: w = sin(w z) on the first segment, continuity of w
and T w' at 1/2 and T w'(1) = 0 give tan(w / 2) tan(w) = 1/2.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from phsdesign.errors import ConfigError
from phsdesign.spec import config as config_mod

STEP = {"piecewise": {"breaks": [0.5], "values": [1, 4]}}


def _reference(k=4):
    def f(w):
        return np.sin(w / 2) * np.sin(w) - 0.5 * np.cos(w / 2) * np.cos(w)

    ws = np.linspace(1e-3, 3 * k, 4000 * k)
    v = f(ws)
    roots = [brentq(f, ws[i], ws[i + 1]) for i in range(len(ws) - 1) if v[i] * v[i + 1] < 0]
    return np.array(roots[:k])


def _freqs(disc, n_c, rho=STEP, k=4):
    cfg = config_mod.resolve({"plant": {"model": "wave", "n_c": n_c, "discretization": disc,
                                        "parameters": {"rho": rho}}})
    P = config_mod.build_plant(cfg)
    ev = np.linalg.eigvals(P.A)
    return np.sort(ev.imag[ev.imag > 1e-8])[:k], P


def test_breaks_are_element_boundaries():
    _, P = _freqs({"method": "fem", "degree": 2}, 40)
    assert 0.5 in P.basis.edges
    # the slow segment (c = 1/2, twice the travel time) gets the finer elements: 6 of
    # 10 (one each, then the other 8 by travel time, 2.67 and 5.33, rounded)
    assert np.sum(P.basis.edges > 0.5) == 6 and np.sum(P.basis.edges[1:] <= 0.5) == 4
    _, P = _freqs("spectral", 40)
    np.testing.assert_array_equal(P.basis.edges, [0.0, 0.5, 1.0])
    assert P.basis.degree == 10               # one element of degree N / 2 per segment


@pytest.mark.parametrize("degree, sizes, order", [(1, (80, 160, 320), 2),
                                                   (2, (40, 80, 160), 4)])
def test_interface_costs_no_order(degree, sizes, order):
    """fem of degree p converges at its full order 2p on the two-material string, as on
    a uniform one: the error falls by about 2^(2p) per doubling."""
    ref = _reference()
    errs = [np.abs(_freqs({"method": "fem", "degree": degree}, n)[0] / ref - 1).max()
            for n in sizes]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > order - 0.3), rates


def test_spectral_per_segment_is_spectrally_accurate():
    ref = _reference()
    w, _ = _freqs("spectral", 80)
    np.testing.assert_allclose(w, ref, rtol=1e-12)


def test_smoothed_step_tends_to_the_piecewise_one():
    """rho = 1 + 3 (1 + tanh((z - 1/2) / d)) / 2 tends to the piecewise string as d -> 0."""
    ref = _reference(3)
    gaps = []
    for d in (0.02, 0.01, 0.005):
        rho = f"1 + 1.5*(1 + tanh((z - 0.5)/{d}))"
        w, _ = _freqs({"method": "fem", "degree": 4}, 800, rho=rho, k=3)
        gaps.append(np.abs(w / ref - 1).max())
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[1] / gaps[2] > 1.5


def test_piecewise_expressions_and_the_resolved_form():
    cfg = config_mod.resolve({"plant": {"model": "wave", "discretization": "fem",
                                        "parameters": {"T": {"piecewise": {
                                            "breaks": [0.3, 0.6],
                                            "values": [1, "1 + z", 2]}}}}})
    T = cfg["plant"]["parameters"]["T"]
    assert T == {"piecewise": {"breaks": [0.3, 0.6], "values": [1.0, "1 + z", 2.0]}}
    again = config_mod.resolve(config_mod.safe_load(config_mod.dump_yaml(cfg)))
    assert again == cfg
    f = config_mod.parameter_function(T, "T")
    np.testing.assert_allclose(f(np.array([0.1, 0.45, 0.7])), [1.0, 1.45, 2.0])


@pytest.mark.parametrize("value, key, fragment", [
    ({"piecewise": {"breaks": [1.5], "values": [1, 2]}}, "plant.parameters.rho.piecewise"
     ".breaks", "inside the domain"),
    ({"piecewise": {"breaks": [0.5], "values": [1]}}, "plant.parameters.rho.piecewise"
     ".values", "2 values"),
    ({"piecewise": {"breaks": [0.6, 0.4], "values": [1, 2, 3]}},
     "plant.parameters.rho.piecewise.breaks", "increasing"),
    ({"piecewise": {"breaks": [0.5], "values": [1, -2]}}, "plant.parameters.rho",
     "positive"),
    ({"piecewise": {"breaks": [0.5], "values": [1, "zz"]}},
     "plant.parameters.rho.piecewise.values[1]", "zz"),
    ({"piecewise": {"breaks": [0.5], "values": [1, 2]}, "smooth": 1},
     "plant.parameters.rho", "smooth"),
])
def test_bad_piecewise_names_its_key(value, key, fragment):
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": {"model": "wave", "parameters": {"rho": value}}})
    msg = str(exc.value)
    assert msg.startswith(key) and fragment in msg, msg


def test_general_class_names_the_key_the_user_wrote():
    """An invalid L entry names plant.L[i], not an internal parameter name."""
    plant = {"model": "general", "variables": ["q", "p"], "kinds": ["strain", "momentum"],
             "P1": [[0, 1], [1, 0]], "P0": [[0, 0], [0, 0]], "G0": [[0, 0], [0, 0]],
             "L": [1.0, "-1 + 0*z"], "boundary": {"left": "fixed", "right": ["q"]},
             "n_c": 20}
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": plant})
    assert str(exc.value).startswith("plant.L[1]")


def test_spectral_needs_a_size_per_segment():
    with pytest.raises(ConfigError) as exc:
        _freqs("spectral", 2 * 15)             # 15 functions, 2 segments
    assert str(exc.value).startswith("plant.n_c") and "2 segments" in str(exc.value)


def test_robust_scales_each_segment():
    from phsdesign.analysis import robust as R

    cfg = config_mod.resolve({"plant": {"model": "wave", "discretization": "fem",
                                        "parameters": {"rho": STEP}}})
    s = R.draw(cfg, R.RobustSpec(samples=2, spread=0.3), 0)
    f = s["factors"]["rho"]
    rho = config_mod.parameter_function(R.sample_config(cfg, s)["plant"]["parameters"]["rho"],
                                        "rho")
    np.testing.assert_allclose(rho(np.array([0.25, 0.75])), [f, 4 * f], rtol=1e-12)
    for profile in ("smooth",):
        s = R.draw(cfg, R.RobustSpec(samples=2, spread=0.3, profile=profile), 1)
        pde = config_mod.build_pde(R.sample_config(cfg, s)["plant"])
        assert pde.breaks == (0.5,)


def test_exact_integrates_segment_by_segment():
    """The exact plant of the two-material string: each segment constant, propagated
    exactly, so its eigenfrequencies are the transfer-matrix roots to round-off; with a
    varying segment (a taper on one side) it agrees with the spectral model per segment
    (converged: 80 and 160 states agree to 1e-12)."""
    from phsdesign.analysis.exact import plant_spectrum
    from phsdesign.plant.exact import exact_plant

    cfg = config_mod.resolve({"plant": {"model": "wave", "discretization": "fem", "n_c": 40,
                                        "parameters": {"rho": STEP}}})
    E = exact_plant(cfg)
    assert E.constant and len(E._pieces) == 2
    r = plant_spectrum(E, 8.0).roots
    np.testing.assert_allclose(np.sort(r.imag[r.imag > 0])[:4], _reference(), rtol=1e-10)

    taper = {"piecewise": {"breaks": [0.5], "values": [1, "4*(1 + z)"]}}
    cfg = config_mod.resolve({"plant": {"model": "wave", "discretization": "spectral",
                                        "n_c": 160, "parameters": {"rho": taper}}})
    E = exact_plant(cfg)
    assert not E.constant
    z = plant_spectrum(E, 8.0)
    order = np.argsort(z.roots.imag)
    up = z.roots.imag[order] > 0
    w_exact = z.roots.imag[order][up][:3]
    est = z.error_estimate[order][up][:3]
    w80, _ = _freqs("spectral", 80, rho=taper, k=3)
    w160, _ = _freqs("spectral", 160, rho=taper, k=3)
    np.testing.assert_allclose(w80, w160, rtol=1e-12)
    # each root within its own error estimate (Magnus-Richardson on the tapered piece)
    assert np.all(np.abs(w_exact - w160) <= est + 1e-12 * w160)
    assert np.all(est <= 1e-7 * w160)


def test_refined_sizes_suit_one_element_per_segment():
    from phsdesign.analysis.exact import refined_sizes

    cfg = config_mod.load_config("configs/beam_two_materials.yaml")
    sizes = refined_sizes(cfg)
    assert all(n % 8 == 0 for n in sizes) and sizes[0] >= 100    # 4 variables x 2
    for n in sizes[:1]:
        assert config_mod.build_plant(cfg, n).basis.edges.tolist() == [0.0, 0.15, 0.3]


def test_two_material_string_design_is_stable_when_refined():
    """The spectral element per segment (lumped fem has top modes trapped in the fast
    segment, numerically uncontrollable from b: Assump:A_BK then fails by PBH)."""
    from phsdesign.analysis.verify import verify
    from phsdesign.synthesis.pipeline import design

    cfg = config_mod.resolve({"plant": {"model": "wave", "n_c": 40,
                                        "discretization": "spectral",
                                        "parameters": {"rho": STEP}},
                              "design": {"lqr": {"Q": 1.0, "R": 1.0}, "R_c": "auto"}})
    assert verify(design(cfg), 200).stable
