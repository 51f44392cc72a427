"""`phsdesign verify`: the closed loop on refined plants, its certificate, the baseline.

What is checked, and against what:
- the paper's two beam designs on the n = 200 plant (Figures EigenvaluesAllAREDesign1/2 (b)):
  stable, with the certificate A_cl^T P + P A_cl = -D holding to round-off and the
  power balance of the interconnection exact to round-off;
- the eigenvalue noise floor against an independent route (the same spectrum computed in
  energy coordinates, a different similarity of A_cl): the two agree within the bounds;
- the spillover effect (paper Example 1 and Section 4): the LQG baseline (same K, L from
  the dual LQR, whose L agrees with python-control's) is stable on the design model and
  unstable on refined plants, by many orders of magnitude above its noise floor;
- the sparse route (N = 20000 scale) against the dense one on sizes both can do: the same
  plant matrices entry by entry, the same certificate, the same band eigenvalues;
- the certificate identity for random refined sizes (hypothesis);
- the file contract, the exit statuses (0 stable, 1 unstable, 2 bad input) and one-line
  errors.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image
from threadpoolctl import threadpool_limits
from typer.testing import CliRunner

import phsdesign
from phsdesign import files as io
from phsdesign.analysis import certificate, spectrum
from phsdesign.analysis import verify as V
from phsdesign.analysis.loop import closed_loop
from phsdesign.cli import app
from phsdesign.controller import Controller
from phsdesign.controller import save as save_controller
from phsdesign.spec.config import resolve
from phsdesign.synthesis.lqg import lqg_controller

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
runner = CliRunner()


@pytest.fixture(autouse=True, scope="module")
def _one_blas_thread():
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="module")
def beam2():
    return phsdesign.design(phsdesign.load_config(CONFIGS / "beam_design2.yaml"))


@pytest.fixture(scope="module")
def small_wave():
    """A cheap design for the CLI tests: the string at n_c = 20."""
    return phsdesign.design(phsdesign.load_config(CONFIGS / "wave.yaml", ["plant.n_c=20"]))


def lqg(d):
    """The LQG baseline controller of a design (same K, L from the dual LQR)."""
    return lqg_controller(d.config, d.plant, d.K)


def _one_line(res):
    lines = [s for s in res.stderr.strip().splitlines() if s.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ")
    return lines[0]


# ---------------------------------------------------------------- the paper's designs
@pytest.mark.parametrize("which", ["beam1", "beam2"])
def test_paper_designs_stable_on_refined_plant(which, request):
    d = request.getfixturevalue(which)
    r = V.verify(d, 200)
    s = r.loop
    c = s.certificate
    assert r.verdict == V.VERDICT_STABLE and r.stable and r.exit_status == 0
    assert r.refinement == "finer" and r.design_n_c == 80
    # certificate to round-off: residual, sign of the left side, proven abscissa bound
    assert c["holds"]
    assert c["relative_residual"] < 1e-14
    assert c["lambda_max_sym"] <= c["lambda_max_tolerance"]
    assert c["min_eig_Rc"] > 0 and c["min_eig_Rh"] == 0.0  # the beam is lossless
    assert s.max_real <= c["abscissa_bound"]
    assert s.power_balance["max_relative_error"] < 1e-13
    assert s.power_balance["relative_errors"]["interconnection"] < 1e-15
    # the abscissa is resolved: below minus its noise floor, which is at least eps||A_bal||
    assert s.max_real < -s.noise_floor
    assert s.noise_floor >= V.EPS * s.spectrum.norm_bal
    # the energy quotient of the rightmost eigenvector gives the same real part
    assert abs(s.energy_max_real - s.max_real) <= s.noise_floor
    # the refined plant is the lossless beam: its eigenvalues lie on the imaginary axis
    assert r.eig_plant.size == 200 and np.all(r.eig_plant.real == 0)


def test_certificate_blocks_are_the_dense_identity(beam1):
    """The blockwise certificate equals the plain dense computation of
    A_cl^T P + P A_cl + blkdiag(2 Q_h R_h Q_h, 2 Q_c R_c Q_c)."""
    ctrl = beam1.controller()
    Qc, Rc = ctrl.ph.Qc, ctrl.ph.Rc
    Ph = phsdesign.build_plant(beam1.config, 120)
    Acl, Bcl = closed_loop(Ph, ctrl)
    assert Acl.shape == (200, 200) and Bcl.shape == (200, 2)
    # paper eq. (AugmentedSys) written out with the refined plant
    K, L, B = beam1.K, beam1.L, beam1.plant.B
    assert np.array_equal(Acl, np.block([[Ph.A, -Ph.B @ K], [L @ Ph.C, beam1.Ac]]))
    assert np.array_equal(Bcl, np.vstack([Ph.B, B]))
    P = sla.block_diag(np.diag(Ph.q), Qc)
    D = sla.block_diag(2 * np.diag(Ph.q) @ Ph.R @ np.diag(Ph.q), 2 * Qc @ Rc @ Qc)
    M = Acl.T @ P + P @ Acl
    c = certificate.certificate(Ph, ctrl)
    assert np.isclose(c["absolute_residual"], np.linalg.norm(M + D), rtol=1e-6, atol=1e-8)
    assert np.isclose(c["lambda_max_sym"], np.linalg.eigvalsh(M).max(), rtol=0,
                      atol=10 * V.EPS * np.linalg.norm(M))


def test_noise_floor_bounds_an_independent_route(beam1):
    """Eigenvalues of A_cl and of S A_cl S^-1 (energy coordinates, S^T S = P) differ by
    less than the sum of their first-order bounds."""
    ctrl = beam1.controller()
    Ph = phsdesign.build_plant(beam1.config, 200)
    Acl, _ = closed_loop(Ph, ctrl)
    a = V.dense_spectrum(Acl)
    S = sla.block_diag(np.diag(np.sqrt(Ph.q)), np.linalg.cholesky(ctrl.ph.Qc).T)
    b = V.dense_spectrum(S @ Acl @ np.linalg.inv(S))
    for i, lam in enumerate(a.eig):
        j = np.argmin(np.abs(b.eig - lam))
        assert abs(b.eig[j] - lam) <= a.bounds[i] + b.bounds[j] + 1e-9 * abs(lam)
    assert abs(a.max_real - b.max_real) <= a.noise_floor + b.noise_floor


# ---------------------------------------------------------------- the spillover baseline
def test_lqg_gain_is_the_dual_lqr_of_python_control(beam1):
    import control

    P = beam1.plant
    c, info = lqg(beam1)
    L = c.By
    Lc = control.lqr(P.A.T, P.C.T, 0.8 * np.eye(P.n), 10.0 * np.eye(P.m))[0].T
    assert np.allclose(L, Lc, rtol=1e-8, atol=1e-10 * np.abs(Lc).max())
    assert info["Q_key"] == "design.lqr.Q" and info["spectral_abscissa_A_LC"] < 0
    # an ordinary controller: A_c = A - B K - L C, B_y = L, B_r = B, C_c = K, no pH form
    assert np.allclose(c.Ac, P.A - P.B @ beam1.K - L @ P.C, rtol=0, atol=0)
    assert np.array_equal(c.Br, P.B) and np.array_equal(c.Cc, beam1.K)
    assert c.ph is None and c.kind == "lqg" and not np.any(c.Dc)


def test_lqg_baseline_spillover_on_the_beam(beam1):
    """Stable on the design model, unstable on refined plants (paper Section 4): the
    margins are many orders of magnitude above the noise floors, while the SPR design
    stays stable on the same plants."""
    at_design = V.verify(beam1, 80, baseline="lqg")
    b = at_design.baseline
    assert b.verdict == V.VERDICT_EIG_ONLY and b.certificate is None
    assert b.max_real < -1e6 * b.noise_floor
    # on its own design model the SPR loop has the same spectrum as the LQG one only in
    # the A - BK half (separation principle, paper eq. AugmentedSys3)
    assert at_design.loop.verdict == V.VERDICT_STABLE
    for n in (100, 200):
        r = V.verify(beam1, n, baseline="lqg")
        b = r.baseline
        assert b.verdict == V.VERDICT_UNSTABLE and not b.stable
        assert b.spectrum.lower > 0
        assert b.max_real > 1e6 * b.noise_floor
        assert r.loop.verdict == V.VERDICT_STABLE and r.exit_status == 0


def test_lqg_baseline_spillover_on_the_string(wave):
    """Paper Example 1 (59 vs 67 there; the staggered grid needs an even n_c): with
    Q_LQR = I, R_LQR = 1 the LQG loop is stable at n = 60 and unstable at 66 and 68."""
    r60 = V.verify(wave, 60, baseline="lqg")
    assert r60.baseline.verdict == V.VERDICT_EIG_ONLY
    assert r60.baseline.max_real < -1e6 * r60.baseline.noise_floor
    for n in (66, 68):
        r = V.verify(wave, n, baseline="lqg")
        assert r.baseline.verdict == V.VERDICT_UNSTABLE
        assert r.baseline.max_real > 1e6 * r.baseline.noise_floor
        assert r.verdict == V.VERDICT_STABLE


def test_baseline_weights_from_the_verify_section(small_wave):
    cfg = resolve({**small_wave.config, "verify": {"n_c": 20,
                                                     "baseline": {"Q": 2.0, "R": 0.5}}})
    P = small_wave.plant
    c, info = lqg_controller(cfg, P, small_wave.K)
    S = sla.solve_continuous_are(P.A.T, P.C.T, 2.0 * np.eye(P.n), 0.5 * np.eye(P.m))
    assert np.allclose(c.By, S @ P.C.T / 0.5)
    assert info["Q_key"] == "verify.baseline.Q" and info["R"] == 0.5


# ---------------------------------------------------------------- sparse route
def test_sparse_route_agrees_with_dense(beam1):
    """At n = 400 both routes run: same certificate, and every dense eigenvalue in the
    band within the guaranteed depth is found by shift-invert Arnoldi, within bounds."""
    band = V.default_band(beam1.config, beam1.plant)
    assert band[1] == 2 * np.abs(np.linalg.eigvals(beam1.plant.A).imag).max()
    dense = V.verify(beam1, 400, baseline="lqg", method="dense")
    sparse = V.verify(beam1, 400, baseline="lqg", method="sparse", band=band)
    assert sparse.verdict == V.VERDICT_CERT_ONLY  # the spectrum is never complete there
    assert sparse.baseline.verdict == V.VERDICT_UNSTABLE
    cd, cs = dense.loop.certificate, sparse.loop.certificate
    assert cs["holds"] and np.isclose(cd["relative_residual"], cs["relative_residual"],
                                      rtol=1e-6)
    assert cs["lambda_max_sym"] >= cd["lambda_max_sym"] - 1e-12  # an upper bound
    for a, b in ((dense.loop, sparse.loop), (dense.baseline, sparse.baseline)):
        sb = b.spectrum
        ed, bd = a.spectrum.eig, a.spectrum.bounds
        sel = (np.abs(ed.imag) <= band[1]) & (np.abs(ed.real) <= sb.band_depth)
        assert sel.sum() > 100
        for lam, bnd in zip(ed[sel], bd[sel], strict=True):
            j = np.argmin(np.abs(sb.eig - lam))
            assert abs(sb.eig[j] - lam) <= bnd + sb.bounds[j] + 1e-9 * abs(lam)
        assert abs(b.max_real - a.spectrum.eig[np.abs(ed.imag) <= band[1]].real.max()) \
            <= a.noise_floor + b.noise_floor


def test_sparse_balancing_matches_lapack(beam1):
    Ph = phsdesign.build_plant(beam1.config, 400, sparse=True)
    Acl, _ = closed_loop(Ph, beam1.controller())
    t = spectrum._balance_sparse(Acl)
    assert np.all(np.log2(t) == np.round(np.log2(t)))  # powers of 2: exact similarity
    ours = np.linalg.norm((Acl.toarray() / t[:, None]) * t[None, :])
    lapack = np.linalg.norm(sla.matrix_balance(Acl.toarray(), permute=False)[0])
    assert ours <= 1.5 * lapack


# ---------------------------------------------------------------- property test
@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(N=st.integers(min_value=1, max_value=40), which=st.sampled_from(["beam1", "wave"]),
       sparse=st.booleans())
def test_certificate_identity_for_random_refined_sizes(N, which, sparse, request):
    d = request.getfixturevalue(which)
    ctrl = d.controller()
    nv = 4 if which == "beam1" else 2
    Ph = phsdesign.build_plant(d.config, nv * N, sparse=sparse)
    c = certificate.certificate(Ph, ctrl)
    # round-off: the residual inherits the design's matching-condition error (about
    # 1e-14 for the wave design, whose K comes from python-control's SLICOT backend)
    assert c["holds"] and c["relative_residual"] < 1e-12
    assert c["lambda_max_sym"] <= c["lambda_max_tolerance"]
    pb = certificate.power_balance(Ph, ctrl, samples=3, seed=N)
    assert pb["max_relative_error"] < 1e-13


def test_certificate_fails_without_matching_conditions(wave):
    """An observer that is not the SPR one (LQG L) paired with the SPR design's
    port-Hamiltonian form breaks the identity (the contract's loader refuses such a
    file; the certificate itself must fail too)."""
    b, _ = lqg(wave)
    bad = Controller(Ac=b.Ac, By=b.By, Br=b.Br, Cc=b.Cc, Dc=b.Dc, ph=wave.ph)
    c = certificate.certificate(phsdesign.build_plant(wave.config, 68), bad)
    assert not c["holds"] and c["relative_residual"] > 1e3 * certificate.CERT_RTOL


def test_damped_plant_certificate():
    """R_h != 0: the certificate's right side carries 2 Q_h R_h Q_h (dense and sparse)."""
    cfg = resolve({"name": "damped", "plant": {
        "model": "general", "variables": ["q", "p"], "kinds": ["strain", "momentum"],
        "P1": [[0, 1], [1, 0]], "P0": [[0, 0], [0, 0]], "G0": [[0, 0], [0, 0.5]],
        "L": ["1 + z", 2.0], "boundary": {"left": "fixed", "right": ["q"]}, "n_c": 20},
        "design": {"lqr": {"Q": 1.0, "R": 1.0}, "R_c": 1.0}})
    d = phsdesign.design(cfg)
    r = V.verify(d, 60)
    assert r.verdict == V.VERDICT_STABLE
    c = certificate.certificate(phsdesign.build_plant(cfg, 120, sparse=True), d.controller())
    # R_h = G0 (x) I / h with G0 = diag(0, 0.5): singular, positive semidefinite
    assert c["holds"] and c["min_eig_Rh"] == 0.0
    assert r.loop.certificate["min_eig_Rh"] == 0.0
    Ph = phsdesign.build_plant(cfg, 60)
    assert np.abs(Ph.R).max() > 0
    assert np.isclose(certificate._min_eig_sym(phsdesign.build_plant(cfg, 60, sparse=True).R,
                                               True),
                      np.linalg.eigvalsh(Ph.R).min(), rtol=0, atol=1e-12 * np.abs(Ph.R).max())


# ---------------------------------------------------------------- CLI and files
@pytest.fixture
def in_tmp(tmp_path):
    old = os.getcwd()
    os.chdir(tmp_path)
    try:
        yield tmp_path
    finally:
        os.chdir(old)


@pytest.mark.smoke
def test_cli_latest_design_contract(in_tmp, small_wave):
    folder = in_tmp / "results" / "wave20"
    io.write_design(small_wave, folder, plot=False)  # also records the latest design
    res = runner.invoke(app, ["verify", "--nc", "40", "--baseline", "lqg"])
    assert res.exit_code == 0, res.stderr
    assert "the latest design" in res.stdout and str(folder.resolve()) in res.stdout
    with np.load(folder / "verify_nc40.npz") as z:
        for k in ("eig_plant", "eig_closed_loop", "max_real", "noise_floor",
                  "certificate_residual"):
            assert (k in z.files and f"baseline_{k}" in z.files) or k == "eig_plant"
        assert z["eig_closed_loop"].shape == (60,)
        assert z["eig_closed_loop"].real.max() == z["max_real"]
        assert np.isnan(z["baseline_certificate_residual"])
    js = json.loads((folder / "verify_nc40.json").read_text())
    assert js["stable"] is True and js["verdict"] == V.VERDICT_STABLE
    assert js["n_c"] == 40 and js["design_n_c"] == 20
    assert {"config_hash", "versions", "timings_s"} <= set(js)
    assert js["loop"]["certificate"]["holds"] and js["baseline"]["verdict"]
    pas, bpas = js["passivity"], js["baseline_passivity"]
    assert pas["positive_real"] and pas["strictly_positive_real"] and pas["margin"] > 0
    assert not bpas["positive_real"] and not bpas["strictly_positive_real"]
    assert bpas["margin"] < 0
    assert (bpas["worst_frequency"] is None) == bpas["worst_at_infinity"]
    with Image.open(folder / "verify_nc40.png") as im:
        assert im.size[0] > 1000 and im.size[1] > 500


def test_cli_config_default_size_and_coarser(in_tmp, small_wave):
    folder = in_tmp / "d"
    io.write_design(small_wave, folder, plot=False)
    res = runner.invoke(app, ["verify", str(folder / "design.npz"), "--no-plot"])
    assert res.exit_code == 0, res.stderr
    assert (folder / "verify_nc68.json").exists()  # verify.n_c of configs/wave.yaml
    out = in_tmp / "out"
    res = runner.invoke(app, ["verify", str(folder), "--nc", "12", "--out", str(out),
                              "--no-plot"])
    assert res.exit_code == 0, res.stderr
    assert "coarser" in res.stdout
    assert json.loads((out / "verify_nc12.json").read_text())["refinement"] == "coarser"


def test_cli_sweep(in_tmp, small_wave):
    folder = in_tmp / "d"
    io.write_design(small_wave, folder, plot=False)
    res = runner.invoke(app, ["verify", str(folder), "--sweep", "16:32:4", "--baseline",
                              "lqg"])
    assert res.exit_code == 0, res.stderr
    with np.load(folder / "verify_sweep.npz") as z:
        assert list(z["n_c"]) == [16, 20, 24, 28, 32]
        assert z["baseline_max_real"].shape == (5,) and np.all(z["stable"])
    assert (folder / "verify_sweep.png").exists()
    js = json.loads((folder / "verify_sweep.json").read_text())
    assert js["stable"] and js["sizes"] == [16, 20, 24, 28, 32]


def test_cli_unstable_exit_status(in_tmp, wave):
    """A controller that is stable on its design model and unstable on the refined one
    (the LQG baseline written as a controller.npz beside the design's config): no
    certificate, unstable eigenvalues, exit 1."""
    folder = in_tmp / "lqg"
    io.write_design(wave, folder, plot=False)
    save_controller(lqg(wave)[0], folder / "lqg.npz")
    res = runner.invoke(app, ["verify", str(folder / "lqg.npz"), "--nc", "68", "--no-plot"])
    assert res.exit_code == 1, res.stdout + res.stderr
    js = json.loads((folder / "verify_nc68_lqg.json").read_text())
    assert js["stable"] is False and js["verdict"] == V.VERDICT_UNSTABLE
    assert js["loop"]["certificate"] is None
    assert js["passivity"]["positive_real"] is False


def test_cli_tampered_design_is_refused(in_tmp, wave):
    """A design.npz whose observer was replaced (the LQG L stored as if it were the
    design) no longer satisfies A_c = (J_c - R_c) Q_c: exit 2, the check named."""
    b, _ = lqg(wave)
    arrays = wave.arrays()
    arrays["L"] = b.By
    arrays["Ac"] = b.Ac
    folder = in_tmp / "bad"
    io.write_design(wave, folder, plot=False)
    io.save_npz(folder / "design.npz", arrays)
    res = runner.invoke(app, ["verify", str(folder), "--nc", "68", "--no-plot"])
    assert res.exit_code == 2
    assert "Ac = (Jc - Rc) Qc" in _one_line(res)


@pytest.mark.parametrize("args,needle", [
    (["--nc", "41"], "--nc: expected a positive multiple of 2"),
    (["--nc", "0"], "--nc"),
    (["--sweep", "20:40"], "--sweep"),
    (["--sweep", "20:41:3"], "--sweep: expected a positive multiple of 2"),
    (["--baseline", "kalman", "--nc", "20"], "baseline"),
    (["--method", "qr", "--nc", "20"], "method"),
])
def test_cli_bad_options(in_tmp, small_wave, args, needle):
    folder = in_tmp / "d"
    io.write_design(small_wave, folder, plot=False)
    res = runner.invoke(app, ["verify", str(folder), *args])
    assert res.exit_code == 2
    assert needle in _one_line(res)


def test_cli_bad_design_files(in_tmp, small_wave, beam1):
    # no design written yet (no latest design)
    res = runner.invoke(app, ["verify", "--nc", "20"])
    assert res.exit_code == 2 and "DESIGN" in _one_line(res)
    # missing folder
    res = runner.invoke(app, ["verify", str(in_tmp / "nowhere"), "--nc", "20"])
    assert res.exit_code == 2 and "no such path" in _one_line(res)
    # corrupt design.npz
    folder = in_tmp / "d"
    io.write_design(small_wave, folder, plot=False)
    (folder / "design.npz").write_bytes(b"not a zip file")
    res = runner.invoke(app, ["verify", str(folder), "--nc", "20"])
    assert res.exit_code == 2 and "corrupt" in _one_line(res)
    # a design made from another model: the beam's arrays beside the string's config
    other = in_tmp / "other"
    io.write_design(small_wave, other, plot=False)
    shutil.copy(in_tmp / "d" / "config.yaml", other / "config.yaml")
    io.save_npz(other / "design.npz", beam1.arrays())
    res = runner.invoke(app, ["verify", str(other), "--nc", "20"])
    assert res.exit_code == 2 and "another model" in _one_line(res)
    # same shapes, other parameters: the string with T = 2 stored under T = 1
    cfg2 = phsdesign.load_config(CONFIGS / "wave.yaml", ["plant.n_c=20",
                                                         "plant.parameters.T=2.0"])
    io.save_npz(other / "design.npz", phsdesign.design(cfg2).arrays())
    res = runner.invoke(app, ["verify", str(other), "--nc", "20"])
    assert res.exit_code == 2 and "another model" in _one_line(res)
