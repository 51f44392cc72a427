"""``simulate`` for any plant (issue 19): port signals, the energy and its balance for
every model; the displacement where the model defines one, also with a moving left end.

References independent of the code under test:

- the port-Hamiltonian energy balance dH/dt = y^T u - x^T Q R Q x, integrated here by
  the trapezoidal rule from the recorded samples of y^T u: a second-order quadrature,
  so its residual must fall by 4 when dt halves (while the simulation's own residual,
  from exact per-step integrals, stays at round-off at both step sizes);
- the rigid-body motion of a free-free string or beam pushed by a constant force F
  from rest: its mean displacement is F t^2 / (2 rho L) exactly (Newton), also for the
  model (lumped fem of degree 1: the rigid velocities are in its space, the lumped mass
  is the trapezoidal rule);
- statics: a clamped beam with a rigid body at its tip, loaded by the force it is
  initially in equilibrium with, does not move.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT, one_line, write_config

import phsdesign
from phsdesign.analysis import simulate as sm
from phsdesign.cli import app
from phsdesign.controller import Controller
from phsdesign.errors import ConfigError
from phsdesign.spec.config import resolve

GENERAL = ROOT / "configs" / "general_string.yaml"
WAVE = ROOT / "configs" / "wave.yaml"
BEAM = ROOT / "configs" / "beam.yaml"
EPS = np.finfo(float).eps

FREE_LEFT = ["plant.discretization=fem", "plant.boundary={left: free, right: [force]}",
             "simulate.initial={tip_force: 0}"]
TIP_BODY = ["plant.discretization=fem",
            "plant.boundary={left: clamped, right: {ports: [force, torque], "
            "body: {mass: 0.05, inertia: 2e-6}}}", "simulate.extra_initial=[]"]


def output_damper(cfg, c=1.0) -> Controller:
    """u = r - c y: damping injection at the collocated ports, a passive controller of
    any plant (one dummy state)."""
    m = phsdesign.build_plant(cfg).m
    return Controller(Ac=-np.eye(1), By=np.zeros((1, m)), Br=np.zeros((1, m)),
                      Cc=np.zeros((m, 1)), Dc=c * np.eye(m), name="damper")


def open_loop(cfg) -> Controller:
    """u = r (K = 0)."""
    return output_damper(cfg, 0.0)


# three plants outside the paper's configuration: (config, overrides, controller)
PLANTS = {
    # the general class: energy variables only, a varying tension, viscous damping
    "general string": (GENERAL, ["simulate.plant_n_c=40", "simulate.t_end=2.0",
                                 "simulate.reference=[{time: 0.0, port: q, value: 1.0}]"],
                       None, 1e-3),
    # a string free at the left (and force-driven at the right): it moves off
    "free-left string": (WAVE, [*FREE_LEFT, "plant.n_c=20", "design.R_c=auto",
                                "simulate.plant_n_c=60", "simulate.t_end=2.0",
                                "simulate.reference=[{time: 0.0, port: force, value: 1.0}]"],
                         None, 1e-3),
    # a clamped beam with a rigid body (mass and inertia) at its tip
    "beam with tip body": (BEAM, [*TIP_BODY, "plant.n_c=24", "simulate.plant_n_c=24",
                                  "simulate.initial={tip_force: 0}", "simulate.t_end=2e-3",
                                  "simulate.reference=[{time: 0.0, port: force, "
                                  "value: 10.0}]"], output_damper, 2e-6),
}


def _simulate(path, over, ctrl, dt):
    cfg = phsdesign.load_config(path, [*over, f"simulate.dt={dt}"])
    if ctrl is None:
        return sm.simulate(phsdesign.design(cfg), sm.scenario(cfg))
    return sm.simulate(ctrl(cfg), sm.scenario(cfg), config=cfg)


def _trapezoid_residual(s):
    """max |H(t) - H(0) - trap(y^T u) + int x^T QRQ x| with the supplied work
    re-integrated by the trapezoidal rule from the recorded samples; and the scale."""
    lr = s.plant
    p = np.einsum("ki,ki->k", lr.y, lr.u)
    W = np.r_[0.0, np.cumsum(0.5 * (p[1:] + p[:-1])) * s.scenario.dt]
    H = lr.energy[0]
    scale = max(np.abs(H).max(), np.abs(lr.supplied).max(), np.abs(lr.dissipated).max())
    return np.abs(H - H[0] - W + lr.dissipated).max(), scale


@pytest.mark.parametrize("name", list(PLANTS))
def test_energy_balance_at_two_step_sizes(name):
    """dH/dt = y^T u - x^T Q R Q x along the closed loop.

    The simulation integrates y^T u and x^T QRQ x exactly over each step (the loop is
    LTI between samples): its residual is round-off at both step sizes, bounded by
    100 eps per step of the largest energy (the Gramian's, the quadratic form's and the
    cumulative sum's rounding). The trapezoidal rule on the recorded samples of y^T u
    (u constant: r is switched at t = 0 only) is second order: its residual falls by
    4 when dt halves, and stays far above round-off, so the order is seen. The exact
    supplied work does not depend on dt (same values at the common samples).
    """
    path, over, ctrl, dt = PLANTS[name]
    s1, s2 = (_simulate(path, over, ctrl, h) for h in (dt, dt / 2))
    assert s1.plant.dissipated is not None
    if name == "general string":
        assert s1.plant.dissipated[-1] > 0  # G0 > 0: R > 0
    for s in (s1, s2):
        for lr in (s.plant, s.model) if s.model is not None else (s.plant,):
            _, scale = _trapezoid_residual(s)
            assert np.abs(lr.balance_residual).max() <= 100 * EPS * s.scenario.n_steps * scale
    (e1, scale), (e2, _) = _trapezoid_residual(s1), _trapezoid_residual(s2)
    assert 3.5 < e1 / e2 < 4.5, (e1, e2)
    assert e2 > 1e3 * np.abs(s2.plant.balance_residual).max()
    a, b = s1.plant.supplied, s2.plant.supplied[::2]
    assert np.abs(a - b).max() <= 100 * EPS * s2.scenario.n_steps * scale
    summ = s1.summary()["plant"]
    assert summ["energy_balance_residual_relative"] < 1e-10
    assert set(summ["ports"]) == set(s1.plant.inputs)


def test_general_string_cli_writes_ports_and_energies(runner, tmp_path, monkeypatch):
    """phsdesign design + simulate of the general class: exit 0, the port signals and
    energies in the npz, the json and a figure; no displacement outputs (the model has
    none)."""
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["design", str(GENERAL), "--out", "d", "--no-plot"])
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["simulate", "d", "--nc", "40", "--t-end", "4", "--dt", "1e-3",
                            "--set", "simulate.reference=[{time: 0.5, port: q, value: 1.0}]",
                            "--out", "sim"])
    assert r.exit_code == 0, r.output
    assert "energy balance residual" in r.stdout and "tip w" not in r.stdout
    out = tmp_path / "sim"
    for f in ("port_signals.png", "energies.png", "error_norm.png"):
        assert (out / f).is_file(), f
    for f in ("tip_displacement.png", "deformation.png", "observer_error.png"):
        assert not (out / f).exists(), f
    with np.load(out / "simulation_nc40.npz") as z:
        assert list(z["input_names"]) == ["q"] and list(z["output_names"]) == ["q_rate"]
        n_t = z["t"].size
        assert n_t == 4001
        for k in ("u", "y", "u_design_model", "y_design_model"):
            assert z[k].shape == (n_t, 1), k
        for k in ("energy", "supplied_work", "dissipated_energy", "energy_balance_residual",
                  "supplied_work_design_model", "energy_balance_residual_design_model"):
            assert z[k].shape == (n_t,), k
        assert "w_tip" not in z.files and "w_field" not in z.files
        H, W, D = z["energy"], z["supplied_work"], z["dissipated_energy"]
        assert H[0] == 0 and W[-1] > 0 and D[-1] > 0
        assert np.abs(H - W + D).max() <= 1e-12 * W.max()
        assert np.array_equal(z["energy_balance_residual"], H - H[0] - W + D)
        assert np.all(z["u"][:500] == 0) and z["u"][500, 0] == 1.0  # rest, then r = 1
    summ = json.loads((out / "simulation_nc40.json").read_text())
    p = summ["plant"]
    assert p["inputs"] == ["q"] and p["ports"]["q"]["output"] == "q_rate"
    assert "final_tip_displacement" not in p and "energy_balance_method" in summ
    assert summ["scenario"]["initial"] == [{"tip_force": 0.0, "tip_torque": 0.0}]


NEWTON = {
    # (config, overrides, rho, L, F, ports)
    "string": (WAVE, [*FREE_LEFT, "plant.parameters={T: 2.0, rho: 1.5}", "plant.n_c=40",
                      "simulate.plant_n_c=40", "simulate.t_end=3.0", "simulate.dt=1e-2"],
               1.5, 1.0, 0.5, ("w",)),
    # free-free beam pushed at its tip: it translates and rotates (w(a) and phi(a))
    "beam": (BEAM, ["plant.discretization=fem", "simulate.initial={tip_force: 0}",
                    "plant.boundary={left: free, right: [force, torque]}",
                    "simulate.extra_initial=[]", "plant.n_c=40", "simulate.plant_n_c=40",
                    "simulate.t_end=1e-2", "simulate.dt=1e-4"],
             0.0643, 0.3, 2.0, ("w", "phi")),
}


@pytest.mark.parametrize("name, discrete", [("string", False), ("beam", False),
                                            ("string", True)])
def test_free_left_plant_moves_off_as_newton_says(name, discrete):
    """K = 0, a constant force F at b from rest on a plant free at the left: the mean
    displacement is F t^2 / (2 rho L). The left end's displacement (and rotation) are
    integrated exactly with the loop (the state grown by w(a), phi(a)), so this holds to
    round-off; on the beam the tip force also turns it, which phi(a) carries. The same
    in the sampled-data loop of a discrete controller (u held between samples)."""
    path, over, rho, length, F, motion = NEWTON[name]
    cfg = phsdesign.load_config(path, [
        *over, "plant.discretization={method: fem, degree: 1}",
        f"simulate.reference=[{{time: 0.0, port: force, value: {F}}}]"])
    ctrl = open_loop(cfg)
    if discrete:
        ctrl = replace(ctrl, Ac=0.5 * np.eye(1), dt=cfg["simulate"]["dt"])
    s = sm.simulate(ctrl, sm.scenario(cfg), config=cfg)
    assert np.abs(s.plant.balance_residual).max() <= 1e-12 * s.plant.energy[0].max()
    lr = s.plant
    assert lr.left_motion == motion
    mean = np.trapezoid(lr.w_field, lr.zeta, axis=1) / length
    newton = F * s.t**2 / (2 * rho * length)
    assert np.abs(mean - newton).max() <= 1e-12 * newton.max()
    assert np.allclose(lr.w_field[:, -1], lr.w_tip[0], rtol=1e-12, atol=0)
    # the tip keeps moving: no steady state, not settled
    summ = s.summary()
    assert np.isnan(summ["plant"]["steady_state_tip_displacement"])
    assert summ["plant"]["settled"] is False
    assert summ["plant"]["left_end_motion"] == list(motion)
    assert "displacement_method" in summ


@pytest.mark.parametrize("discrete", [False, True])
def test_free_left_string_stops_where_the_impulse_says(discrete):
    """Damping injection u = r - c y on a free string and a force pulse of impulse I:
    the total momentum obeys p' = u = r - c w_t(b), and p = 0 before and after, so the
    tip comes to rest I / c further: the steady state of the grown loop (its rigid
    coordinate's limit, a geometric series) is that, and the signal settles there."""
    c, impulse = 0.7, 1.0
    cfg = phsdesign.load_config(WAVE, [
        *FREE_LEFT, "plant.n_c=20", "simulate.plant_n_c=20", "simulate.t_end=100",
        "simulate.dt=1e-2", "simulate.reference=[{time: 0.0, port: force, value: 1.0}, "
        "{time: 1.0, port: force, value: 0.0}]"])
    ctrl = output_damper(cfg, c)
    if discrete:
        ctrl = replace(ctrl, Ac=0.5 * np.eye(1), dt=cfg["simulate"]["dt"])
    s = sm.simulate(ctrl, sm.scenario(cfg), config=cfg)
    assert s.plant.w_tip_steady == pytest.approx(impulse / c, rel=1e-12)
    summ = s.summary()["plant"]
    assert summ["settled"] and abs(s.plant.w_tip[0, -1] - impulse / c) < 1e-3


def test_tip_body_rests_in_its_static_equilibrium():
    """Clamped beam with a rigid body at the tip, started at the equilibrium under a
    10 N tip force and loaded by 10 N (K = 0): nothing moves (the body rests in
    statics, the fields carry the load)."""
    cfg = phsdesign.load_config(BEAM, [*TIP_BODY, "plant.n_c=24", "simulate.plant_n_c=24",
                                       "simulate.t_end=1e-3", "simulate.dt=1e-5",
                                       "simulate.reference=[{time: 0.0, port: force, "
                                       "value: 10.0}]"])
    assert cfg["simulate"]["initial"]["tip_force"] == 10.0  # held left: allowed
    s = sm.simulate(open_loop(cfg), sm.scenario(cfg), config=cfg)
    w = s.plant.w_tip[0]
    assert w[0] == pytest.approx(10.0 * 0.3 / 3.4531e5 + 10.0 * 0.3**3 / (3 * 37.0116),
                                 rel=1e-2)
    assert np.abs(w - w[0]).max() <= 1e-9 * w[0]
    assert np.abs(s.plant.y).max() <= 1e-9 * np.abs(w[0]) / s.scenario.dt


@pytest.mark.parametrize("over, key", [
    ([], "simulate.initial.tip_force"),  # configs/wave.yaml's tip_force 1
    (["simulate.initial={tip_force: 0}", "simulate.extra_initial=[{tip_force: 2.0}]"],
     "simulate.extra_initial[0].tip_force"),
])
def test_tip_load_on_a_free_left_end_is_refused(over, key):
    with pytest.raises(ConfigError) as exc:
        phsdesign.load_config(WAVE, [*FREE_LEFT[:2], *over])
    assert exc.value.key == key and "held" in str(exc.value)


def test_default_initial_state_is_rest_without_a_held_left_end():
    """The packaged default (a 10 N tip force) applies to the paper's plants only; a
    free left end or the general class defaults to rest, recorded in the config."""
    rest = {"tip_force": 0.0, "tip_torque": 0.0}
    assert phsdesign.load_config(GENERAL)["simulate"]["initial"] == rest
    free = {"model": "timoshenko", "discretization": "fem",
            "boundary": {"left": "free", "right": ["force", "torque"]}}
    assert resolve({"plant": free})["simulate"]["initial"] == rest
    held = {**free, "boundary": {"left": "clamped", "right": ["force", "torque"]}}
    assert resolve({"plant": held})["simulate"]["initial"]["tip_force"] == 10.0


def test_cli_tip_force_on_free_left_plant_is_one_line_exit_2(runner, tmp_path):
    cfg = write_config(tmp_path, """
        plant: {model: wave, n_c: 20, discretization: fem,
                boundary: {left: free, right: [force]}}
        design: {R_c: auto}
        simulate: {initial: {tip_force: 10.0}}
    """)
    r = runner.invoke(app, ["design", str(cfg), "--out", str(tmp_path / "d"), "--no-plot"])
    one_line(r, 2, "simulate.initial.tip_force", "held", "10.0")
