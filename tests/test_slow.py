"""Large cases behind `-m slow` (`make test-all`): the scales the benchmarks time."""

import numpy as np
import pytest
from conftest import ROOT

import phsdesign
from phsdesign.analysis import verify as V
from phsdesign.synthesis.pipeline import check_rc

BEAM = ROOT / "configs" / "beam.yaml"


@pytest.mark.slow
def test_design_320_auto_alpha_is_admissible_and_stable_on_800():
    """At n_c = 320 alpha = 10 is far out of range; R_c: auto finds one, the three
    acceptance checks of Prop:Main hold there, and the loop is stable on n = 800."""
    cfg = phsdesign.load_config(BEAM, ["plant.n_c=320", "design.R_c=auto"])
    d = phsdesign.design(cfg)
    assert d.alpha < d.diagnostics["admissible_alpha_below"]
    P = d.plant
    A_K = P.A - P.B @ d.K
    C_K = -(d.K.T @ P.C + P.C.T @ d.K)
    assert check_rc(A_K, C_K, d.alpha).admissible
    assert np.linalg.eigvalsh(d.ph.Qc)[0] > 0
    assert d.diagnostics["matching_errors"]["Rc"] < 1e-6  # Q_c solves (AREFinal)
    r = V.verify(d, 800)
    assert r.stable and r.loop.certificate["holds"]
    # the passivity test of the realization agrees with the structure (Rc > 0, Qc > 0)
    assert r.passivity.strictly_positive_real and not r.passivity.crossings


@pytest.mark.slow
def test_sparse_route_at_20000_states():
    """N = 20000: the certificate holds to round-off and the SPR loop is not unstable,
    while the LQG baseline is unstable far above its error bounds."""
    d = phsdesign.design(phsdesign.load_config(BEAM))
    r = V.verify(d, 20000, baseline="lqg")
    assert r.loop.certificate["holds"]
    assert r.loop.certificate["relative_residual"] < 1e-12
    assert r.verdict.startswith("stable")
    assert r.baseline.verdict == "unstable"
    assert r.baseline.max_real > 1e3 * r.baseline.noise_floor


@pytest.mark.slow
def test_lumped_fem_plant_takes_the_sparse_route_at_20000_states():
    """A fem design (degree 5, lumped mass) verified on its own family at N = 20000: the
    plant is assembled sparse (banded J, R; Q = I), the certificate holds to round-off
    and proves the loop stable, as for the staggered grid."""
    d = phsdesign.design(phsdesign.load_config(
        BEAM, ["plant.discretization={method: fem, degree: 5}", "design.R_c=auto"]))
    r = V.verify(d, 20000, with_passivity=False)
    assert r.loop.spectrum.method == "sparse"
    assert r.loop.certificate["holds"] and r.loop.certificate["relative_residual"] < 1e-12
    assert r.stable
