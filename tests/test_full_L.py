"""Issue 20, item 2: a full L(z) in the general class.

References: two strings coupled through L = [[1, 1/2], [1/2, 1]] in their strains,
fixed at 0 and force-driven at 1 (free at u = 0): in the eigenvectors of the strain
block (eigenvalues 1/2 and 3/2) they decouple into two strings of tension lambda, with
eigenfrequencies (2j - 1) pi sqrt(lambda) / 2. The same plant written in those modal
variables (a diagonal L) must give the same transfer matrix up to the port rotation,
and the same closed loop with the rotated controller.
"""

from __future__ import annotations

import numpy as np
import pytest

from phsdesign.errors import ConfigError
from phsdesign.spec import config as config_mod

V = np.array([[1.0, 1.0], [-1.0, 1.0]]) / np.sqrt(2)   # L_strain = V diag(1/2, 3/2) V^T


def _plant(L, disc="spectral", n_c=80):
    return {"model": "general", "variables": ["q1", "q2", "p1", "p2"],
            "kinds": ["strain", "strain", "momentum", "momentum"],
            "P1": [[0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]],
            "P0": [[0] * 4] * 4, "G0": [[0] * 4] * 4, "L": L,
            "boundary": {"left": "fixed", "right": ["q1", "q2"]}, "n_c": n_c,
            "discretization": disc}


FULL = [[1, 0.5, 0, 0], [0.5, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]


def _reference(k=6):
    w = [(2 * j - 1) * np.pi / 2 * np.sqrt(lam) for lam in (0.5, 1.5) for j in range(1, 6)]
    return np.sort(w)[:k]


def _freqs(P, k=6):
    ev = np.linalg.eigvals(P.A)
    return np.sort(ev.imag[ev.imag > 1e-8])[:k]


def test_two_coupled_strings_against_the_modal_frequencies():
    P = config_mod.build_plant(config_mod.resolve({"plant": _plant(FULL)}))
    np.testing.assert_allclose(_freqs(P), _reference(), rtol=1e-12)
    assert P.structure_errors()["J_skew"] < 1e-14


def test_exact_plant_with_a_full_L():
    from phsdesign.analysis.exact import plant_spectrum
    from phsdesign.plant.exact import exact_plant

    E = exact_plant(config_mod.resolve({"plant": _plant(FULL)}))
    r = plant_spectrum(E, 10.0).roots
    np.testing.assert_allclose(np.sort(r.imag[r.imag > 0])[:6], _reference(), rtol=1e-10)


@pytest.mark.parametrize("disc", ["spectral", {"method": "fem", "degree": 2}])
def test_congruent_diagonal_plant_gives_the_same_loop(disc):
    """The plant in modal variables (q' = V^T q, p' = V^T p: P1 unchanged, L diagonal)
    has G' = V^T G V; a controller designed on the full-L plant, its ports rotated
    (B_c V, V^T C_c), closes the same loop with it: equal closed-loop spectra."""
    from phsdesign.synthesis.pipeline import design

    full = config_mod.resolve({"plant": _plant(FULL, disc, 40),
                               "design": {"lqr": {"Q": 1.0, "R": 1.0}, "R_c": "auto"}})
    diag = config_mod.resolve({"plant": _plant([0.5, 1.5, 1, 1], disc, 40)})
    Pf, Pd = config_mod.build_plant(full), config_mod.build_plant(diag)
    for s in (0.3 + 2.0j, 1.0 + 7.5j):
        Gf = Pf.C @ np.linalg.solve(s * np.eye(Pf.n) - Pf.A, Pf.B)
        Gd = Pd.C @ np.linalg.solve(s * np.eye(Pd.n) - Pd.A, Pd.B)
        np.testing.assert_allclose(V.T @ Gf @ V, Gd, rtol=1e-10, atol=1e-12)
    c = design(full).controller()
    assert not np.any(c.Dc)

    def loop(P, Cc, By):
        """u = -C_c x_c, x_c' = A_c x_c + B_y y."""
        return np.block([[P.A, -P.B @ Cc], [By @ P.C, c.Ac]])

    lf = np.sort_complex(np.linalg.eigvals(loop(Pf, c.Cc, c.By)))
    ld = np.sort_complex(np.linalg.eigvals(loop(Pd, V.T @ c.Cc, c.By @ V)))
    scale = np.abs(lf).max()
    assert np.abs(lf - ld).max() < 1e-9 * scale


def test_full_L_errors_name_the_entry():
    bad = [[1, 0.5, 0, 0], [0.4, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": _plant(bad)})
    assert str(exc.value).startswith("plant.L[1][0]")
    indefinite = [[1, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": _plant(indefinite)})
    assert str(exc.value).startswith("plant.L:") and "positive definite" in str(exc.value)
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": _plant(FULL, "staggered")})
    assert str(exc.value).startswith("plant.L:")


def test_robust_keeps_L_positive_definite():
    from phsdesign.analysis import robust as R

    cfg = config_mod.resolve({"plant": _plant(FULL)})
    w0 = _freqs(config_mod.build_plant(cfg))
    for profile in ("constant", "smooth"):
        s = R.draw(cfg, R.RobustSpec(samples=2, spread=0.5, profile=profile), 1)
        scfg = R.sample_config(cfg, s)   # resolving checks symmetry and definiteness
        L = scfg["plant"]["L"]
        assert L[0][1] != FULL[0][1] and L[0][1] == L[1][0]
        assert not np.allclose(_freqs(config_mod.build_plant(scfg)), w0, rtol=1e-3)


def _coupling_plant(disc="spectral", n_c=80, boundary=None):
    A = np.array([[1.0, 0.5], [0.3, 1.0]])     # q1 couples with p1 and p2
    P1 = np.zeros((4, 4))
    P1[:2, 2:], P1[2:, :2] = A, A.T
    return {"model": "general", "variables": ["q1", "q2", "p1", "p2"],
            "kinds": ["strain", "strain", "momentum", "momentum"], "P1": P1.tolist(),
            "P0": [[0] * 4] * 4, "G0": [[0] * 4] * 4, "L": [1, 1, 1, 1],
            "boundary": boundary or {"left": "fixed", "right": ["q1", "q2"]},
            "n_c": n_c, "discretization": disc}, P1


def test_a_P1_coupling_several_momenta():
    """The PDE as written (not transformed): e' = s P1^-1 e (L = I), e_m(0) = 0 (fixed),
    e_s(1) = 0 (free at u = 0); det of the strain rows of exp(s P1^-1) on the strain
    columns vanishes at the eigenfrequencies. The model (discretized in the variables
    that pair each strain with one flow) and exact agree with it."""
    import scipy.linalg as sla
    from scipy.optimize import brentq

    from phsdesign.analysis.exact import plant_spectrum
    from phsdesign.plant.exact import exact_plant

    plant, P1 = _coupling_plant()
    Pi = np.linalg.inv(P1)

    def chi(w):
        return np.linalg.det(sla.expm(1j * w * Pi)[:2, :2]).real

    ws = np.linspace(0.05, 8, 4000)
    v = [chi(x) for x in ws]
    ref = np.array([brentq(chi, ws[i], ws[i + 1]) for i in range(len(ws) - 1)
                    if v[i] * v[i + 1] < 0])[:6]
    cfg = config_mod.resolve({"plant": plant})
    assert config_mod.plant_ports(cfg["plant"]) == ["q1", "q2"]
    P = config_mod.build_plant(cfg)
    np.testing.assert_allclose(_freqs(P), ref, rtol=1e-10)
    r = plant_spectrum(exact_plant(cfg), 8.0).roots
    np.testing.assert_allclose(np.sort(r.imag[r.imag > 0])[:6], ref, rtol=1e-10)


def test_holding_one_of_two_coupled_variables_is_refused():
    """With L coupling p1 and p2, holding p1 alone at an end would set z_p1 = 0, not its
    co-energy: refused, naming the end (holding both is exact: test above)."""
    L = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0.4], [0, 0, 0.4, 1]]
    plant = _plant(L)
    plant["boundary"] = {"left": {"zero": ["p1"]}, "right": ["q1", "q2"]}
    cfg = config_mod.resolve({"plant": plant})
    with pytest.raises(ConfigError) as exc:
        config_mod.build_plant(cfg)
    assert str(exc.value).startswith("plant.boundary.left")


def test_coupling_P1_refusals_name_their_key():
    plant, _ = _coupling_plant(disc="staggered")
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": plant})
    assert str(exc.value).startswith("plant.P1")
    plant, _ = _coupling_plant(boundary={"left": {"zero": ["p1"]}, "right": ["q1", "q2"]})
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": plant})
    assert str(exc.value).startswith("plant.boundary.left.zero") and "q1_flow" in str(exc.value)
    plant, _ = _coupling_plant()
    plant["P1"][0][1] = plant["P1"][1][0] = 1.0          # strain-strain coupling
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": plant})
    assert str(exc.value).startswith("plant.P1")
