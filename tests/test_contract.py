"""Any controller, any plant: the controller contract, controllers from elsewhere, the
passivity test and the sampled-data loop.

References come from outside the code under test:
- the design's own arrays (design.npz) for the controller.npz round trip;
- python-control's ``feedback`` interconnection for an external controller saved as
  MATLAB .mat, and a loop assembled by hand in the test;
- transfer functions whose positive realness is known in closed form (1/(s + 1) is
  SPR; s/(s + 1) is PR but not SPR; (s + 3)/((s + 1)(s + 2)) is weakly SPR only;
  1/((s + 1)(s + 2)) is not PR), and an independent frequency sweep of
  lambda_min(G(jw) + G(jw)^H) written here;
- scipy's ``cont2discrete`` for the sampled-data loop, whose eigenvalues must tend to
  exp(lambda dt) of the continuous loop at order 1 in dt.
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
from phsdesign.analysis import verify as V
from phsdesign.analysis.loop import closed_loop, discrete_loop
from phsdesign.analysis.passivity import cayley, passivity
from phsdesign.cli import app
from phsdesign.controller import Controller, check_ports, load, mat_arrays, save
from phsdesign.errors import ConfigError
from phsdesign.spec.config import config_hash
from phsdesign.synthesis.lqg import lqg_controller

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
runner = CliRunner()


@pytest.fixture(scope="module")
def string():
    """The damped string of the general class (G0 > 0), R_c auto."""
    return phsdesign.design(phsdesign.load_config(CONFIGS / "general_string.yaml"))


def _one_line(res):
    lines = [s for s in res.stderr.strip().splitlines() if s.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ")
    return lines[0]


def siso(num, den, dt=0.0):
    """A SISO controller from a transfer function (scipy's controllable realization)."""
    A, B, C, D = scipy.signal.tf2ss(num, den)
    return Controller(Ac=A, By=B, Br=np.zeros_like(B), Cc=C, Dc=D, dt=dt)


def grid_min_eig(ctrl, w):
    """min over w of lambda_min(G(jw) + G(jw)^H), by plain linear solves."""
    out = []
    for wk in w:
        s = np.exp(1j * wk * ctrl.dt) if ctrl.dt else 1j * wk
        G = ctrl.Cc @ np.linalg.solve(s * np.eye(ctrl.n) - ctrl.Ac, ctrl.By) + ctrl.Dc
        out.append(np.linalg.eigvalsh(G + G.conj().T)[0])
    return np.array(out)


# ------------------------------------------------------------------ the contract
def test_design_writes_the_contract(beam1, tmp_path):
    """controller.npz: A_c = A - BK - LC, B_y = L, B_r = B, C_c = K, D_c = 0, dt = 0,
    the port-Hamiltonian form, names; numpy.load without pickles reads it."""
    out = files.write_design(beam1, tmp_path / "d", plot=False, update_latest=False)
    P = beam1.plant
    with np.load(out["controller"], allow_pickle=False) as z:
        assert np.array_equal(z["Ac"], P.A - P.B @ beam1.K - beam1.L @ P.C)
        assert np.array_equal(z["By"], beam1.L) and np.array_equal(z["Br"], P.B)
        assert np.array_equal(z["Cc"], beam1.K) and not np.any(z["Dc"])
        assert float(z["dt"]) == 0.0
        for k in ("Jc", "Rc", "Qc", "Bc"):
            assert np.array_equal(z[k], getattr(beam1.ph, k))
        assert list(z["ports"]) == ["force", "torque"]
        assert list(z["input_names"]) == ["velocity", "angular_velocity"]
        assert str(z["kind"]) == "spr-ph"
    # the structural identities of the contract hold to round-off
    c = load(out["controller"])
    ph = c.ph
    assert np.linalg.norm(c.Ac - (ph.Jc - ph.Rc) @ ph.Qc) < 1e-13 * np.linalg.norm(c.Ac)
    assert np.linalg.norm(c.Cc - ph.Bc.T @ ph.Qc) < 1e-10 * np.linalg.norm(c.Cc)
    # Design.controller() is the same object, controller_ss() its state space
    d = beam1.controller()
    for k in ("Ac", "By", "Br", "Cc", "Dc"):
        assert np.array_equal(getattr(d, k), getattr(c, k))
    sys = beam1.controller_ss()
    assert np.array_equal(sys.B, np.hstack([d.By, d.Br])) and np.array_equal(sys.C, d.Cc)


def test_controller_npz_verifies_like_design_npz(beam1, tmp_path):
    """design -> controller.npz -> verify gives the eigenvalues of the design.npz path,
    to round-off (here bit for bit: the same matrices)."""
    folder = tmp_path / "d"
    files.write_design(beam1, folder, plot=False, update_latest=False)
    a = V.verify(folder, 200)
    b = V.verify(folder / "controller.npz", 200)
    ea, eb = np.sort_complex(a.loop.spectrum.eig), np.sort_complex(b.loop.spectrum.eig)
    assert np.max(np.abs(ea - eb)) <= np.max(a.loop.spectrum.bounds)
    assert a.verdict == b.verdict == V.VERDICT_STABLE
    assert b.loop.certificate["holds"]


def test_round_trip_and_mat_export(beam1, tmp_path):
    c = beam1.controller()
    save(c, tmp_path / "c.npz")
    c2 = load(tmp_path / "c.npz")
    for k in ("Ac", "By", "Br", "Cc", "Dc"):
        assert np.array_equal(getattr(c, k), getattr(c2, k))
    assert c2.ph is not None and c2.ports == c.ports and c2.name == c.name
    scipy.io.savemat(tmp_path / "c.mat", mat_arrays(c))
    c3 = load(tmp_path / "c.mat")
    assert np.array_equal(c3.Ac, c.Ac) and np.array_equal(c3.Br, c.Br)
    assert c3.ph is None and c3.ports == ()


def test_python_control_controller_from_mat_agrees_with_feedback(beam1, tmp_path):
    """An external controller written by python-control (here a decentralised
    2-state SPR law per port, k/(s + a)), saved with scipy.io.savemat, verified with
    --config: its closed-loop eigenvalues are python-control's feedback(P, K)."""
    k = control.tf([[[2.0], [0.0]], [[0.0], [0.5]]], [[[1.0, 50.0], [1.0]],
                                                         [[1.0], [1.0, 80.0]]])
    K = control.ss(k)
    scipy.io.savemat(tmp_path / "k.mat", {"A": K.A, "B": K.B, "C": K.C, "D": K.D})
    res = runner.invoke(app, ["verify", str(tmp_path / "k.mat"), "--config",
                              str(CONFIGS / "beam.yaml"), "--nc", "120",
                              "--out", str(tmp_path / "out"), "--no-plot"])
    assert res.exit_code == 0, res.stdout + res.stderr
    with np.load(tmp_path / "out" / "verify_nc120_k.npz") as z:
        ours = z["eig_closed_loop"]
        bounds = z["eig_error_bound"]
    Ph = phsdesign.build_plant(beam1.config, 120)
    plant = control.ss(Ph.A, Ph.B, Ph.C, np.zeros((2, 2)))
    ref = np.linalg.eigvals(control.feedback(plant, K, sign=-1).A)
    for lam, b in zip(ours, bounds, strict=True):
        assert np.min(np.abs(ref - lam)) <= b + 1e-9 * abs(lam)
    js = json.loads((tmp_path / "out" / "verify_nc120_k.json").read_text())
    assert js["verdict"] == V.VERDICT_EIG_ONLY  # no port-Hamiltonian form, no certificate
    assert js["passivity"]["strictly_positive_real"] is True
    # the hand-built loop of the contract: u = r - y_c, y_c = C_c x_c + D_c y
    c = load(tmp_path / "k.mat")
    A_hand = np.block([[Ph.A - Ph.B @ c.Dc @ Ph.C, -Ph.B @ c.Cc], [c.By @ Ph.C, c.Ac]])
    assert np.array_equal(closed_loop(Ph, c)[0], A_hand)


def test_controller_ss_layout_in_mat(beam1, tmp_path):
    """B = [B_y, B_r] with D = [D_c, 0] (the layout of Controller.ss()) is read too."""
    sys = beam1.controller_ss()
    scipy.io.savemat(tmp_path / "k.mat", {"A": sys.A, "B": sys.B, "C": sys.C, "D": sys.D})
    c = load(tmp_path / "k.mat")
    assert np.array_equal(c.By, beam1.L) and np.array_equal(c.Br, beam1.plant.B)


# ------------------------------------------------------------------ bad files
def _npz(path, **arrays):
    np.savez(path, **arrays)
    return path


def _good(n=3, m=1):
    rng = np.random.default_rng(0)
    return {"Ac": -np.eye(n), "By": rng.standard_normal((n, m)), "Br": np.zeros((n, m)),
            "Cc": rng.standard_normal((m, n)), "Dc": np.zeros((m, m)), "dt": 0.0}


@pytest.mark.parametrize("mutate, needle", [
    (lambda a: a.pop("Cc"), "missing ['Cc']"),
    (lambda a: a.update(By=np.zeros((4, 1))), "By of shape (3, 1)"),
    (lambda a: a.update(Ac=np.full((3, 3), np.nan)), "finite entries in Ac"),
    (lambda a: a.update(dt=-1.0), "dt = 0"),
    (lambda a: a.update(extra=np.ones(2)), "unknown keys ['extra']"),
    (lambda a: a.update(Jc=np.zeros((3, 3))), "all of ['Jc', 'Rc', 'Qc', 'Bc']"),
    (lambda a: a.update(Ac=np.array(["a", "b"])), "a real numeric array Ac"),
    (lambda a: a.update(dt=np.ones(2)), "dt: a scalar"),
])
def test_bad_controller_files_exit_2(tmp_path, mutate, needle):
    a = _good()
    mutate(a)
    p = _npz(tmp_path / "c.npz", **a)
    res = runner.invoke(app, ["verify", str(p), "--config", str(CONFIGS / "wave.yaml"),
                              "--nc", "20"])
    assert res.exit_code == 2
    line = _one_line(res)
    assert needle in line and str(p) in line


def test_inconsistent_ph_form_and_pickles_exit_2(wave, tmp_path):
    arr = wave.controller().arrays()
    arr["Rc"] = arr["Rc"] * 1.01  # breaks A_c = (J_c - R_c) Q_c
    p = tmp_path / "c.npz"
    np.savez(p, **arr)
    res = runner.invoke(app, ["verify", str(p), "--nc", "20"])
    assert res.exit_code == 2 and "Ac = (Jc - Rc) Qc" in _one_line(res)
    arr = wave.controller().arrays()
    arr["Qc"] = -arr["Qc"]
    np.savez(p, **arr)
    res = runner.invoke(app, ["verify", str(p), "--config", str(CONFIGS / "wave.yaml"),
                              "--nc", "20"])
    assert res.exit_code == 2 and "Qc positive definite" in _one_line(res)
    np.savez(p, Ac=np.array([object()], dtype=object))
    res = runner.invoke(app, ["verify", str(p), "--config", str(CONFIGS / "wave.yaml")])
    assert res.exit_code == 2 and "allow_pickle" in _one_line(res)


def test_ports_and_missing_plant_exit_2(beam1, tmp_path):
    p = tmp_path / "k.mat"
    scipy.io.savemat(p, {k: v for k, v in mat_arrays(beam1.controller()).items()
                         if k in "ABCD"})
    res = runner.invoke(app, ["verify", str(p), "--nc", "200"])
    assert res.exit_code == 2 and "--config" in _one_line(res)
    res = runner.invoke(app, ["verify", str(p), "--config", str(CONFIGS / "wave.yaml"),
                              "--nc", "20"])
    line = _one_line(res)
    assert res.exit_code == 2 and "2 actuated port(s)" in line and "1 port(s)" in line
    scipy.io.savemat(p, {"A": np.eye(2), "B": np.ones((2, 1))})
    res = runner.invoke(app, ["verify", str(p), "--config", str(CONFIGS / "wave.yaml")])
    assert res.exit_code == 2 and "missing ['C', 'D']" in _one_line(res)
    # named ports must match by name as well as by number
    c = beam1.controller()
    with pytest.raises(ConfigError, match="ports"):
        check_ports(c, ("torque", "force"))


# ------------------------------------------------------------------ passivity
@pytest.mark.parametrize("num, den, pr, spr", [
    ([1.0], [1.0, 1.0], True, True),               # 1/(s+1): SPR
    ([1.0, 2.0], [1.0, 1.0], True, True),          # (s+2)/(s+1): SPR, D > 0
    ([1.0, 0.0], [1.0, 1.0], True, False),         # s/(s+1): Re G(0) = 0, PR only
    ([1.0, 3.0], [1.0, 3.0, 2.0], True, False),    # weakly SPR: lim w^2 Re G = 0
    ([1.0], [1.0, 3.0, 2.0], False, False),        # relative degree 2: not PR
    ([-1.0], [1.0, 1.0], False, False),            # -1/(s+1)
    ([1.0], [1.0, -1.0], False, False),            # unstable pole
])
def test_passivity_of_hand_made_cases(num, den, pr, spr):
    r = passivity(siso(num, den))
    assert (r.positive_real, r.strictly_positive_real) == (pr, spr), r.reasons
    # the independent grid agrees in sign where the property is strict
    m = grid_min_eig(siso(num, den), np.r_[0.0, np.geomspace(1e-3, 1e3, 400)]).min()
    if spr:
        assert r.margin > 0 and m > 0
    elif not pr:
        assert r.margin < 0
    else:
        assert abs(r.margin) < 1e-6  # the margin touches zero


def test_passivity_margin_closed_form():
    """(s + 2)/(s + 1): 2 Re G(jw) = 2 (2 + w^2)/(1 + w^2) runs from 4 down to 2 at
    infinity, so the relative margin is 1/2 and the worst frequency is infinity."""
    r = passivity(siso([1.0, 2.0], [1.0, 1.0]))
    assert r.margin == pytest.approx(0.5, rel=1e-9) and np.isinf(r.worst_frequency)


@pytest.mark.parametrize("zeta", [1e-4, 1e-7])
def test_passivity_margin_of_a_sharp_resonance(zeta):
    """G = d + s / (s^2 + 2 zeta s + 1) + 1 / (s + 3): 2 Re G(jw) = 2 d + 4 zeta w^2 /
    ((1 - w^2)^2 + (2 zeta w)^2) + 6 / (9 + w^2) falls to 2 d at infinity and peaks at
    2 d + 1 / zeta + 0.6 at w = 1, a peak 2e-4 wide that the log grid steps over. The
    relative margin is 2 d over that peak; the grid's largest value alone made it
    hundreds of times too large (and 1e-7 is damped less than the 1e-6 that first
    counted as a pole on the axis)."""
    d = 0.1
    res = np.array([1.0, 2 * zeta, 1.0])
    den = np.polymul(res, [1.0, 3.0])
    num = np.polyadd(np.polyadd(d * den, np.polymul([1.0, 0.0], [1.0, 3.0])), res)
    r = passivity(siso(num, den))
    assert r.positive_real and r.strictly_positive_real, r.reasons
    assert r.margin_absolute == pytest.approx(2 * d, rel=1e-9)
    assert np.isinf(r.worst_frequency)
    assert r.margin == pytest.approx(2 * d / (2 * d + 1 / zeta + 0.6), rel=1e-6)


@pytest.mark.parametrize("zeta", [2e-6, 1e-5])
@pytest.mark.parametrize("channels", ["siso", "mimo"])
def test_a_sharp_resonance_does_not_excuse_a_dip(zeta, channels):
    """0.1 + s / (s^2 + 2 zeta s + 1) - 2 c s / (s^2 + 2 s + 100), c = 0.1 + 1e-4: a peak
    of Phi ~ 1 / zeta at w = 1 and a dip of 2 Re G to -2e-4 near w = 10 (evaluated here
    directly): not PR. MIMO: the resonance in one channel, the dip in the other. The
    round-off tolerance of the decisions must not scale with the resonance's peak (a
    review found it did, and called these PR)."""
    import scipy.linalg as sla
    import scipy.signal as sig

    c = 0.1 + 1e-4
    p1 = sig.tf2ss([1.0, 0.0], [1.0, 2 * zeta, 1.0])
    p2 = sig.tf2ss([-2 * c, 0.0], [1.0, 2.0, 100.0])
    A = sla.block_diag(p1[0], p2[0])
    if channels == "siso":
        B, C, D = np.vstack([p1[1], p2[1]]), np.hstack([p1[2], p2[2]]), np.array([[0.1]])
    else:
        B = sla.block_diag(p1[1], p2[1])
        C = sla.block_diag(p1[2], p2[2])
        D = np.diag([0.1, 0.1])
    ctrl = Controller(Ac=A, By=B, Br=np.zeros_like(B), Cc=C, Dc=D)
    G = C @ np.linalg.solve(10j * np.eye(4) - A, B) + D
    assert np.linalg.eigvalsh(G + G.conj().T)[0] < -1e-4   # the dip, from the matrices
    r = passivity(ctrl)
    assert not r.positive_real and not r.strictly_positive_real, r.reasons
    assert r.margin < 0 and r.margin_absolute < -1e-4


def test_passivity_mimo_not_pr_though_each_entry_is_spr():
    """G = [[1, 2], [0, 1]] / (s + 1): G + G^H has eigenvalues 2 (Re g -+ |g|), one
    negative for every w != 0."""
    A = -np.eye(2)
    c = Controller(Ac=A, By=np.eye(2), Br=np.zeros((2, 2)), Cc=np.array([[1.0, 2.0],
                   [0.0, 1.0]]), Dc=np.zeros((2, 2)))
    r = passivity(c)
    assert not r.positive_real and r.margin < 0


def test_passivity_of_the_designs_and_the_baseline(beam1, wave, string):
    """SPR-PH designs: SPR, with the independent grid positive; LQG baselines of the
    lossless plants: not PR, the grid finds the negative frequency."""
    for d in (beam1, wave, string):
        c = d.controller()
        r = passivity(c)
        assert r.positive_real and r.strictly_positive_real, r.reasons
        assert not r.crossings and r.stable
        assert r.ph_epsilon > 0  # the KYP certificate of Corollary:PH_SPR agrees
        w = np.geomspace(1e-1, 1e7, 300)
        assert grid_min_eig(c, w).min() > 0
    for d in (beam1, wave):
        b, _ = lqg_controller(d.config, d.plant, d.K)
        r = passivity(b)
        assert not r.positive_real and r.margin < 0
        w = np.r_[0.0, np.geomspace(1e-1, 1e7, 300)]
        assert grid_min_eig(b, w).min() < 0


def test_discrete_passivity_tustin_keeps_pr_not_strictness_zoh_loses_pr():
    """1/(s + 1) sampled at dt = 0.1: Tustin (the bilinear map) is PR with
    Phi(-1) = 2 G_d(-1) = 0 at the Nyquist frequency (not SPR); ZOH is not PR."""
    dt = 0.1
    for method, pr in (("bilinear", True), ("zoh", False)):
        A, B, C, D, _ = scipy.signal.cont2discrete(
            tuple(np.array([[v]]) for v in (-1.0, 1.0, 1.0, 0.0)), dt, method=method)
        c = Controller(Ac=A, By=B, Br=np.zeros_like(B), Cc=C, Dc=D, dt=dt)
        r = passivity(c)
        assert r.positive_real == pr and not r.strictly_positive_real
        th = np.linspace(0, np.pi, 2001)
        m = grid_min_eig(c, th / dt)
        assert (m.min() > -1e-12) == pr
        if not pr:
            assert r.margin < 0 and r.worst_frequency == pytest.approx(np.pi / dt, rel=1e-3)


def test_cayley_transform_maps_the_unit_circle_to_the_imaginary_axis():
    rng = np.random.default_rng(3)
    A = 0.5 * rng.standard_normal((4, 4)) / 2
    B, C, D = rng.standard_normal((4, 2)), rng.standard_normal((2, 4)), rng.standard_normal((2, 2))
    Ap, Bp, Cp, Dp = cayley(A, B, C, D)
    for w in (0.0, 0.3, 2.0, 40.0):
        s = 1j * w
        z = (1 + s) / (1 - s)
        Gd = C @ np.linalg.solve(z * np.eye(4) - A, B) + D
        Gc = Cp @ np.linalg.solve(s * np.eye(4) - Ap, Bp) + Dp
        assert np.allclose(Gc, Gd, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ discrete loop
def _zoh_controller(c: Controller, dt: float) -> Controller:
    A, B, C, D, _ = scipy.signal.cont2discrete(
        (c.Ac, np.hstack([c.By, c.Br]), c.Cc, np.hstack([c.Dc, np.zeros_like(c.Dc)])), dt,
        method="zoh")
    m = c.m
    return Controller(Ac=A, By=B[:, :m], Br=B[:, m:], Cc=C, Dc=D[:, :m], dt=dt,
                      ports=c.ports, name=f"{c.name}-zoh")


def test_sampled_data_loop_is_the_hand_built_one(string):
    """The discrete loop of verify equals the loop assembled by hand from scipy's
    zero-order-hold plant, and its spectral radius decides the verdict."""
    dt = 1e-3
    c = _zoh_controller(string.controller(), dt)
    Ph = phsdesign.build_plant(string.config, 80)
    Phi, Gam, *_ = scipy.signal.cont2discrete((Ph.A, Ph.B, Ph.C, np.zeros((1, 1))), dt,
                                              method="zoh")
    hand = np.block([[Phi - Gam @ c.Dc @ Ph.C, -Gam @ c.Cc], [c.By @ Ph.C, c.Ac]])
    ours, _ = discrete_loop(Ph, c)
    assert np.allclose(ours, hand, rtol=1e-10, atol=1e-12 * np.abs(hand).max())
    r = V.verify(c, 80, config=string.config)
    assert r.loop.discrete and r.verdict == V.VERDICT_EIG_ONLY
    rad = np.abs(np.linalg.eigvals(hand)).max()
    assert abs(r.loop.spectral_radius - rad) <= r.loop.noise_floor + 1e-12


def test_sampled_data_eigenvalues_converge_to_the_continuous_loop(string):
    """log(z) / dt of the sampled-data loop tends to the continuous loop's eigenvalues
    at order 1 in dt (the hold delays the input by dt/2 on average); the spectral
    radius tends to exp(abscissa dt)."""
    Ph = phsdesign.build_plant(string.config, 80)
    lam = np.linalg.eigvals(closed_loop(Ph, string.controller())[0])
    abscissa = lam.real.max()
    dts = np.array([4e-3, 2e-3, 1e-3, 5e-4])
    errs, rad_errs = [], []
    for dt in dts:
        c = _zoh_controller(string.controller(), dt)
        z = np.linalg.eigvals(discrete_loop(Ph, c)[0])
        mu = np.log(z) / dt
        errs.append(max(np.min(np.abs(mu - lk)) for lk in lam))
        rad_errs.append(abs(np.log(np.abs(z).max()) / dt - abscissa))
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 0.9 < order < 1.1, (errs, order)
    order_r = np.polyfit(np.log(dts), np.log(rad_errs), 1)[0]
    assert 0.8 < order_r < 1.2, (rad_errs, order_r)


def test_discrete_controller_cli(string, tmp_path):
    dt = 1e-3
    c = _zoh_controller(string.controller(), dt)
    folder = tmp_path / "z"
    files.write_design(string, folder, plot=False, update_latest=False)
    save(c, folder / "c_dt.npz")
    res = runner.invoke(app, ["verify", str(folder / "c_dt.npz"), "--nc", "80"])
    assert res.exit_code == 0, res.stdout + res.stderr
    # named after the controller file: the design's own verify_nc80.* stay untouched
    assert "spectral radius" in res.stdout and (folder / "verify_nc80_c_dt.png").exists()
    js = json.loads((folder / "verify_nc80_c_dt.json").read_text())
    assert js["loop"]["domain"] == "discrete" and js["spectral_radius"] < 1
    assert js["passivity"]["dt"] == dt


def test_simulate_a_discrete_controller_at_its_rate(wave, tmp_path):
    """A discrete controller simulates as the sampled-data loop at its own sample time:
    the samples are the hand-written recursion x[k+1] = Phi_cl x[k] + Gamma_cl r[k]
    from the static initial state; another --dt is refused with a hint."""
    from phsdesign.analysis import simulate as sm
    from phsdesign.plant.reconstruct import static_tip_load, tip_displacement_operator

    dt = 1e-3
    c = _zoh_controller(wave.controller(), dt)
    cfg = phsdesign.load_config(CONFIGS / "wave.yaml", ["simulate.t_end=0.05",
                                                        "simulate.plant_n_c=80",
                                                        "simulate.reference=[{time: 0.02, "
                                                        "port: force, value: 1.0}]"])
    scen = sm.scenario(cfg)
    s = sm.simulate(c, scen, config=cfg)
    Ph = phsdesign.build_plant(cfg, 80)
    Phi, Gam = discrete_loop(Ph, c)
    x = np.r_[static_tip_load(Ph, 1.0), np.zeros(c.n)]
    ctip = np.r_[tip_displacement_operator(Ph), np.zeros(c.n)]
    w = [ctip @ x]
    for k in range(scen.n_steps):
        r = np.array([1.0 if k >= 20 else 0.0])
        x = Phi @ x + Gam @ r
        w.append(ctip @ x)
    assert np.allclose(s.plant.w_tip[0], w, rtol=1e-10, atol=1e-12 * np.abs(w).max())
    assert s.model is None and not s.observer
    p = tmp_path / "c.npz"
    save(c, p)
    res = runner.invoke(app, ["simulate", str(p), "--config", str(CONFIGS / "wave.yaml"),
                              "--dt", "5e-4", "--t-end", "0.01"])
    assert res.exit_code == 2 and "--dt 0.001" in _one_line(res)


# ------------------------------------------------------------------ other plants
def test_verify_on_another_beam_keeps_the_certificate(beam1, tmp_path):
    """The SPR design on a beam with 20 % softer EI and heavier rho (--set): stable, the
    certificate holds (passivity), and the plant's config is recorded beside the
    design's."""
    folder = tmp_path / "d"
    files.write_design(beam1, folder, plot=False, update_latest=False)
    res = runner.invoke(app, ["verify", str(folder), "--nc", "200", "--set",
                              "plant.parameters.EI=29.6", "--set",
                              "plant.parameters.rho=0.08", "--baseline", "lqg",
                              "--no-plot"])
    assert res.exit_code == 0, res.stdout + res.stderr
    # the design's own plant keeps verify_nc200.*; the other plant's results carry the
    # hash of its config, which is written beside them
    (path,) = folder.glob("verify_nc200_*.json")
    js = json.loads(path.read_text())
    assert js["verdict"] == V.VERDICT_STABLE and js["loop"]["certificate"]["holds"]
    assert js["baseline_verdict"] == V.VERDICT_UNSTABLE
    assert js["plant_config"] == f"{path.stem}_config.yaml"
    plant_cfg = phsdesign.load_config(folder / js["plant_config"])
    assert plant_cfg["plant"]["parameters"]["EI"] == 29.6
    assert config_hash(plant_cfg)[:8] in path.stem
    res = runner.invoke(app, ["verify", str(folder), "--nc", "200", "--no-plot"])
    assert res.exit_code == 0 and (folder / "verify_nc200.json").exists()
    assert json.loads((folder / "verify_nc200.json").read_text())["plant_config"] == \
        "config.yaml"


def test_simulate_an_external_controller(beam1, tmp_path):
    """A .mat controller simulates on the plant of --config: the plant-side outputs and
    figures only (it estimates no design model)."""
    p = tmp_path / "k.mat"
    scipy.io.savemat(p, mat_arrays(beam1.controller()))
    out = tmp_path / "sim"
    res = runner.invoke(app, ["simulate", str(p), "--config", str(CONFIGS / "beam.yaml"),
                              "--t-end", "0.01", "--out", str(out)])
    assert res.exit_code == 0, res.stdout + res.stderr
    with np.load(out / "simulation_nc200_k.npz") as z:
        assert "w_tip" in z.files and "w_tip_hat" not in z.files
        w_ext = z["w_tip"]
    assert (out / "tip_displacement_k.png").exists()
    assert not list(out.glob("observer_error*.png"))
    # the same controller from the design gives the same tip displacement
    from phsdesign.analysis import simulate as sm

    s = sm.simulate(beam1, sm.scenario(beam1.config, t_end=0.01))
    assert np.allclose(s.plant.w_tip[0], w_ext, rtol=1e-10, atol=1e-14)


# ------------------------------------------------------------------ review regressions
def _tf(num, den):
    return siso(num, den)


def _g2():
    """1/(s + 1) - 1e-5 s / (s^2 + 0.2 s + 1e6): negative Phi in a narrow band at
    1000 rad/s only."""
    den2 = [1.0, 0.2, 1e6]
    num = np.polysub(den2, 1e-5 * np.polymul([1.0, 0.0], [1.0, 1.0]))
    return num, np.polymul([1.0, 1.0], den2)


@pytest.mark.parametrize("num, den, pr, spr", [
    # a feedthrough that is small next to a large DC gain still decides at infinity
    ([-1e-5, -1e-11 + 1.0], [1.0, 1e-6], False, False),      # 1/(s+1e-6) - 1e-5
    ([-0.05, 1e6 - 5e-5], [1.0, 1e-3], False, False),        # 1e6/(s+1e-3) - 0.05
    ([-1e-11, 1.0 - 1e-11], [1.0, 1.0], False, False),       # 1/(s+1) - 1e-11
    ([1e-11, 1.0 + 1e-11], [1.0, 1.0], True, True),          # 1/(s+1) + 1e-11
    # poles on the imaginary axis: simple with PSD residues is PR, never SPR
    ([1.0], [1.0, 0.0], True, False),                        # 1/s
    ([1.0, 0.0], [1.0, 0.0, 1.0], True, False),              # s/(s^2+1), lossless
    ([1.0, 0.0, 2.0], [1.0, 0.0, 1.0], False, False),        # (s^2+2)/(s^2+1)
])
def test_passivity_edge_cases(num, den, pr, spr):
    r = passivity(_tf(num, den))
    assert (r.positive_real, r.strictly_positive_real) == (pr, spr), r.reasons


def test_passivity_narrow_negative_band_is_found():
    """Phi < 0 only in (999.3, 1000.7) rad/s: not PR, alone and beside an SPR port."""
    num, den = _g2()
    assert not passivity(_tf(num, den)).positive_real
    A1, B1, C1, D1 = scipy.signal.tf2ss([1.0, 2.0], [1.0, 1.0])
    A2, B2, C2, D2 = scipy.signal.tf2ss(num, den)
    blk = scipy.linalg.block_diag
    c = Controller(Ac=blk(A1, A2), By=blk(B1, B2), Br=np.zeros((4, 2)), Cc=blk(C1, C2),
                   Dc=blk(D1, D2))
    r = passivity(c)
    assert not r.positive_real


def test_discrete_slow_pole_fast_sampling():
    """ZOH of 1/(s + 1e-5) at dt = 1e-6: Phi(-1) = -1e-6 < 0, so not PR."""
    A, B, C, D, _ = scipy.signal.cont2discrete(
        tuple(np.array([[v]]) for v in (-1e-5, 1.0, 1.0, 0.0)), 1e-6, method="zoh")
    r = passivity(Controller(Ac=A, By=B, Br=np.zeros_like(B), Cc=C, Dc=D, dt=1e-6))
    assert not r.positive_real
    # and a discrete integrator z / (z - 1): PR (simple pole on the circle), not SPR
    z = Controller(Ac=np.array([[1.0]]), By=np.array([[1.0]]), Br=np.zeros((1, 1)),
                   Cc=np.array([[1.0]]), Dc=np.array([[1.0]]), dt=0.1)
    r = passivity(z)
    assert r.positive_real and not r.strictly_positive_real


def test_integrator_controller_verifies_and_simulates(tmp_path):
    """A controller with a pole at 0 (a loop with no unique steady state): verify and
    simulate finish with their own exit status, never an internal error."""
    p = tmp_path / "int.npz"
    np.savez(p, Ac=np.zeros((1, 1)), By=np.ones((1, 1)), Br=np.zeros((1, 1)),
             Cc=np.ones((1, 1)), Dc=np.zeros((1, 1)), dt=0.0)
    res = runner.invoke(app, ["verify", str(p), "--config", str(CONFIGS / "wave.yaml"),
                              "--nc", "20", "--no-plot"])
    assert res.exit_code in (0, 1), res.stderr
    res = runner.invoke(app, ["simulate", str(p), "--config", str(CONFIGS / "wave.yaml"),
                              "--t-end", "1.0", "--no-plot"])
    assert res.exit_code == 0, res.stderr
