"""`phsdesign paper --fast` (issue 6): every figure file and the summary are written,
and the summary's figures are the ones an independent run of the pipeline gives."""

import re

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

import phsdesign
from phsdesign.cli import app
from phsdesign.paper import PAPER

FIGURES = ["ClosedLoopEigenvalues2", "EigenvaluesAllAREDesign1", "EigenvaluesAllAREDesign2",
           "DifferentDesign", "ObserverDesign", "RealVsDiscretized", "ErrorNorm",
           "EstimatedEnergies", "Deformation"]


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    r = CliRunner().invoke(app, ["paper", "--fast", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out, r.output


def test_every_figure_and_the_summary_exist(paper_out):
    out, log = paper_out
    for f in FIGURES:
        p = out / f"{f}.png"
        assert p.exists() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
        assert str(p) in log  # the command says where each figure went
    text = (out / "summary.md").read_text()
    for f in FIGURES:
        assert f"({f}.png)" in text


def test_paper_json_holds_the_provenance_of_its_three_loops(paper_out):
    """paper.json's config hash is the hash of the three loops' own, and each of those
    is the config hash of the design it wrote (its design.json, and its config.yaml
    resolved again)."""
    import json

    from phsdesign.spec.config import config_hash, read_yaml, resolve

    out, _ = paper_out
    js = json.loads((out / "paper.json").read_text())
    assert set(js["config_hashes"]) == {"wave", "design1", "design2"}
    for key, h in js["config_hashes"].items():
        assert json.loads((out / key / "design.json").read_text())["config_hash"] == h
        assert config_hash(resolve(read_yaml(out / key / "config.yaml"))) == h
    assert js["config_hash"] == config_hash(js["config_hashes"])
    assert set(js["versions"]) >= {"phsdesign", "numpy", "scipy", "control"}
    assert js["timings_s"]["total"] > 0


def _row(text, label):
    for line in text.splitlines():
        if line.startswith(f"| {label} |"):
            return [c.strip() for c in line.strip("|").split("|")]
    raise AssertionError(label)


def test_summary_matches_an_independent_run(paper_out):
    out, _ = paper_out
    text = (out / "summary.md").read_text()
    for key, col in (("design1", 2), ("design2", 4)):
        cfg = phsdesign.load_config(ROOT / "configs" / PAPER[key]["config"])
        # an independent route: the Schur method (the config's default) instead of the
        # summary's Lanzon recursion
        d = phsdesign.design(cfg)
        assert d.riccati.method == "schur"
        row = _row(text, "min eig(Q_c)")
        assert float(row[col]) == pytest.approx(d.riccati.min_eig, rel=1e-3)
        row = _row(text, "max Re lambda(A - LC)")
        assert float(row[col]) == pytest.approx(
            d.diagnostics["spectral_abscissa"]["A_LC"], rel=1e-3)
        # the paper's stated settings are the ones used
        assert _row(text, "R_c")[col] == f"{PAPER[key]['R_c']:g} I"
        assert _row(text, "n_c")[col] == "80"
        assert _row(text, "verdict, n = 200")[col] == "stable"
        assert _row(text, "LQG baseline, n = 200")[col].startswith("unstable")
    wave = re.search(r"\| LQG design on the refined model \| unstable \| (\w+)", text)
    assert wave and wave.group(1) == "unstable"


def test_final_tip_displacement_is_the_closed_loop_steady_state(paper_out):
    """w(b, 0.4) in the summary is within the 2 % settling band of the steady state
    x = -A_cl^-1 B_cl r of the loop on n = 200 (paper eq. AugmentedSys), computed here by
    a linear solve instead of a simulation."""
    from phsdesign.plant.reconstruct import tip_displacement_operator

    out, _ = paper_out
    text = (out / "summary.md").read_text()
    for key, col in (("design1", 2), ("design2", 4)):
        cfg = phsdesign.load_config(ROOT / "configs" / PAPER[key]["config"])
        d = phsdesign.design(cfg)
        Ph = phsdesign.build_plant(cfg, 200)
        Acl = np.block([[Ph.A, -Ph.B @ d.K], [d.L @ Ph.C, d.Ac]])
        Bcl = np.vstack([Ph.B, d.plant.B])
        r = np.array([100.0, 0.0])
        x = np.linalg.solve(Acl, -Bcl @ r)
        w_ss = tip_displacement_operator(Ph) @ x[:Ph.n]
        w_final = float(_row(text, "final tip displacement w(b, 0.4) [mm]")[col]) / 1e3
        assert abs(w_final - w_ss) <= 0.02 * abs(w_ss)


@pytest.mark.slow
def test_worker_processes_do_not_change_a_number(paper_out, tmp_path):
    """The three loops run in worker processes by default; run here, one after the
    other (jobs = 1): the designs, controllers and simulations are the same bit for
    bit, the summary the same to its last printed digit, and the verified eigenvalues
    the same within their own error bounds (LAPACK's eigenvalues move in the last bits
    with the BLAS thread count and the memory layout of a process)."""
    from phsdesign.paper import reproduce

    out, _ = paper_out
    reproduce(tmp_path, fast=True, log=lambda *a: None, jobs=1)
    files = sorted(p.relative_to(out) for p in out.rglob("*.npz"))
    assert files and files == sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.npz"))
    for rel in files:
        a, b = np.load(out / rel), np.load(tmp_path / rel)
        assert a.files == b.files
        for k in a.files:
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, (rel, k)
            if rel.name.startswith("verify") and k.startswith(("eig", "baseline_eig")):
                continue
            if rel.name.startswith("verify") and k.endswith("certificate_residual"):
                # a round-off figure (or nan: no certificate for an unstable loop)
                assert np.isnan(a[k]) == np.isnan(b[k]), (rel, k)
                assert np.isnan(a[k]) or max(a[k], b[k]) < 1e-10, (rel, k)
                continue
            if rel.name.startswith("verify") and k.endswith(("max_real", "noise_floor")):
                floor = float(a[k.replace("max_real", "noise_floor")])
                assert float(a[k]) == pytest.approx(float(b[k]), rel=1e-6, abs=floor), (rel, k)
                continue
            assert a[k].tobytes() == b[k].tobytes(), (rel, k)
        for pre in ("", "baseline_"):
            if rel.name.startswith("verify") and f"{pre}eig_closed_loop" in a.files:
                x = np.sort_complex(a[f"{pre}eig_closed_loop"])
                y = np.sort_complex(b[f"{pre}eig_closed_loop"])
                bound = np.maximum(a[f"{pre}eig_error_bound"].max(), 1e-12 * np.abs(x))
                assert np.all(np.abs(x - y) <= bound), (rel, pre)
        if rel.name.startswith("verify"):
            x, y = np.sort_complex(a["eig_plant"]), np.sort_complex(b["eig_plant"])
            assert np.abs(x - y).max() <= 1e-12 * np.abs(x).max(), rel

    def body(p):
        return [ln for ln in p.read_text().splitlines() if not ln.startswith("Wall time")]

    assert body(out / "summary.md") == body(tmp_path / "summary.md")
