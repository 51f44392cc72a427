"""`phsdesign digital`: discretized controllers and the sampled-data loop.

References from outside the code under test: python-control's ``sample_system`` (the
discrete controller as a transfer function on the unit circle); loops assembled by hand
from scipy's ``cont2discrete``; the exact discrete energy balance of the implicit
midpoint rule; exp(abscissa dt) of the continuous loop as dt -> 0.
"""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.io
import scipy.signal
from typer.testing import CliRunner

import phsdesign
from phsdesign import files
from phsdesign.analysis import digital as D
from phsdesign.analysis.loop import closed_loop, discrete_loop
from phsdesign.cli import app
from phsdesign.controller import load
from phsdesign.synthesis.digital import discretize, dominant_frequency

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
KV = "plant.damping={kelvin_voigt: {shear: 1e-7, bending: 1e-7}}"
runner = CliRunner()


def _G(c, z):
    return c.Cc @ np.linalg.solve(z * np.eye(c.n) - c.Ac, np.hstack([c.By, c.Br])) + \
        np.hstack([c.Dc, c.Dr])


@pytest.mark.parametrize("method, pc", [("zoh", "zoh"), ("tustin", "tustin"),
                                        ("tustin-prewarp", "tustin")])
def test_matches_python_control_sample_system(beam1, method, pc):
    c = beam1.controller()
    dt = 1e-5
    kw = {}
    if method == "tustin-prewarp":
        w0 = dominant_frequency(c, dt)
        kw["prewarp_frequency"] = w0
    ref = control.sample_system(c.ss(), dt, method=pc, **kw)
    cd = discretize(c, dt, method)
    assert cd.dt == dt
    for th in (0.01, 0.3, 1.0, 2.5, np.pi - 1e-3):
        z = np.exp(1j * th)
        G_ref = ref(z)
        assert np.allclose(_G(cd, z), G_ref, rtol=1e-8, atol=1e-10 * np.abs(G_ref).max())


def test_prewarp_matches_at_the_prewarp_frequency(beam1):
    c = beam1.controller()
    dt = 2e-4
    w0 = 5000.0
    cd = discretize(c, dt, "tustin-prewarp", prewarp=w0)
    Gc = c.Cc @ np.linalg.solve(1j * w0 * np.eye(c.n) - c.Ac, c.By)
    Gd = cd.Cc @ np.linalg.solve(np.exp(1j * w0 * dt) * np.eye(cd.n) - cd.Ac, cd.By) + cd.Dc
    assert np.allclose(Gd, Gc, rtol=1e-7)


def test_tustin_is_a_discrete_port_hamiltonian_system(beam1):
    """H(x[k+1]) - H(x[k]) = dt (y[k]^T u[k] - e_bar^T R e_bar), exactly, for scipy's
    bilinear realization (the implicit midpoint rule with u held)."""
    c = beam1.controller()
    ph = c.ph
    dt = 1e-5
    cd = discretize(c, dt, "tustin")
    rng = np.random.default_rng(0)
    Q = ph.Qc
    for _ in range(5):
        x = rng.standard_normal(c.n) / np.sqrt(np.diag(Q))
        u = rng.standard_normal(c.m)
        x1 = cd.Ac @ x + cd.By @ u
        y = cd.Cc @ x + cd.Dc @ u
        xb = 0.5 * (x + x1)
        eb = Q @ xb
        dH = 0.5 * x1 @ Q @ x1 - 0.5 * x @ Q @ x
        rhs = dt * (y @ u - eb @ ph.Rc @ eb)
        scale = 0.5 * (abs(x1 @ Q @ x1) + abs(x @ Q @ x))
        assert abs(dH - rhs) <= 1e-11 * scale


def _hand_loop(P, cd):
    Phi, Gam, *_ = scipy.signal.cont2discrete((P.A, P.B, P.C, np.zeros((P.m, P.m))), cd.dt,
                                              method="zoh")
    return np.block([[Phi - Gam @ cd.Dc @ P.C, -Gam @ cd.Cc], [cd.By @ P.C, cd.Ac]])


@pytest.mark.parametrize("damped", [False, True])
def test_lossless_never_stable_damped_sometimes(beam1, damped):
    """The lossless refined beam: unstable at every dt tried, for ZOH and Tustin; with
    Kelvin-Voigt damping of 1e-7 s: stable at dt = 1e-5 for both. The radius is that of
    a loop assembled by hand."""
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", [KV] if damped else [])
    P = phsdesign.build_plant(cfg, 120)
    for dt in (1e-6, 1e-5, 1e-4):
        for m in ("zoh", "tustin"):
            lp = D.digital_loop(P, beam1.controller(), dt, m, with_passivity=False)
            rad = np.abs(np.linalg.eigvals(_hand_loop(P, lp.controller))).max()
            assert abs(lp.radius - rad) <= 1e-10
            if not damped:
                assert rad > 1 and not lp.stable
            elif dt == 1e-5:
                assert rad < 1 and lp.stable


def test_delay_loop_is_the_hand_built_one(beam1):
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", [KV])
    P = phsdesign.build_plant(cfg, 40)
    cd = discretize(beam1.controller(), 1e-5, "tustin")
    A, B = discrete_loop(P, cd, delay=1)
    Phi, Gam, *_ = scipy.signal.cont2discrete((P.A, P.B, P.C, np.zeros((2, 2))), 1e-5)
    n, nc, m = P.n, cd.n, 2
    hand = np.zeros((n + nc + m, n + nc + m))
    hand[:n, :n], hand[:n, n + nc:] = Phi, Gam
    hand[n:n + nc, :n], hand[n:n + nc, n:n + nc] = cd.By @ P.C, cd.Ac
    hand[n + nc:, :n], hand[n + nc:, n:n + nc] = -cd.Dc @ P.C, -cd.Cc
    assert np.allclose(A, hand, rtol=1e-10, atol=1e-12 * np.abs(hand).max())
    assert np.array_equal(B, np.vstack([np.zeros((n, m)), cd.Br, np.eye(m) - cd.Dr]))


def test_radius_tends_to_exp_abscissa_dt(beam1):
    """On the damped beam the continuous loop is exponentially stable; the sampled loop's
    log(radius) / dt tends to its abscissa at order 1 in dt."""
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", [KV])
    P = phsdesign.build_plant(cfg, 80)
    c = beam1.controller()
    a = np.linalg.eigvals(closed_loop(P, c)[0]).real.max()
    dts = np.array([4e-7, 2e-7, 1e-7])
    err = [abs(np.log(D.digital_loop(P, c, dt, "zoh", with_passivity=False).radius) / dt - a)
           for dt in dts]
    order = np.polyfit(np.log(dts), np.log(err), 1)[0]
    assert err[-1] < 0.05 * abs(a) and 0.7 < order < 1.3, (err, a)


def test_unstable_mode_is_named_above_nyquist(beam1):
    """Design 1 on the lossless n = 200 beam at dt = 1e-5 (ZOH): the growing mode is the
    continuous loop's eigenvalue lambda with e^(lambda dt) at the dominant z, above the
    Nyquist frequency."""
    res = D.digital(beam1, 1e-5, ("zoh",), n_c=200)
    u = res.loops[0].unstable_mode
    assert u is not None and u["radius"] > 1 and u["above_nyquist"]
    assert u["frequency"] > np.pi / 1e-5
    lam = complex(*u["continuous_eigenvalue"])
    z = complex(*u["z"])
    assert abs(np.exp(lam * 1e-5) - z) < 5e-2 * abs(z)  # sampling moves it: the nearest
    assert res.lossless and res.message() and "plant.damping" in res.message()


@pytest.mark.parametrize("config", ["beam.yaml", "euler_bernoulli.yaml", "wave.yaml",
                                    "general_string.yaml"])
def test_the_lossless_hint_suggests_damping_its_model_takes(config):
    """The hint's example, applied to a lossless plant of its model, is accepted and
    makes the plant damped (R != 0); the Euler-Bernoulli beam has no shear to damp."""
    import shlex

    cfg = phsdesign.load_config(CONFIGS / config)
    model = cfg["plant"]["model"]
    hint = D.lossless_hint(model)
    if model == "general":  # no --set: the general class's damping is its G0
        assert "G0" in hint
        return
    (arg,) = [a for a in shlex.split(hint.split("e.g. ")[1]) if a.startswith("plant.")]
    base = phsdesign.load_config(CONFIGS / config, ["plant.damping={}"])
    assert not phsdesign.build_plant(base, 40).R.any()
    damped = phsdesign.build_plant(phsdesign.load_config(CONFIGS / config, [arg]), 40)
    assert np.abs(damped.R).max() > 0


def test_sweep_and_bisection(beam1):
    cfg = phsdesign.load_config(CONFIGS / "beam.yaml", [KV])
    P = phsdesign.build_plant(cfg, 80)
    c = beam1.controller()
    dts = np.geomspace(1e-6, 1e-4, 8)
    sw = D.sweep_dt(P, c, dts, ("zoh",))
    mx = sw["max_dt"]["zoh"]
    st = sw["stable"]["zoh"]
    i = int(np.flatnonzero(~st)[0])
    assert np.all(st[:i]) and dts[i - 1] <= mx < dts[i]
    assert D.digital_loop(P, c, mx, "zoh", with_passivity=False).stable
    assert not D.digital_loop(P, c, mx * (1 + D.BISECT_RTOL) ** 2, "zoh",
                              with_passivity=False).stable or mx * 1.02 >= dts[i]


def test_cli_digital_contract(beam1, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    files.write_design(beam1, tmp_path / "d", plot=False, update_latest=False)
    res = runner.invoke(app, ["digital", "d", "--dt", "1e-5", "--method", "all", "--nc",
                              "80", "--set", KV, "--sweep-dt", "1e-6:1e-4:6", "--mat"])
    assert res.exit_code == 0, res.stdout + res.stderr
    js = json.loads((tmp_path / "d" / "digital.json").read_text())
    for k in ("dt", "method", "delay", "plant_n_c", "spectral_radius", "noise_floor",
              "stable", "positive_real", "max_dt"):
        assert k in js, k
    assert set(js["max_dt"]) == {"zoh", "tustin", "tustin-prewarp"}
    c = load(tmp_path / "d" / "controller_dt.npz")
    assert c.dt == 1e-5 and c.n == 80
    m = scipy.io.loadmat(tmp_path / "d" / "controller_dt.mat")
    assert float(m["Ts"].ravel()[0]) == 1e-5
    assert (tmp_path / "d" / "digital.png").is_file()
    # the lossless plant: exit 1 and the hint
    res = runner.invoke(app, ["digital", "d", "--dt", "1e-5", "--nc", "80", "--no-plot"])
    assert res.exit_code == 1 and "plant.damping" in res.stdout


@pytest.mark.parametrize("args, needle", [
    (["--dt", "0"], "--dt"),
    (["--dt", "-1e-5"], "--dt"),
    (["--dt", "1e-5", "--method", "euler"], "--method"),
    (["--dt", "1e-5", "--delay", "2"], "--delay"),
    (["--dt", "1e-5", "--sweep-dt", "1e-3:1e-6:10"], "--sweep-dt"),
])
def test_cli_digital_bad_input(beam1, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    files.write_design(beam1, tmp_path / "d", plot=False, update_latest=False)
    res = runner.invoke(app, ["digital", "d", *args, "--nc", "40", "--no-plot"])
    assert res.exit_code == 2, res.stdout
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0]


def test_simulate_dt_controller(beam1, tmp_path, monkeypatch):
    """--dt-controller: the sampled-data loop beside the continuous controller; a sample
    time above t_end is bad input."""
    monkeypatch.chdir(tmp_path)
    files.write_design(beam1, tmp_path / "d", plot=False, update_latest=False)
    res = runner.invoke(app, ["simulate", "d", "--dt-controller", "1e-5", "--t-end", "0.01",
                              "--set", KV, "--out", "s", "--no-plot"])
    assert res.exit_code == 0, res.stdout + res.stderr
    js = json.loads((tmp_path / "s" / "simulation_nc200.json").read_text())
    assert js["compare"][0]["controller"]["dt"] == 1e-5
    res = runner.invoke(app, ["simulate", "d", "--dt-controller", "1.0", "--t-end", "0.01",
                              "--no-plot"])
    assert res.exit_code == 2
