"""Closed-loop simulation (issue 5): exact discretization, physics, the CLI contract.

References are independent of the code under test: a fine-step implicit integrator
(solve_ivp Radau), the sampled-data identity of exact discretization (any dt gives the
same samples), static solutions A x = -B u and (A - B K) x = -B r, the analytic
Timoshenko cantilever deflection, and the port-Hamiltonian energy balance
dH/dt = y^T u (R = 0 for the beam).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

import phsdesign
from phsdesign.analysis import simulate as sm
from phsdesign.analysis.loop import closed_loop, zoh
from phsdesign.cli import app
from phsdesign.controller import Controller
from phsdesign.errors import ConfigError
from phsdesign.plant import reconstruct as dz

ROOT = Path(__file__).resolve().parent.parent
BEAM = ROOT / "configs" / "beam.yaml"
BEAM2 = ROOT / "configs" / "beam_design2.yaml"


def small_cfg(*extra):
    """The paper's beam with N = 4 elements (n_c = 16) and a refined plant of N = 6."""
    return phsdesign.load_config(BEAM, ["plant.n_c=16", "simulate.plant_n_c=24", *extra])


@pytest.fixture(scope="module")
def small():
    cfg = small_cfg()
    return cfg, phsdesign.design(cfg)


@pytest.fixture(scope="module")
def paper_designs():
    return [phsdesign.design(phsdesign.load_config(p)) for p in (BEAM, BEAM2)]


def _x0(plant, n_obs, force=10.0):
    x0 = np.zeros(plant.n + n_obs)
    x0[:plant.n] = dz.static_tip_load(plant, force)
    return x0


# ------------------------------------------------------------------ exact discretization
@pytest.mark.parametrize("refined", [pytest.param(True, marks=pytest.mark.slow), False],
                         ids=["P_o (N=6)", "P (N=4)"])
def test_exact_discretization_matches_radau(small, refined):
    """Sampled states agree with solve_ivp(Radau, rtol 1e-8) to 1e-6 relative, across a
    reference step (integrated piecewise so the integrator never steps over it)."""
    cfg, d = small
    scen = sm.scenario(small_cfg("simulate.t_end=0.004", "simulate.dt=1e-4",
                                 "simulate.reference=[{time: 0.002, port: force, "
                                 "value: 100.0}]"))
    plant = phsdesign.build_plant(cfg, 24) if refined else d.plant
    A, B = closed_loop(plant, d.controller())
    n = A.shape[0]
    x0 = _x0(plant, d.plant.n)
    pieces = scen.pieces(d.plant.input_names)
    Phi, Gamma = zoh(A, B, scen.dt)
    # chunk = 7 puts chunk boundaries and remainders inside both reference pieces
    X = sm.propagate(Phi, Gamma, x0, pieces, {"x": sm.Output("linear", np.eye(n))},
                     chunk=7)["x"][0]
    t = scen.t
    ref, xs = [], x0
    for k0, k1, r in pieces:
        sol = solve_ivp(lambda _t, x, r=r: A @ x + B @ r, (t[k0], t[k1]), xs,
                        method="Radau", t_eval=t[k0:k1 + 1], rtol=1e-8, atol=1e-12, jac=A)
        assert sol.success
        ref.append(sol.y.T[:-1])
        xs = sol.y[:, -1]
    ref.append(xs[None])
    ref = np.vstack(ref)
    assert np.abs(X - ref).max() / np.abs(ref).max() < 1e-6
    c = np.zeros(n)
    c[:plant.n] = dz.tip_displacement_operator(plant)
    w, w_ref = X @ c, ref @ c
    assert np.abs(w - w_ref).max() / np.abs(w_ref).max() < 1e-6
    # the library's simulate() returns the same tip displacement
    s = sm.simulate(d, sm.Scenario(**{**scen.__dict__, "plant_n_c": plant.n}))
    loop = s.plant if refined else s.model
    assert np.abs(loop.w_tip[0] - w_ref).max() / np.abs(w_ref).max() < 1e-6


def test_chunked_recursion_is_the_sequential_one(small):
    """Parallel-in-time chunks (any size) reproduce x_{k+1} = Phi x_k + Gamma r_k to
    round-off, for several initial conditions at once."""
    _, d = small
    scen = sm.scenario(small_cfg("simulate.t_end=0.01", "simulate.dt=1e-4",
                                 "simulate.reference=[{time: 0.0037, port: force, "
                                 "value: 100.0}, {time: 0.006, port: torque, value: -2.0}]"))
    A, B = closed_loop(d.plant, d.controller())
    Phi, Gamma = zoh(A, B, scen.dt)
    x0 = np.column_stack([_x0(d.plant, 16, f) for f in (10.0, -3.0)])
    pieces = scen.pieces(d.plant.input_names)
    # plain loop, written out
    x, seq = x0.copy(), [x0.copy()]
    for k0, k1, r in pieces:
        for _ in range(k0, k1):
            x = Phi @ x + (Gamma @ r)[:, None]
            seq.append(x.copy())
    seq = np.stack(seq, axis=1)  # (n, n_t, n_ic)
    outs = {"x": sm.Output("linear", np.eye(A.shape[0])),
            "H": sm.Output("energy", d.plant.q, slice(0, 16))}
    for chunk in (1, 3, 64, scen.n_steps):
        res = sm.propagate(Phi, Gamma, x0, pieces, outs, chunk=chunk)
        X = np.moveaxis(res["x"], 0, -1).transpose(1, 0, 2)  # (n, n_t, n_ic)
        assert np.abs(X - seq).max() <= 1e-11 * np.abs(seq).max()
        H = 0.5 * np.einsum("ikj,i,ikj->jk", seq[:16], d.plant.q, seq[:16])
        assert np.allclose(res["H"], H, rtol=1e-11, atol=0)


def test_samples_do_not_depend_on_dt(small):
    """Exact discretization: dt and dt/2 give the same states at the common samples."""
    _, d = small
    base = ["simulate.t_end=0.01",
            "simulate.reference=[{time: 0.005, port: force, value: 100.0}]"]
    s1 = sm.simulate(d, sm.scenario(small_cfg(*base, "simulate.dt=1e-4")))
    s2 = sm.simulate(d, sm.scenario(small_cfg(*base, "simulate.dt=5e-5")))
    for a, b in ((s1.plant.w_tip, s2.plant.w_tip[:, ::2]),
                 (s1.model.energy, s2.model.energy[:, ::2]),
                 (s1.plant.w_field, s2.plant.w_field[::2])):
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max()


# ------------------------------------------------------------------------------ physics
def test_open_loop_time_average_is_the_static_deflection():
    """K = 0, constant tip force F from rest: the lossless beam oscillates about the
    static deflection, so the long-time average of w(b, t) is that deflection."""
    F = 10.0
    cfg = phsdesign.load_config(BEAM, [
        "simulate.initial={tip_force: 0.0}", "simulate.plant_n_c=80",
        f"simulate.reference=[{{time: 0.0, port: force, value: {F}}}]",
        # ~23000 periods of the lowest mode; dt is not commensurate with the modes
        "simulate.dt=1.2345e-3", "simulate.t_end=24.69"])
    P = phsdesign.build_plant(cfg)
    open_loop = Controller(Ac=-np.eye(P.n), By=np.zeros((P.n, P.m)), Br=P.B,
                           Cc=np.zeros((P.m, P.n)), Dc=np.zeros((P.m, P.m)), name="K=0")
    s = sm.simulate(open_loop, sm.scenario(cfg), config=cfg, design_model=P)
    w = s.plant.w_tip[0]
    x_static = np.linalg.solve(P.A, -P.B @ np.array([F, 0.0]))
    w_static = dz.tip_displacement_operator(P) @ x_static
    assert abs(w.mean() - w_static) < 1e-4 * w_static
    assert w.max() > 1.9 * w_static  # released from rest: it overshoots to ~2x
    # the analytic Timoshenko cantilever F L / T + F L^3 / (3 EI), to O(h^2)
    assert abs(w.mean() - dz.static_tip_deflection(P.pde, F)) < 2e-3 * w_static


def test_closed_loop_settles_to_its_steady_state(paper_designs):
    """With the controller and a reference step, w(b, t) settles to c x_ss with
    (A - B K) x_ss = -B r on the design model (there x_hat = x at rest) and
    A_cl x_ss = -B_cl r on the refined plant."""
    d = paper_designs[0]
    r = np.array([100.0, 0.0])
    cfg = phsdesign.load_config(BEAM, [
        "simulate.dt=1e-4", "simulate.t_end=3.0",
        "simulate.reference=[{time: 0.5, port: force, value: 100.0}]"])
    s = sm.simulate(d, sm.scenario(cfg))
    P = d.plant
    w_model = dz.tip_displacement_operator(P) @ np.linalg.solve(P.A - P.B @ d.K, -P.B @ r)
    Po = phsdesign.build_plant(cfg, 200)
    A_cl, B_cl = closed_loop(Po, d.controller())
    w_plant = dz.tip_displacement_operator(Po) @ np.linalg.solve(A_cl, -B_cl @ r)[:Po.n]
    tail = s.t > 2.9
    assert np.abs(s.model.w_tip[0, tail] - w_model).max() < 1e-9 * w_model
    # the refined loop keeps a little high-frequency ringing (Re lambda ~ -1e-4)
    assert abs(s.plant.w_tip[0, tail].mean() - w_plant) < 1e-6 * w_plant
    assert np.abs(s.plant.w_tip[0, tail] - w_plant).max() < 1e-3 * w_plant
    summ = s.summary()
    assert summ["plant"]["settled"] and summ["design_model"]["settled"]
    assert summ["plant"]["steady_state_tip_displacement"] == pytest.approx(w_plant, rel=1e-9)


def test_energy_balance_along_the_trajectory(small):
    """dH/dt = y^T u (R = 0): the central difference of the sampled H matches y^T u with
    the O(dt^2) error of the difference quotient (ratio 4 when dt halves)."""
    cfg, d = small
    res = []
    for dt in (2e-7, 1e-7):
        scen = sm.scenario(small_cfg("simulate.t_end=2e-4", f"simulate.dt={dt}",
                                     "simulate.reference=[{time: 1e-4, port: force, "
                                     "value: 100.0}]"))
        for plant in (d.plant, phsdesign.build_plant(cfg, 24)):
            A, B = closed_loop(plant, d.controller())
            n = plant.n
            Cy = np.zeros((plant.m, A.shape[0]))
            Cy[:, :n] = plant.C
            Ck = np.zeros((plant.m, A.shape[0]))
            Ck[:, n:] = d.K
            Phi, Gamma = zoh(A, B, dt)
            out = sm.propagate(Phi, Gamma, _x0(plant, d.plant.n),
                               scen.pieces(plant.input_names),
                               {"H": sm.Output("energy", plant.q, slice(0, n)),
                                "y": sm.Output("linear", Cy), "Kx": sm.Output("linear", Ck)})
            H, y = out["H"][0], out["y"][0]
            u = scen.reference_samples(plant.input_names) - out["Kx"][0]
            power = np.einsum("ki,ki->k", y, u)
            resid = (H[2:] - H[:-2]) / (2 * dt) - power[1:-1]
            keep = np.ones(resid.size, bool)
            keep[[k - 1 for k in scen.switch_steps()]] = False  # the difference spans the jump of u
            res.append(np.abs(resid[keep]).max() / np.abs(power).max())
    coarse, fine = np.array(res[:2]), np.array(res[2:])
    assert np.all(coarse < 1e-3)
    assert np.all((coarse / fine > 3.5) & (coarse / fine < 4.5))


def test_observer_error_decays_for_both_paper_designs(paper_designs):
    """The paper's scenario (Section 4.3): the observer starts at 0, the beam at the 10 N
    equilibrium; the tip observer error and ||x - x_hat|| decay."""
    scen = sm.scenario(phsdesign.load_config(BEAM))
    assert scen.n_steps == 40000 and scen.reference == ((20000, "force", 100.0),)
    for d in paper_designs:
        s = sm.simulate(d, scen)
        e = s.plant.observer_error[0]
        assert abs(e[0]) == pytest.approx(dz.static_tip_deflection(d.plant.pde, 10.0),
                                          rel=1e-3)
        assert abs(e[-1]) < 1e-2 * abs(e[0])
        # before the step, the error has decayed on the refined plant too
        assert np.abs(e[19000:20000]).max() < 1e-2 * abs(e[0])
        em = s.model.observer_error[0]
        assert abs(em[-1]) < 1e-8 * abs(em[0])
        en = s.model.error_norm[0]
        assert en[-1] < 1e-8 * en[0]
        assert np.all(np.isfinite(s.plant.w_field))


# ------------------------------------------------------------------------------- inputs
def test_scenario_from_config():
    cfg = phsdesign.load_config(BEAM)
    s = sm.scenario(cfg)
    assert (s.t_end, s.dt, s.n_steps, s.plant_n_c) == (0.4, 1e-5, 40000, 200)
    # the paper's initial condition first, then the config's further ones
    assert s.initial[0] == (10.0, 0.0)
    extra = cfg["simulate"]["extra_initial"]
    assert s.initial[1:] == tuple((e.get("tip_force", 0.0), e.get("tip_torque", 0.0))
                                  for e in extra)
    d = sm.scenario(cfg, deformation=True)
    assert d.label == "deformation" and d.n_steps == 20000
    assert d.reference == ((10000, "force", 100.0),)
    R = s.reference_samples(("force", "torque"))
    assert np.all(R[:20000] == 0) and np.all(R[20000:, 0] == 100.0)


@pytest.mark.parametrize("over, key", [
    (["simulate.dt=3e-5", "simulate.t_end=0.3"], "simulate.reference[0].time"),
    (["simulate.t_end=0.40001", "simulate.dt=2e-5"], "simulate.t_end"),
    (["simulate.reference=[{time: -0.1, port: force, value: 1.0}]"],
     "simulate.reference[0].time"),
])
def test_reference_off_the_sample_grid_is_rejected(over, key):
    with pytest.raises(ConfigError) as exc:
        sm.scenario(phsdesign.load_config(BEAM, over))
    assert exc.value.key == key


# ---------------------------------------------------------------------------------- CLI
def test_cli_writes_every_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    r = runner.invoke(app, ["design", str(BEAM), "--no-plot"])  # results/beam-design1
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["design", str(BEAM2), "--out", "d2", "--no-plot"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["simulate", "results/beam-design1", "--t-end", "0.01",
                            "--compare", "d2", "--out", "sim"])
    assert r.exit_code == 0, r.output
    assert "[#" not in r.output  # no progress bar when stderr is not a terminal
    out = tmp_path / "sim"
    for f in ("simulation_nc200.npz", "simulation_nc200.json", *(
            f"{name}.png" for name in sm.FIGURES)):
        assert (out / f).is_file(), f
    with np.load(out / "simulation_nc200.npz") as z:
        for k in ("t", "w_tip", "w_tip_hat", "w_tip_design_model", "energy", "energy_hat",
                  "error_norm", "w_field", "zeta"):
            assert k in z.files, k
        n_t = z["t"].size
        assert n_t == 1001 and z["w_field"].shape == (n_t, z["zeta"].size)
    summ = json.loads((out / "simulation_nc200.json").read_text())
    for k in ("final_tip_displacement", "settling_time_2pct", "peak_observer_error",
              "energy_end"):
        assert k in summ["plant"]
    assert "max_approximation_error" in summ and "config_hash" in summ
    assert summ["compare"][0]["name"] == "beam-design2"


def test_cli_latest_design_deformation_and_bad_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    r = runner.invoke(app, ["design", str(BEAM), "--no-plot"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["simulate", "--deformation", "--t-end", "0.12", "--nc", "120"])
    assert r.exit_code == 0, r.output
    assert "(latest)" in r.output
    d = tmp_path / "results" / "beam-design1"
    assert (d / "simulation_nc120_deformation.npz").is_file()
    assert (d / "deformation.png").is_file()
    summ = json.loads((d / "simulation_nc120_deformation.json").read_text())
    assert summ["scenario"]["label"] == "deformation" and summ["step_time"] == 0.1
    r = runner.invoke(app, ["simulate", str(d), "--dt", "3e-5", "--t-end", "0.3",
                            "--no-plot"])
    assert r.exit_code == 2
    assert "simulate.reference[0].time" in r.output
    r = runner.invoke(app, ["simulate", str(d), "--set", "design.R_c=1", "--no-plot"])
    assert r.exit_code == 2 and "--set design.R_c=1" in r.output


# ------------------------------------------------------------------ settling times
@pytest.mark.parametrize("t_end", [0.2, 0.5])  # 0.5 s: the tail rounds to exactly 1.0
def test_settling_of_an_overdamped_step_is_tau_ln_50(t_end):
    """w = 1 - e^(-t / tau) enters the 2 % band at tau ln 50 and never leaves it (also
    when its tail has become w_final itself, or an ulp beside it)."""
    tau, dt = 0.01, 1e-5
    t = np.arange(0.0, t_end + dt / 2, dt)
    w = 1.0 - np.exp(-t / tau)
    assert sm.settling_time(t, w, 1.0, 0.0) == pytest.approx(tau * np.log(50.0), abs=dt)
    ulp = np.where(w == 1.0, np.nextafter(1.0, 2.0), w)  # an ulp past w_final
    assert sm.settling_time(t, ulp, 1.0, 0.0) == pytest.approx(tau * np.log(50.0), abs=dt)


def test_settling_after_a_single_overshoot_is_where_the_envelope_says():
    """w = 1 - e^(-x) (1 - 3x), x = t / tau (a critically damped loop with a zero):
    one overshoot, then a one-sided approach. The settling time is the largest root
    of e^(-x) |1 - 3x| = 0.02."""
    from scipy.optimize import brentq

    tau, dt = 0.01, 1e-5
    t = np.arange(0.0, 0.2 + dt / 2, dt)
    w = 1.0 - np.exp(-t / tau) * (1.0 - 3.0 * t / tau)
    x = brentq(lambda x: np.exp(-x) * (3 * x - 1) - 0.02, 2.0, 20.0)
    assert sm.settling_time(t, w, 1.0, 0.0) == pytest.approx(tau * x, abs=dt)


def test_settling_of_a_decaying_swing_lies_within_half_a_period_of_its_envelopes():
    """w = 1 - e^(-s t) cos(om t): the last time |w - 1| > 2 % is the last half-swing
    whose peak the envelope e^(-s t) still carries above 2 %, between t* - pi / om and
    t* = ln 50 / s."""
    s, om, dt = 20.0, 2 * np.pi * 50, 1e-5
    t = np.arange(0.0, 0.5 + dt / 2, dt)
    st = sm.settling_time(t, 1.0 - np.exp(-s * t) * np.cos(om * t), 1.0, 0.0)
    t_star = np.log(50.0) / s
    assert t_star - np.pi / om - dt <= st <= t_star + dt


@pytest.mark.parametrize("ripple", [0.0, 1e-3])
def test_a_swing_that_only_enters_the_band_at_the_end_has_not_settled(ripple):
    """A constant swing of 6 % about the steady state: the run ends just after the
    residual has come inside 2 % on its way through zero. The last sample is in the
    band, but the next half-period takes it out again: not settled, also with a ripple
    of 0.1 % at 10 kHz on top. With the swing down to 1.5 % from t = 0.1 s on, inside
    the band for many half periods, it has settled when the 6 % swing ended."""
    om, dt = 2 * np.pi * 150, 1e-5
    t = np.arange(0.0, 0.2 + dt / 2, dt)
    t_zero = 0.2 - 1e-4  # a zero of the residual 0.1 ms before the end
    rip = ripple * np.sin(2 * np.pi * 1e4 * t)
    w = 1.0 - 0.06 * np.sin(om * (t - t_zero)) + rip
    w[0] = 0.0  # the step: from 0 to 1
    assert abs(w[-1] - 1.0) < 0.02  # the last sample is in the band
    assert sm.settling_time(t, w, 1.0, 0.0) is None
    w2 = np.where(t < 0.1, w, 1.0 - 0.015 * np.sin(om * (t - t_zero)) + rip)
    st = sm.settling_time(t, w2, 1.0, 0.0)
    assert st is not None and 0.1 - np.pi / om <= st <= 0.1 + dt
