"""Issue 21 ("Hardening, second round"), classes 2, 4 and 5: one test per defect class,
parametrized over every example of the issue and the siblings found in the other
commands.

- Class 2, no exit 4 from input: a discrete controller where a continuous one is
  needed, sample times that overflow LAPACK, paths the file system refuses
  (ENAMETOOLONG), controller files that declare more memory than the machine has.
- Class 4, estimates before the work: every path (exact's --omega and --line, the
  sparse route with a dense controller block, digital's plant size, exact with a large
  controller) is estimated and refused under a low PHSDESIGN_MAX_SECONDS; the fast
  route is chosen where there is one.
- Class 5, nonsense is refused and every number is the right one: bounds on --omega,
  --line, --exact-band, dt; options that would be silently ignored; a sampled-data
  loop judged on its spectral radius (checked against a loop sampled here with
  scipy's expm); eigenvalue verdicts printed with their noise floor and certificate.

The references are from outside the code under test: the file system's NAME_MAX
(os.pathconf), the sizes the test files declare, scipy.linalg.expm for the sampled
loop, and numpy's eigenvalues.
"""

from __future__ import annotations

import csv
import io
import json
import os
import zipfile

import numpy as np
import pytest
import scipy.io
import scipy.linalg as sla
import scipy.sparse as sps
from conftest import ROOT, one_line, write_config
from typer.testing import CliRunner

import phsdesign
from phsdesign import controller as C
from phsdesign import files
from phsdesign.cli import app

BEAM = ROOT / "configs" / "beam.yaml"
WAVE = ROOT / "configs" / "wave.yaml"
KV = "plant.damping={kelvin_voigt: {shear: 1e-7, bending: 1e-7}}"
runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def _external(n: int, m: int = 2, seed: int = 0) -> dict:
    """A stable external controller of order ``n`` (MATLAB variables A B C D): a normal
    matrix with modes from 1e3 to 1e6 rad/s, damped 1 %."""
    rng = np.random.default_rng(seed)
    A = np.zeros((n, n))
    w = np.geomspace(1e3, 1e6, n // 2)
    for i, wi in enumerate(w):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[-0.01 * wi, wi], [-wi, -0.01 * wi]]
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return {"A": Q @ A @ Q.T, "B": 0.1 * rng.standard_normal((n, m)),
            "C": 0.1 * rng.standard_normal((m, n)), "D": np.zeros((m, m))}


def _npz_declaring(path, shapes: dict):
    """An .npz whose members are only .npy headers declaring ``shapes`` (no data): what
    a compressed zero matrix of that size looks like before it is read."""
    with zipfile.ZipFile(path, "w") as zf:
        for k, shape in shapes.items():
            buf = io.BytesIO()
            np.lib.format.write_array_header_1_0(
                buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
            zf.writestr(f"{k}.npy", buf.getvalue())
    return path


@pytest.fixture(scope="module")
def env(tmp_path_factory, beam1):
    """A design folder, the discrete controller `digital` writes from it, the same as a
    .mat with Ts > 0, external controllers, a damped design and its discrete
    controller, and controller files that declare too much."""
    t = tmp_path_factory.mktemp("hardening_inputs")
    d = t / "d"
    files.write_design(beam1, d, plot=False, update_latest=False)
    r = run("digital", d, "--dt", "1e-4", "--nc", "40", "--no-plot", "--out", t / "dt")
    assert r.exit_code in (0, 1), r.stderr
    cd = C.load(t / "dt" / "controller_dt.npz")
    scipy.io.savemat(t / "k_ts.mat", C.mat_arrays(cd))
    scipy.io.savemat(t / "k400.mat", _external(400))
    scipy.io.savemat(t / "k800.mat", _external(800))
    huge = cd.arrays()
    huge["dt"] = np.float64(1e300)
    np.savez(t / "dt_huge.npz", **huge)
    damped = write_config(t, BEAM.read_text().replace(
        "plant:\n", "plant:\n  damping: {kelvin_voigt: {shear: 1.0e-7, bending: 1.0e-7}}\n",
        1), "beam_damped.yaml")
    assert "kelvin_voigt" in load_damped(damped)
    r = run("design", damped, "--out", t / "dd", "--no-plot")
    assert r.exit_code == 0, r.stderr
    r = run("digital", t / "dd", "--dt", "1e-5", "--nc", "80", "--no-plot", "--out",
            t / "ddt")
    assert r.exit_code == 0, r.stdout + r.stderr
    for n, name in ((1_000_000, "sparse_1e6.mat"), (30_000, "sparse_3e4.mat")):
        A = sps.csc_matrix(([-1.0], ([0], [0])), shape=(n, n))
        B = sps.csc_matrix(([1.0], ([0], [0])), shape=(n, 2))
        Cm = sps.csc_matrix(([1.0], ([0], [0])), shape=(2, n))
        scipy.io.savemat(t / name, {"A": A, "B": B, "C": Cm, "D": np.zeros((2, 2))})
    _npz_declaring(t / "declares_3e4.npz", {"Ac": (30000, 30000), "By": (30000, 2),
                                            "Br": (30000, 2), "Cc": (2, 30000),
                                            "Dc": (2, 2), "dt": ()})
    return {"t": t, "d": d, "dt": t / "dt" / "controller_dt.npz", "mat_ts": t / "k_ts.mat",
            "k400": t / "k400.mat", "k800": t / "k800.mat", "dt_huge": t / "dt_huge.npz",
            "damped": damped, "dd": t / "dd", "ddt": t / "ddt" / "controller_dt.npz"}


def load_damped(path):
    return phsdesign.load_config(path)["plant"]["damping"]


# ---------------------------------------------------------------- class 2: no exit 4
NAME_MAX = os.pathconf("/tmp", "PC_NAME_MAX") if hasattr(os, "pathconf") else 255
LONG = "x" * (NAME_MAX + 45)


def _long_cases():
    """Every command's input paths with a component over NAME_MAX bytes."""
    return [
        ("discretize CONFIG", lambda e: ["discretize", f"{LONG}.yaml"], "CONFIG"),
        ("design CONFIG", lambda e: ["design", f"{LONG}.yaml", "--no-plot"], "CONFIG"),
        ("verify CONTROLLER", lambda e: ["verify", LONG, "--no-plot"], "CONTROLLER"),
        ("verify --config", lambda e: ["verify", e["d"], "--config", f"{LONG}.yaml"],
         "--config"),
        ("simulate CONTROLLER", lambda e: ["simulate", LONG], "CONTROLLER"),
        ("simulate --compare", lambda e: ["simulate", e["d"], "--compare", LONG],
         "--compare"),
        ("reduce CONTROLLER", lambda e: ["reduce", LONG, "--order", "4"], "CONTROLLER"),
        ("digital CONTROLLER", lambda e: ["digital", LONG, "--dt", "1e-5"], "CONTROLLER"),
        ("digital --config", lambda e: ["digital", e["dt"], "--dt", "1e-5", "--config",
                                        f"/tmp/{LONG}/c.yaml"], "--config"),
        ("robust CONTROLLER", lambda e: ["robust", LONG], "CONTROLLER"),
        ("robust --config", lambda e: ["robust", e["d"], "--config", f"{LONG}.yaml"],
         "--config"),
        ("exact TARGET", lambda e: ["exact", LONG], "TARGET"),
        ("exact --config", lambda e: ["exact", e["dt"], "--config", f"{LONG}.yaml"],
         "--config"),
        ("sweep CONFIG", lambda e: ["sweep", f"{LONG}.yaml"], "CONFIG"),
    ]


CLASS2 = [
    # the examples: a discrete controller where a continuous one is needed
    ("exact on controller_dt.npz",
     lambda e: ["exact", e["dt"], "--config", BEAM, "--no-plot", "--out", e["t"] / "o"],
     ("controller_dt.npz", "continuous controller", "dt = 0.0001")),
    ("exact on a .mat with Ts > 0",
     lambda e: ["exact", e["mat_ts"], "--config", BEAM, "--no-plot", "--out", e["t"] / "o"],
     ("k_ts.mat", "continuous controller")),
    ("digital on controller_dt.npz",
     lambda e: ["digital", e["dt"], "--dt", "1e-4", "--config", BEAM, "--no-plot", "--out",
                e["t"] / "o"], ("controller_dt.npz", "continuous controller")),
    ("digital on a .mat with Ts > 0",
     lambda e: ["digital", e["mat_ts"], "--dt", "1e-4", "--config", BEAM, "--no-plot",
                "--out", e["t"] / "o"], ("k_ts.mat", "continuous controller")),
    ("verify --exact on a discrete controller",
     lambda e: ["verify", e["dt"], "--config", BEAM, "--nc", "40", "--exact", "--no-plot",
                "--out", e["t"] / "o"], ("--exact", "continuous controller")),
    # sample times that overflow LAPACK: every option (and file) that takes one
    ("digital --dt 1e300", lambda e: ["digital", e["d"], "--dt", "1e300", "--nc", "40",
                                      "--no-plot", "--out", e["t"] / "o"],
     ("--dt", "a sample time in [")),
    ("digital --dt 1e20", lambda e: ["digital", e["d"], "--dt", "1e20", "--nc", "40",
                                     "--no-plot", "--out", e["t"] / "o"],
     ("--dt", "a sample time in [")),
    ("digital --sweep-dt to 1e300",
     lambda e: ["digital", e["d"], "--dt", "1e-5", "--sweep-dt", "1e-6:1e300:3", "--nc",
                "40", "--no-plot", "--out", e["t"] / "o"], ("--sweep-dt", "a sample time in [")),
    ("verify a controller file with dt = 1e300",
     lambda e: ["verify", e["dt_huge"], "--config", BEAM, "--nc", "40", "--no-plot", "--out",
                e["t"] / "o"], ("dt_huge.npz", "a sample time in [")),
    # controller files declaring more than the machine holds (checked before reading)
    ("a sparse 1e6 x 1e6 .mat",
     lambda e: ["verify", e["t"] / "sparse_1e6.mat", "--config", BEAM, "--no-plot", "--out",
                e["t"] / "o"], ("sparse_1e6.mat", "declaring order 1000000", "GiB")),
    ("a sparse 30000 x 30000 .mat",
     lambda e: ["verify", e["t"] / "sparse_3e4.mat", "--config", BEAM, "--no-plot", "--out",
                e["t"] / "o"], ("sparse_3e4.mat", "declaring order 30000", "GiB")),
    ("an .npz declaring 30000 x 30000",
     lambda e: ["digital", e["t"] / "declares_3e4.npz", "--dt", "1e-5", "--config", BEAM,
                "--no-plot", "--out", e["t"] / "o"],
     ("declares_3e4.npz", "declaring order 30000", "GiB")),
] + [(f"a {NAME_MAX + 45}-byte name: {name}", f, (key, f"at most {NAME_MAX} bytes"))
     for name, f, key in _long_cases()] + [
    # the latest-design pointer is an input path too (verify without CONTROLLER)
    ("a long path in results/.latest_design", "pointer",
     (".latest_design", f"at most {NAME_MAX} bytes")),
]


@pytest.mark.parametrize("case, args, fragments", CLASS2, ids=[c[0] for c in CLASS2])
def test_no_exit_4_from_input(env, tmp_path, monkeypatch, case, args, fragments):
    if args == "pointer":
        monkeypatch.chdir(tmp_path)
        (tmp_path / "results").mkdir()
        (tmp_path / "results" / ".latest_design").write_text(f"/tmp/{LONG}\n")
        args = lambda e: ["verify", "--no-plot"]  # noqa: E731
    one_line(run(*args(env)), 2, *fragments)


# ---------------------------------------------------------------- class 4: estimates
def _verify_sparse_dense_block(e):
    """--method sparse with an order-400 external controller: its dense block makes
    each shift a dense LU (measured 7 s against 0.2 s dense); the old estimate said
    1.3 s."""
    return ["verify", e["k400"], "--config", BEAM, "--nc", "200", "--method", "sparse",
            "--no-plot", "--out", e["t"] / "o"], "2", ("--nc", "estimated", "shifts")


CLASS4 = [
    ("exact --omega top (the issue's wave example, smaller)",
     lambda e: (["exact", WAVE, "--omega", "1e4:1e7:9", "--no-plot", "--out", e["t"] / "o"],
                "5", ("--omega", "estimated"))),
    ("exact --line", lambda e: (["exact", WAVE, "--omega", "1e4:2e6:9", "--line", "1",
                                 "--no-plot", "--out", e["t"] / "o"], "5",
                                ("--omega", "estimated"))),
    ("verify --method sparse with a dense controller block", _verify_sparse_dense_block),
    ("digital: the plant size of the config, not 200",
     lambda e: (["digital", e["d"], "--dt", "1e-5", "--set", "verify.n_c=2000", "--no-plot",
                 "--out", e["t"] / "o"], "10", ("--nc", "estimated", "2080 states"))),
    ("exact with a large controller",
     lambda e: (["exact", e["k800"], "--config", BEAM, "--no-plot", "--out", e["t"] / "o"],
                "5", ("CONTROLLER", "estimated"))),
]


def _fast_route(order, n, want):
    """auto picks the faster route: an order-3000 external controller is faster dense
    (101 s against about 1300 s sparse, a dense 3000-block LU at each of 90 shifts; it
    went sparse and ran past 590 s), a 20000-state plant with an order-80 controller is
    faster sparse (dense: 7 h), and the estimate of the route taken is that route's."""
    def check(e):
        from phsdesign import limits
        from phsdesign.analysis import verify as V

        cfg = phsdesign.load_config(BEAM)
        ctrl = C.Controller(Ac=-np.eye(order), By=np.ones((order, 2)),
                            Br=np.zeros((order, 2)), Cc=np.ones((2, order)),
                            Dc=np.zeros((2, 2)))
        assert V.pick_method("auto", n + order, False, order, cfg) == want
        est = V.estimate(ctrl, [n], "auto", cfg, passivity_test=False)
        route = limits.closed_loop(n + order, want == "dense", order,
                                   V.band_modes(n + order, order, cfg))
        assert est.seconds == pytest.approx(
            route.seconds + limits.plant_assembly(n, False).seconds)
    return check


CLASS4 += [(f"auto picks the {w} route: order {o}, plant {n}", _fast_route(o, n, w))
           for o, n, w in ((3000, 200, "dense"), (80, 20000, "sparse"))]


@pytest.mark.parametrize("case, make", CLASS4, ids=[c[0] for c in CLASS4])
def test_estimates_before_the_work(env, monkeypatch, case, make):
    if make.__name__ == "check":  # a route choice, no command to run
        make(env)
        return
    args, limit, fragments = make(env)
    monkeypatch.setenv("PHSDESIGN_MAX_SECONDS", limit)
    one_line(run(*args), 2, *fragments)


# ---------------------------------------------------------------- class 5: nonsense
def _sampled_radius(cfg_path, n, ctrl):
    """The sampled-data loop's spectral radius, built here: the plant sampled by
    scipy's expm of [[A, B], [0, 0]] dt, u = -C_c x_c - D_c y held."""
    P = phsdesign.build_plant(phsdesign.load_config(cfg_path), n)
    A = P.A.toarray() if hasattr(P.A, "toarray") else P.A
    nn, m = P.B.shape
    M = np.zeros((nn + m, nn + m))
    M[:nn, :nn], M[:nn, nn:] = A * ctrl.dt, P.B * ctrl.dt
    E = sla.expm(M)
    Phi, Gam = E[:nn, :nn], E[:nn, nn:]
    Acl = np.block([[Phi - Gam @ ctrl.Dc @ P.C, -Gam @ ctrl.Cc], [ctrl.By @ P.C, ctrl.Ac]])
    return float(np.abs(np.linalg.eigvals(Acl)).max())


def _robust_discrete(e):
    """robust on a discrete controller: the verdict's number is the spectral radius
    (0.99988 here, stable), not stored as an abscissa; the abscissa column is the
    continuous-time equivalent ln(rho) / dt, negative for every stable sample."""
    out = e["t"] / "rob"
    r = run("robust", e["ddt"], "--config", e["damped"], "--nc", "80", "--samples", "2",
            "--spread", "0", "--jobs", "1", "--no-plot", "--out", out, "--force")
    assert r.exit_code == 0, r.stdout + r.stderr
    rows = list(csv.DictReader((out / "robust.csv").open()))
    ctrl = C.load(e["ddt"])
    ref = _sampled_radius(e["damped"], 80, ctrl)
    for row in rows:
        rho = float(row["spectral_radius"])
        assert abs(rho - ref) <= 1e-9
        assert (row["stable"] == "True") == (rho < 1.0)
        assert abs(float(row["abscissa"]) - np.log(ref) / ctrl.dt) <= 1e-4 * abs(
            np.log(ref) / ctrl.dt)
        assert (float(row["abscissa"]) < 0) == (rho < 1.0)
    js = json.loads((out / "robust.json").read_text())
    st = js["controller"]
    assert st["domain"] == "discrete" and abs(st["worst_spectral_radius"] - ref) <= 1e-9
    assert "worst max Re lambda +0.9" not in r.stdout


def _verify_discrete_sweep(e):
    """verify --sweep of a discrete controller: no max_real (it would be max Re z),
    the spectral radius in every row."""
    out = e["t"] / "vs"
    r = run("verify", e["ddt"], "--config", e["damped"], "--sweep", "40:80:40", "--no-plot",
            "--out", out)
    assert r.exit_code in (0, 1), r.stdout + r.stderr
    js = json.loads(next(out.glob("verify_sweep*.json")).read_text())
    ctrl = C.load(e["ddt"])
    for row in js["results"]:
        assert row["max_real"] is None and row["domain"] == "discrete"
        assert abs(row["spectral_radius"] - _sampled_radius(e["damped"], row["n_c"],
                                                            ctrl)) <= 1e-9
    z = np.load(next(out.glob("verify_sweep*.npz")))
    assert np.all(np.isnan(z["max_real"]))
    assert np.array_equal(z["stable"], z["spectral_radius"] + z["noise_floor"] < 1)


def _digital_continuous_line(e):
    """digital's continuous-loop line: the abscissa with its noise floor, the verdict
    and the certificate's bound, the same numbers as verify on that plant."""
    out = e["t"] / "dg"
    r = run("digital", e["dd"], "--dt", "1e-5", "--nc", "80", "--no-plot", "--out", out)
    assert r.exit_code == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if "continuous loop" in x)
    assert "noise floor" in line and "certificate (holds" in line and "proves max Re <=" in line
    v = run("verify", e["dd"], "--nc", "80", "--no-plot", "--out", e["t"] / "dgv")
    assert v.exit_code == 0, v.stderr
    vj = json.loads(next((e["t"] / "dgv").glob("verify_nc80*.json")).read_text())
    dj = json.loads((out / "digital.json").read_text())["continuous_loop"]
    assert abs(dj["max_real"] - vj["max_real"]) <= vj["noise_floor"]
    assert dj["certificate"]["abscissa_bound"] == pytest.approx(
        vj["loop"]["certificate"]["abscissa_bound"], rel=1e-6)
    # the abscissa itself, by numpy's eigenvalues of the loop assembled here
    P = phsdesign.build_plant(phsdesign.load_config(e["damped"]), 80)
    k = C.load(e["dd"] / "controller.npz")
    Acl = np.block([[P.A, -P.B @ k.Cc], [k.By @ P.C, k.Ac]])
    assert abs(np.linalg.eigvals(Acl).real.max() - dj["max_real"]) <= 10 * dj["noise_floor"]


def _tustin_round_off(e):
    """Inside the bounds, a Tustin discretization of a PR controller judged "not PR"
    says why: the bilinear map keeps positive realness; the rest is round-off."""
    r = run("digital", e["d"], "--dt", "50", "--nc", "40", "--no-plot", "--out",
            e["t"] / "tr")
    assert r.exit_code in (0, 1), r.stderr
    line = next(x for x in r.stdout.splitlines() if x.strip().startswith("tustin"))
    assert "not PR" not in line or "round-off" in r.stdout


def _exact_lines(e):
    """exact prints the refined loops' abscissae with noise floor and certificate, and
    the PDE loop's abscissa with its error estimate."""
    r = run("exact", e["d"], "--no-plot", "--out", e["t"] / "ex")
    assert r.exit_code == 0, r.stdout + r.stderr
    refined = [x for x in r.stdout.splitlines() if "refined n =" in x]
    assert len(refined) == 3 and all("noise floor" in x and "certificate holds" in x
                                     for x in refined)
    band = next(x for x in r.stdout.splitlines() if "max Re in the band" in x)
    assert "error estimate" in band
    js = json.loads((e["t"] / "ex" / "exact.json").read_text())
    poles = np.array(js["closed_loop_poles"])
    est = np.array(js["closed_loop_pole_error_estimate"])
    assert js["closed_loop_abscissa_bound"] == pytest.approx(float(np.max(poles[:, 0] + est)))
    assert js["stable_in_band"] == bool(np.max(poles[:, 0] + est) < 0)


CLASS5 = [
    ("exact --omega 1:1e300:10", lambda e: one_line(run(
        "exact", e["d"], "--omega", "1:1e300:10", "--force", "--no-plot", "--out",
        e["t"] / "o"), 2, "--omega", "frequencies up to", "rad/s")),
    ("exact --omega 1e-300:1:10", lambda e: one_line(run(
        "exact", e["d"], "--omega", "1e-300:1:10", "--no-plot", "--out", e["t"] / "o"), 2,
        "--omega", "frequencies from")),
    ("exact --line 1e300", lambda e: one_line(run(
        "exact", e["d"], "--line", "1e300", "--no-plot", "--out", e["t"] / "o"), 2,
        "--line", "[1e-06, 1]")),
    ("exact --band 1e30 --force", lambda e: one_line(run(
        "exact", e["d"], "--band", "1e30", "--force", "--no-plot", "--out", e["t"] / "o"), 2,
        "--band", "a band up to")),
    ("verify --exact --exact-band 0", lambda e: one_line(run(
        "verify", e["d"], "--exact", "--exact-band", "0", "--no-plot", "--out",
        e["t"] / "o"), 2, "--exact-band", "> 0")),
    ("verify --exact-band without --exact", lambda e: one_line(run(
        "verify", e["d"], "--exact-band", "1e6", "--no-plot", "--out", e["t"] / "o"), 2,
        "--exact-band", "only with --exact")),
    ("verify --band on the dense route", lambda e: one_line(run(
        "verify", e["d"], "--band", "1e6", "--no-plot", "--out", e["t"] / "o"), 2,
        "--band", "sparse")),
    ("digital --prewarp without tustin-prewarp", lambda e: one_line(run(
        "digital", e["d"], "--dt", "1e-5", "--prewarp", "100", "--nc", "40", "--no-plot",
        "--out", e["t"] / "o"), 2, "--prewarp", "tustin-prewarp")),
    ("digital --dt 5e-324", lambda e: one_line(run(
        "digital", e["d"], "--dt", "5e-324", "--nc", "40", "--no-plot", "--out",
        e["t"] / "o"), 2, "--dt", "a sample time in [")),
    ("digital --dt 1000 (Tustin 'not PR' by round-off)", lambda e: one_line(run(
        "digital", e["d"], "--dt", "1000", "--nc", "40", "--no-plot", "--out",
        e["t"] / "o"), 2, "--dt", "round-off")),
    ("digital: Tustin 'not PR' inside the bounds says why", _tustin_round_off),
    ("robust on a discrete controller", _robust_discrete),
    ("verify --sweep of a discrete controller", _verify_discrete_sweep),
    ("digital's continuous loop: noise floor and certificate", _digital_continuous_line),
    ("exact's eigenvalue verdicts: noise floor, certificate, error estimate", _exact_lines),
]


@pytest.mark.parametrize("case, check", CLASS5, ids=[c[0] for c in CLASS5])
def test_nonsense_refused_and_numbers_right(env, case, check):
    check(env)


# ---------------------------------------------------------------- leftovers of issue 21
# Paths that a config or a sweep file names, checked before the file system sees them.
def _design_k(tmp_path, k):
    return ["design", write_config(tmp_path, f"plant: {{model: wave, n_c: 20}}\n"
                                             f"design: {{K: {k}}}\n", "k.yaml"),
            "--no-plot", "--out", tmp_path / "o"]


def _sweep_config(tmp_path, cfg):
    sweep = write_config(tmp_path, f"config: {cfg}\ngrid: {{design.R_c: [1, 2]}}\n",
                         "sweep.yaml")
    return ["sweep", sweep, "--jobs", "1", "--out", tmp_path / "o"]


PATHS_IN_FILES = [
    ("design.K with a long component",
     lambda t: _design_k(t, f"{LONG}.npy"), ("design.K", f"at most {NAME_MAX} bytes")),
    ("design.K: a long component in a folder",
     lambda t: _design_k(t, f"/tmp/{LONG}/K.npy"), ("design.K", f"at most {NAME_MAX} bytes")),
    ("design.K longer than PATH_MAX",
     lambda t: _design_k(t, "a/" * 2100 + "K.npy"), ("design.K", "PATH_MAX")),
    ("a sweep file's config with a long component",
     lambda t: _sweep_config(t, f"{LONG}.yaml"),
     ("sweep.yaml: config", f"at most {NAME_MAX} bytes")),
    ("a sweep file's config, absolute, with a long component",
     lambda t: _sweep_config(t, f"/tmp/{LONG}/beam.yaml"),
     ("sweep.yaml: config", f"at most {NAME_MAX} bytes")),
    ("a sweep file's config that is no path",
     lambda t: _sweep_config(t, "5"), ("sweep.yaml: config", "a path to a config YAML")),
    ("a sweep grid setting design.K to a long path",
     lambda t: ["sweep", BEAM, "--grid", f"design.K={LONG}.npy", "--jobs", "1", "--out",
                t / "o"], ("design.K", f"at most {NAME_MAX} bytes")),
]


@pytest.mark.parametrize("case, args, fragments", PATHS_IN_FILES,
                         ids=[c[0] for c in PATHS_IN_FILES])
def test_paths_in_config_files(tmp_path, case, args, fragments):
    result = run(*args(tmp_path))
    if case.startswith("a sweep grid"):
        # a point that fails is recorded with its reason, the sweep goes on
        assert result.exit_code != 4 and "internal error" not in result.output, result.output
        rows = list(csv.DictReader((tmp_path / "o" / "sweep.csv").open()))
        assert rows and all(r["status"] == "invalid" and all(f in r["reason"] for f in
                                                            fragments) for r in rows), rows
        return
    one_line(result, 2, *fragments)


def test_design_npz_declaring_huge_arrays_is_refused_unread(env, tmp_path, monkeypatch):
    """A design folder whose design.npz declares 100000 x 100000 arrays (headers only,
    as compressed zeros would look) is refused by the sizes it declares, before np.load
    reads it."""
    folder = tmp_path / "huge"
    folder.mkdir()
    (folder / "config.yaml").write_text((env["d"] / "config.yaml").read_text())
    n = 100_000
    _npz_declaring(folder / "design.npz", {
        **dict.fromkeys(("J", "R", "Q", "Ac", "Qc", "Jc", "Rc"), (n, n)),
        "B": (n, 2), "K": (2, n), "L": (n, 2), "Bc": (n, 2), "alpha": ()})
    calls = []

    def no_load(*a, **k):
        calls.append(a)
        raise KeyboardInterrupt("np.load reached")  # not caught as a corrupt file

    monkeypatch.setattr(np, "load", no_load)
    line = one_line(run("verify", folder, "--nc", "40", "--no-plot", "--out", tmp_path / "o"),
                    2, "design.npz", f"declaring order {n}", "GiB")
    assert not calls, line


def test_robust_discrete_prints_spectral_radius(env, tmp_path):
    """robust on a discrete controller prints the worst spectral radius with its noise
    floor (the sampled loop built here with scipy's expm), not a max Re lambda; the
    figure's axis names ln(rho)/dt, the quantity it plots for a sampled loop."""
    from phsdesign.plots.robust import abscissa_label

    out = tmp_path / "rob"
    r = run("robust", env["dt"], "--config", BEAM, "--nc", "40", "--samples", "2", "--spread",
            "0", "--jobs", "1", "--no-plot", "--out", out)
    assert r.exit_code == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if x.strip().startswith("controller"))
    assert "max Re lambda" not in line and "noise floor" in line, line
    rho = float(line.split("worst spectral radius")[1].split(",")[0])
    ref = _sampled_radius(BEAM, 40, C.load(env["dt"]))
    assert abs(rho - ref) <= 1e-8, (line, ref)
    assert "rho" in abscissa_label([{"domain": "discrete"}])
    assert "Re" not in abscissa_label([{"domain": "discrete"}])
    assert "Re" in abscissa_label([{"domain": "continuous"}])
    assert "rho" not in abscissa_label([{"domain": "continuous"}])
    mixed = abscissa_label([{"domain": "continuous"}, {"domain": "discrete"}])
    assert "Re" in mixed and "rho" in mixed


def _numbers(text):
    import re

    return [float(x) for x in re.findall(r"[-+]?\d+\.\d+(?:e[-+]\d+)?", text)]


def test_design_prints_noise_floors(tmp_path):
    """design's spectral abscissa line gives every abscissa its noise floor, stored in
    design.json next to the abscissae. The beam is lossless: the eigenvalues of A lie
    on the imaginary axis, so its computed abscissa must lie within its noise floor of
    0; A - BK and A - LC are Hurwitz well beyond theirs."""
    out = tmp_path / "d"
    r = run("design", BEAM, "--out", out, "--no-plot")
    assert r.exit_code == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if x.startswith("spectral abscissa"))
    assert line.count("noise floor") == 3, line
    s = json.loads((out / "design.json").read_text())
    sa, nf = s["spectral_abscissa"], s["spectral_abscissa_noise_floor"]
    assert set(sa) == {"A", "A_BK", "A_LC", "Ac"} and set(nf) == {"A", "A_BK", "A_LC"}
    z = np.load(out / "design.npz")
    assert abs(np.linalg.eigvals(z["A"]).real.max()) <= nf["A"]
    for key in ("A_BK", "A_LC"):
        assert 0 < nf[key] < -sa[key]
    # each printed floor is the stored one
    printed = _numbers(line)
    for key in ("A", "A_BK", "A_LC"):
        assert any(abs(p - nf[key]) <= 0.05 * nf[key] for p in printed), (key, line)


def test_reduce_prints_noise_floor_and_certificate(env, tmp_path):
    """reduce's verdict line: the loop's abscissa with its noise floor and the
    certificate, the abscissa checked against numpy's eigenvalues of the loop of the
    reduced controller assembled here."""
    out = tmp_path / "red"
    r = run("reduce", env["d"], "--order", "8", "--nc", "40", "--no-plot", "--out", out)
    assert r.exit_code == 0, r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if "plant n = 40:" in x)
    assert "noise floor" in line and "certificate (holds" in line, line
    a, floor = _numbers(line.split("max Re lambda =")[1])[:2]
    P = phsdesign.build_plant(phsdesign.load_config(BEAM), 40)
    k = C.load(out / "controller.npz")
    Acl = np.block([[P.A, -P.B @ k.Cc], [k.By @ P.C, k.Ac]])
    assert abs(np.linalg.eigvals(Acl).real.max() - a) <= 10 * floor + 1e-4 * abs(a)
    js = json.loads((out / "reduce.json").read_text())
    assert js["certificate_abscissa_bound"] is not None and not any(
        k.startswith("_") for k in js)


def test_verify_exact_line_has_error_estimate_and_bound(env, tmp_path):
    """verify --exact prints the PDE loop's abscissa with its error estimate and the
    bound the roots prove; the bound is at least the abscissa plus its estimate."""
    r = run("verify", env["d"], "--nc", "40", "--exact", "--no-plot", "--out", tmp_path / "v")
    assert r.exit_code in (0, 1), r.stdout + r.stderr
    line = next(x for x in r.stdout.splitlines() if "PDE (exact)" in x)
    assert "error estimate" in line and "Re + estimate <=" in line, line
    js = json.loads(next((tmp_path / "v").glob("verify_nc40*.json")).read_text())
    e = js["exact"]
    assert e["abscissa_bound"] >= e["abscissa_in_band"] + e["abscissa_error_estimate"]
    assert e["stable_in_band"] == (e["certified"] and e["abscissa_bound"] < 0)
    assert ("stable in the band" in line) == e["stable_in_band"]
