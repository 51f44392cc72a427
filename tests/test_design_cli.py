"""`phsdesign design`: the output contract, exit statuses and user-supplied K.

Each run goes into a temporary folder, with the working directory moved there too (the
CLI records the latest design under ./results). Files are read back with the plain
readers a user would use (numpy.load, json, scipy.io.loadmat, PIL) and their contents
are checked against identities recomputed from the stored arrays.
"""

from __future__ import annotations

import contextlib
import json
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from conftest import plant_states
from PIL import Image
from typer.testing import CliRunner

import phsdesign
from phsdesign.cli import app
from phsdesign.spec.config import config_hash

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "configs").glob("*.yaml"))
BEAM = ROOT / "configs" / "beam.yaml"
CONTRACT = ["J", "R", "Q", "B", "A", "C", "K", "L", "Qc", "Jc", "Rc", "Bc", "Ac"]
runner = CliRunner()



@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    # the CLI writes results/.latest_design relative to the working directory
    monkeypatch.chdir(tmp_path)


def run(*args):
    return runner.invoke(app, ["design", *map(str, args)])


def load_npz(path) -> dict:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def rel(X, Y) -> float:
    return float(np.linalg.norm(X - Y) / np.linalg.norm(Y))


# ------------------------------------------------------------- every shipped config
@pytest.mark.parametrize("config", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_config_outputs(config, tmp_path):
    out = tmp_path / "out"
    res = run(config, "--out", out, "--mat")
    assert res.exit_code == 0, res.stderr
    cfg = phsdesign.load_config(config)

    for f in ("design.npz", "design.json", "config.yaml", "eigenvalues.png", "design.mat"):
        assert (out / f).is_file(), f
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporary files

    # design.npz: numpy.load alone, the contract keys, consistent content
    z = load_npz(out / "design.npz")
    for k in CONTRACT:
        assert k in z, k
    assert any(k.startswith("grid_") for k in z)
    n, m = z["B"].shape
    assert n == plant_states(config, cfg)
    for k in ("J", "R", "Q", "A", "Qc", "Jc", "Rc", "Ac"):
        assert z[k].shape == (n, n), k
    assert z["K"].shape == (m, n) and z["L"].shape == (n, m) and z["Bc"].shape == (n, m)
    assert np.allclose(z["A"], (z["J"] - z["R"]) @ z["Q"], rtol=0, atol=0)
    assert np.array_equal(z["C"], z["B"].T @ z["Q"])
    Acl = z["A"] - z["B"] @ z["K"] - z["L"] @ z["C"]
    assert rel(z["Ac"], Acl) < 1e-14
    assert rel((z["Jc"] - z["Rc"]) @ z["Qc"], Acl) < 1e-12
    assert np.array_equal(z["L"], z["Bc"])
    assert np.linalg.eigvalsh(z["Qc"])[0] > 0

    # design.json: the fields listed in the issue
    s = json.loads((out / "design.json").read_text())
    assert s["n_c"] == n and s["n_inputs"] == m
    assert s["weights"]["Q_LQR"] == cfg["design"]["lqr"]["Q"]
    assert s["weights"]["R_LQR"] == cfg["design"]["lqr"]["R"]
    if cfg["design"]["R_c"] == "auto":
        assert 0 < s["alpha"] < s["admissible_alpha_below"]
    else:
        assert s["alpha"] == cfg["design"]["R_c"]
    r = s["riccati"]
    assert r["method"] == "schur"
    assert 0 <= r["relative_residual"] < 1e-8 and r["iterations"] >= 1
    w = np.linalg.eigvalsh(z["Qc"])
    assert r["min_eig_Qc"] == pytest.approx(w[0], rel=1e-6)
    assert r["max_eig_Qc"] == pytest.approx(w[-1], rel=1e-9)
    assert r["cond_Qc"] == pytest.approx(w[-1] / w[0], rel=1e-6)
    assert r["cross_check"]["relative_difference"] < 1e-8
    sa = s["spectral_abscissa"]
    for key, M in (("A", z["A"]), ("A_BK", z["A"] - z["B"] @ z["K"]),
                   ("A_LC", z["A"] - z["L"] @ z["C"])):
        a = np.linalg.eigvals(M).real.max()
        assert sa[key] == pytest.approx(a, rel=1e-6, abs=1e-12 * np.linalg.norm(M))
    assert sa["A_BK"] < 0 and sa["A_LC"] < 0
    hm = s["H_M_imaginary_axis_distance"]
    assert hm["absolute"] > 0 and hm["relative"] > 0
    me = s["matching_errors"]
    assert me["Ac"] < 1e-12 and me["Rc"] < 1e-7 and me["Jc_skew"] < 1e-15
    for stage in ("discretize", "feedback", "assumption_rc", "riccati", "controller", "plot"):
        assert s["timings_s"][stage] >= 0, stage
    for pkg in ("numpy", "scipy", "control", "phsdesign"):
        assert s["versions"][pkg], pkg
    assert s["config_hash"] == config_hash(cfg)

    # config.yaml: reloads to the same resolved config
    again = phsdesign.load_config(out / "config.yaml")
    assert config_hash(again) == s["config_hash"]

    # eigenvalues.png: a decodable PNG of a sensible size
    assert (out / "eigenvalues.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(out / "eigenvalues.png") as im:
        im.verify()
    with Image.open(out / "eigenvalues.png") as im:
        assert im.format == "PNG" and im.size[0] >= 400 and im.size[1] >= 300

    # design.mat: the same arrays for MATLAB users
    mat = scipy.io.loadmat(out / "design.mat")
    for k in CONTRACT:
        assert np.array_equal(mat[k], z[k]), k

    # a few lines on stdout: sizes, abscissae, residual, where the files went
    text = res.stdout
    assert f"n_c = {n}" in text and "spectral abscissa" in text
    assert "relative residual" in text and str(out) in text
    assert len(text.strip().splitlines()) <= 8


@pytest.mark.smoke
def test_default_output_folder(tmp_path):
    """Without --out the files go to results/<config name>/ of the working directory."""
    res = run(BEAM, "--no-plot")
    assert res.exit_code == 0, res.stderr
    name = phsdesign.load_config(BEAM)["name"]
    folder = tmp_path / "results" / name
    assert (folder / "design.npz").is_file() and (folder / "design.json").is_file()
    assert not (folder / "eigenvalues.png").exists()


# ------------------------------------------------------ Assump:Rc at n_c = 160
def _hamiltonian_from_npz(z, alpha):
    A_K = z["A"] - z["B"] @ z["K"]
    C_K = -(z["K"].T @ z["C"] + z["C"].T @ z["K"])
    n = A_K.shape[0]
    return np.block([[A_K, 2 * alpha * np.eye(n)], [-C_K, -A_K.T]])


def test_rc_fails_at_160_then_auto_works(tmp_path):
    """alpha = 10 at n_c = 160: exit 3 with the admissible range and the hint; auto works.

    The bound is confirmed on the written arrays: at the chosen alpha H_M has exactly
    n eigenvalues in the open right half-plane, none near iR; at 1.1 times the reported
    bound some eigenvalues sit on iR (|Re| at round-off level; tests/test_riccati.py
    certifies this one in the frequency domain).
    """
    res = run(BEAM, "--out", tmp_path / "bad", "--set", "plant.n_c=160")
    assert res.exit_code == 3
    err = res.stderr
    assert "Assumption Rc fails" in err and "R_c = 10 I" in err and "n_c = 160" in err
    mt = re.search(r"admissible alpha < ([0-9.eE+-]+)", err)
    assert mt, err
    bound = float(mt.group(1))
    assert 0 < bound < 10
    assert "auto" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad" / "design.npz").exists()

    out = tmp_path / "auto"
    res = run(BEAM, "--out", out, "--no-plot", "--set", "plant.n_c=160",
              "--set", "design.R_c=auto")
    assert res.exit_code == 0, res.stderr
    s = json.loads((out / "design.json").read_text())
    alpha = s["alpha"]
    assert s["R_c_mode"] == "auto"
    assert 0 < alpha < s["admissible_alpha_below"]
    assert alpha < bound
    assert s["admissible_alpha_below"] == pytest.approx(bound, rel=1e-2)  # 3 digits printed
    z = load_npz(out / "design.npz")
    n = z["A"].shape[0]
    assert n == 160
    assert rel(z["Rc"], alpha * np.eye(n)) < 1e-7

    H = _hamiltonian_from_npz(z, alpha)
    ev = np.linalg.eigvals(H)
    assert np.sum(ev.real > 0) == n
    assert np.abs(ev.real).min() > 1e-9 * np.linalg.norm(H)
    H = _hamiltonian_from_npz(z, 1.1 * s["admissible_alpha_below"])
    ev = np.linalg.eigvals(H)
    assert np.abs(ev.real).min() < 1e-14 * np.linalg.norm(H)


# ------------------------------------------------------------------ user-supplied K
@pytest.fixture(scope="module")
def lqr_design(tmp_path_factory):
    base = tmp_path_factory.mktemp("lqr")
    out = base / "design"  # not the working folder: a design replaces its whole folder
    with contextlib.chdir(base):  # module scope: set up before the per-test chdir
        res = run(BEAM, "--out", out, "--no-plot")
    assert res.exit_code == 0, res.stderr
    return out, load_npz(out / "design.npz")


def _design_with_user_K(K, tmp_path):
    """Save K to tmp_path/K.npy and design with design.K pointing at it."""
    np.save(tmp_path / "K.npy", K)
    out = tmp_path / "userK"
    res = run(BEAM, "--out", out, "--no-plot", "--set", f"design.K={tmp_path / 'K.npy'}")
    assert res.exit_code == 0, res.stderr
    return out


def test_user_K_same_as_lqr(lqr_design, tmp_path):
    """The LQR K saved to a .npy file and given as design.K reproduces the design."""
    _, z = lqr_design
    out = _design_with_user_K(z["K"], tmp_path)
    z2 = load_npz(out / "design.npz")
    assert np.array_equal(z2["K"], z["K"])
    for k in ("Qc", "Jc", "Rc", "Bc", "L", "Ac"):
        assert np.allclose(z2[k], z[k], rtol=1e-12, atol=1e-12 * np.abs(z[k]).max()), k
    s = json.loads((out / "design.json").read_text())
    assert s["weights"]["K_file"] == str(tmp_path / "K.npy")


def test_user_K_npz(lqr_design, tmp_path):
    """An .npz holding an array 'K' is accepted too."""
    _, z = lqr_design
    np.savez(tmp_path / "K.npz", K=z["K"])
    res = run(BEAM, "--out", tmp_path / "o", "--no-plot",
              "--set", f"design.K={tmp_path / 'K.npz'}")
    assert res.exit_code == 0, res.stderr


@pytest.mark.parametrize("shape", ["transposed", "vector", "extra_row"])
def test_user_K_wrong_shape(lqr_design, tmp_path, shape):
    """A K of the wrong shape stops with exit 2 and names design.K and both shapes."""
    _, z = lqr_design
    K = {"transposed": z["K"].T, "vector": z["K"][0],
         "extra_row": np.vstack([z["K"], z["K"][:1]])}[shape]
    np.save(tmp_path / "K.npy", K)
    out = tmp_path / "o"
    res = run(BEAM, "--out", out, "--set", f"design.K={tmp_path / 'K.npy'}")
    assert res.exit_code == 2
    assert "design.K" in res.stderr
    assert str(tuple(z["K"].shape)) in res.stderr and str(K.shape) in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (out / "design.npz").exists()


def test_user_K_missing_file(tmp_path):
    res = run(BEAM, "--out", tmp_path / "o", "--set", f"design.K={tmp_path / 'nope.npy'}")
    assert res.exit_code == 2
    assert "design.K" in res.stderr


def test_user_K_not_stabilizing(lqr_design, tmp_path):
    """K = 0 leaves A - BK = A, lossless (spectral abscissa 0 up to round-off of either
    sign): Assump:A_BK fails, exit 3."""
    _, z = lqr_design
    np.save(tmp_path / "K.npy", np.zeros_like(z["K"]))
    res = run(BEAM, "--out", tmp_path / "o", "--set", f"design.K={tmp_path / 'K.npy'}")
    assert res.exit_code == 3
    assert "A_BK" in res.stderr and "Hurwitz" in res.stderr


def test_user_K_destabilizing_sign(lqr_design, tmp_path):
    """K -> -K (positive feedback): A - BK has eigenvalues in the right half-plane."""
    _, z = lqr_design
    np.save(tmp_path / "K.npy", -z["K"])
    res = run(BEAM, "--out", tmp_path / "o", "--set", f"design.K={tmp_path / 'K.npy'}")
    assert res.exit_code == 3
    assert "A_BK" in res.stderr


def test_design_with_user_K_loads_after_K_file_moves(lqr_design, tmp_path):
    """K is stored in design.npz: the design stays verifiable when K.npy is gone."""
    from phsdesign import files
    from phsdesign.analysis import verify as V

    _, z = lqr_design
    out = _design_with_user_K(z["K"], tmp_path)
    (tmp_path / "K.npy").unlink()
    r = V.verify(out, 80)
    assert np.array_equal(files.load_source(out).controller.Cc, z["K"])
    assert r.verdict.startswith("stable")


@pytest.mark.parametrize("override, key", [
    ("design.riccati.cross_check=schur", "design.riccati.cross_check"),  # = method
    ("design.riccati.rtol=1e-6", "design.riccati.rtol"),  # above the contract's 1e-8
])
def test_riccati_acceptance_cannot_be_loosened(override, key, tmp_path):
    res = run(BEAM, "--out", tmp_path / "o", "--no-plot", "--set", override)
    assert res.exit_code == 2
    assert key in res.stderr and "Traceback" not in res.stderr


# ------------------------------------------------- issue 20, item 5: what a failure says
def test_pbh_test_on_constructed_systems():
    """The PBH test against systems whose controllability is known by construction: a
    decoupled mode the input does not reach, and a controllable double integrator."""
    from phsdesign.synthesis.feedback import pbh_test

    A = np.diag([-1.0, 1.0])
    B = np.array([[1.0], [0.0]])
    assert pbh_test(A, B, 1.0)[1] and not pbh_test(A, B, -1.0)[1]
    A2 = np.array([[0.0, 1.0], [0.0, 0.0]])
    B2 = np.array([[0.0], [1.0]])
    sigma, unc = pbh_test(A2, B2, 0.0)
    assert not unc and sigma > 0.1


def test_an_a_bk_failure_names_the_mode_and_its_controllability(tmp_path):
    from phsdesign.errors import AssumptionError
    from phsdesign.synthesis.feedback import check_hurwitz

    A = np.diag([-1.0, 1.0])
    B = np.array([[1.0], [0.0]])
    K = np.array([[5.0, 0.0]])  # moves the reachable mode to -6; the other stays at +1
    with pytest.raises(AssumptionError, match=r"lambda = 1\+0j.*uncontrollable"):
        check_hurwitz(A - B @ K, "A - B K", "A_BK", pbh=(A, B))
    # the paper's beam with K = 0: A - B K = A, lossless, on the axis; every mode of the
    # beam is controllable from its tip force and torque
    cfg = Path(tmp_path) / "beam.yaml"
    np.save(tmp_path / "K0.npy", np.zeros((2, 80)))
    cfg.write_text((ROOT / "configs" / "beam.yaml").read_text())
    r = runner.invoke(app, ["design", str(cfg), "--set", f"design.K={tmp_path / 'K0.npy'}",
                            "--out", str(tmp_path / "o"), "--no-plot"])
    assert r.exit_code == 3, r.stderr
    assert "A_BK" in r.stderr and "rad/s" in r.stderr and ", controllable (PBH" in r.stderr


def test_rc_auto_says_the_bound_and_the_choice(tmp_path):
    r = runner.invoke(app, ["design", str(ROOT / "configs" / "wave.yaml"), "--set",
                            "design.R_c=auto", "--out", str(tmp_path / "w"), "--no-plot"])
    assert r.exit_code == 0, r.stderr
    s = json.loads((tmp_path / "w" / "design.json").read_text())
    line = next(ln for ln in r.stdout.splitlines() if "R_c auto:" in ln)
    assert f"{s['admissible_alpha_certified']:.4g}" in line
    assert f"{s['admissible_alpha_below']:.4g}" in line and f"{s['alpha']:.4g}" in line
    assert s["admissible_alpha_certified"] <= s["admissible_alpha_below"]
    assert s["alpha"] == pytest.approx(s["R_c_auto_safety"] * s["admissible_alpha_certified"])


def test_on_loop_hook_gets_the_design_loop_the_figure_shows():
    """pipeline.design's on_loop hook (the CLI sends the figure's data from it) is called
    once, with the eigenvalues and abscissae the finished design holds, and the panel
    built from them is the one built from the design."""
    from phsdesign.plots.design import design_panel, loop_panel
    from phsdesign.synthesis.pipeline import design

    cfg = phsdesign.load_config(ROOT / "configs" / "beam.yaml")
    calls = []
    d = design(cfg, on_loop=lambda *loop: calls.append(loop))
    assert len(calls) == 1
    _, P, alpha, sets, sa = calls[0]
    assert P is d.plant and alpha == d.alpha
    for k in ("A", "A_BK", "A_LC"):
        assert np.array_equal(sets[k], d.eigenvalues[k])
        if k != "A":
            assert sa[k] == d.diagnostics["spectral_abscissa"][k]
    t1, s1 = loop_panel(*calls[0])
    t2, s2 = design_panel(d)
    assert t1 == t2 and all(np.array_equal(s1[k], s2[k]) for k in s2)
