"""Issue 19: any boundary at either end, ports of both causalities, rigid bodies.

References from outside the code under test: the independent frequency equations of
``tests/reference_frequencies.py`` (displacement form, closed-form solutions), the
physics of the port signs (momentum and stretch balances), and convergence of a stiff
heavy end segment to a rigid body.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_frequencies as ref

from phsdesign.errors import ConfigError
from phsdesign.plant import galerkin, models
from phsdesign.spec import config as config_mod

BEAM = dict(T=3.4531e5, rho=0.0643, EI=37.0116, I_rho=2.1485e-6)


def _plant(model, boundary, n_c=160, disc="spectral", **extra):
    plant = {"model": model, "boundary": boundary, "discretization": disc, "n_c": n_c,
             **extra}
    cfg = config_mod.resolve({"plant": plant})
    return cfg, config_mod.build_plant(cfg)


def _frequencies(P, k):
    ev = np.linalg.eigvals(P.A)
    w = np.sort(ev.imag[ev.imag > 1e-6 * np.abs(ev).max()])
    zeros = int(np.sum(np.abs(ev) < 1e-6 * max(1.0, np.abs(ev).max()) ** 0.5))
    return w[:k], zeros


# --------------------------------------------------------------------- frequencies
STRING_CASES = [("fixed", "[force]", "fixed", "free"),
                ("free", "[force]", "free", "free"),
                ("free", "[velocity]", "free", "fixed"),
                ("[force]", "fixed", "free", "fixed")]


@pytest.mark.parametrize("left, right, rl, rr", STRING_CASES)
def test_string_frequencies_each_condition_pair(left, right, rl, rr):
    """Spectral element, n_c = 80: the lowest 8 frequencies of the string with u = 0
    against the analytic ones (k pi, (k - 1/2) pi), and its rigid modes."""
    import yaml

    bnd = {"left": yaml.safe_load(left), "right": yaml.safe_load(right)}
    _, P = _plant("wave", bnd, n_c=80)
    w, zeros = _frequencies(P, 8)
    exact = ref.string_frequencies(rl, rr, 8, 1.0, 1.0, 1.0)
    np.testing.assert_allclose(w, exact, rtol=1e-9)
    assert zeros == ref.string_rigid_modes(rl, rr)


BEAM_CASES = [
    ({"left": "clamped", "right": ["force", "torque"]}, "clamped", "free"),
    ({"left": "pinned", "right": ["force", "torque"]}, "pinned", "free"),
    ({"left": "sliding", "right": ["force"]}, "sliding", "free"),
    ({"left": ["force", "torque"], "right": ["force", "torque"]}, "free", "free"),
    ({"left": "free", "right": ["velocity", "angular_velocity"]}, "free", "clamped"),
    ({"left": "clamped", "right": ["velocity", "angular_velocity"]}, "clamped", "clamped"),
    ({"left": "clamped", "right": {"ports": ["force", "torque"],
                                   "body": {"mass": 0.05, "inertia": 2.0e-6}}},
     "clamped", {"mass": 0.05, "inertia": 2.0e-6}),
    ({"left": {"condition": "pinned", "ports": ["torque"], "body": {"inertia": 2.0e-4}},
      "right": "free"}, {"inertia": 2.0e-4, "w": 0}, "free"),
]


@pytest.mark.parametrize("bnd, rl, rr", BEAM_CASES,
                         ids=["clamped-free", "pinned-free", "sliding-free", "free-free",
                              "free-velocity", "clamped-velocity", "tip-body", "hub"])
def test_beam_frequencies_against_the_timoshenko_frequency_equation(bnd, rl, rr):
    """The paper's beam on one spectral element (n_c = 160): the lowest 6 elastic
    frequencies within 1e-8 of the Timoshenko frequency equation's, and as many zero
    eigenvalues as rigid-body modes (free-free: 2; pinned-free, hub: 1)."""
    _, P = _plant("timoshenko", bnd, n_c=160)
    w, zeros = _frequencies(P, 6)
    exact = ref.timoshenko_frequencies(rl, rr, 6, L=0.3, **BEAM)
    np.testing.assert_allclose(w, exact, rtol=1e-8)
    # held at both ends (clamped, and velocity-driven at u = 0), the energy variables
    # keep int z1 + ... = w(b) - w(a) and int z3 = phi(b) - phi(a) (Casimirs): two zero
    # eigenvalues without motion
    extra = 2 if (rl, rr) == ("clamped", "clamped") else 0
    assert zeros == ref.rigid_modes(rl, rr) + extra


def test_tip_body_lowest_frequency_is_the_issues_273_9():
    _, P = _plant("timoshenko", BEAM_CASES[6][0], n_c=160)
    w, _ = _frequencies(P, 1)
    assert abs(w[0] - 273.9) < 0.05


# --------------------------------------------------------------------- port signs
def _integral_rows(P, i):
    """Row vector r with r @ x = int_a^b z_i (the basis integrates exactly)."""
    b = P.pde.domain[1]
    r = np.zeros(P.n)
    r[P.block(i)] = P.basis.integral(i, [b])[0]
    return r


@pytest.mark.parametrize("bnd", [
    {"left": ["force"], "right": ["force"]},
    {"left": ["velocity"], "right": ["velocity"]},
    {"left": "free", "right": {"ports": ["force"], "body": {"mass": 0.3}}},
    {"left": {"ports": ["force"], "body": {"mass": 0.3}}, "right": "free"},
], ids=["forces", "velocities", "body-right", "body-left"])
@pytest.mark.parametrize("disc", ["spectral", "fem"])
def test_port_signs_are_physical_at_both_ends(bnd, disc):
    """Momentum and stretch balances of the string from the rest state: a force u in
    the direction of positive displacement raises the total momentum (field plus
    bodies) at rate u, at either end; a velocity u of the right end stretches the
    string (d/dt int w_z = w_t(b) - w_t(a)) at rate +u, of the left end at rate -u."""
    _, P = _plant("wave", bnd, n_c=40, disc=disc)
    B = P.B
    mom = _integral_rows(P, 1)
    nb = P.n - P.body_states.start
    mom[P.body_states] = [np.sqrt(t.body) for end in ("left", "right")
                          for t in P.pde.terminations[end] if t.body is not None][:nb]
    stretch = _integral_rows(P, 0)
    for j, port in enumerate(P.pde.port_list):
        if port.given in ("effort", "body"):
            assert mom @ B[:, j] == pytest.approx(1.0, rel=1e-12), port
        else:
            want = 1.0 if port.end == "right" else -1.0
            assert stretch @ B[:, j] == pytest.approx(want, rel=1e-12), port
            assert abs(mom @ B[:, j]) < 1e-12
    # no input: the fields' free dynamics conserve the total momentum at free ends
    if all(t.given == "effort" or t.body is not None
           for end in ("left", "right") for t in P.pde.terminations[end]):
        assert np.abs(mom @ P.A).max() < 1e-10 * np.abs(P.A).max()


def test_both_ends_name_their_ports():
    _, P = _plant("timoshenko", {"left": ["force", "torque"], "right": ["force", "torque"]},
                  n_c=40)
    assert P.input_names == ("left.force", "left.torque", "right.force", "right.torque")
    assert P.output_names == ("left.velocity", "left.angular_velocity",
                              "right.velocity", "right.angular_velocity")
    assert P.m == 4


# --------------------------------------------------------------------- bodies
def test_body_mass_to_zero_gives_back_the_free_end():
    """String fixed at 0 with a body of mass m at the free end: its frequencies move to
    the fixed-free ones as m -> 0, the gap shrinking like m (first order)."""
    _, free = _plant("wave", {"left": "fixed", "right": ["force"]}, n_c=60)
    w0, _ = _frequencies(free, 4)
    gaps = []
    for m in (1e-3, 1e-4):
        _, P = _plant("wave", {"left": "fixed", "right": {"ports": ["force"],
                                                          "body": {"mass": m}}}, n_c=60)
        w, _ = _frequencies(P, 4)
        gaps.append(np.abs(w - w0).max())
    assert gaps[1] < gaps[0]
    assert 5 < gaps[0] / gaps[1] < 20        # first order in m: a factor of about 10
    assert gaps[1] < 1e-3 * w0[-1]


def test_stiff_heavy_end_segment_converges_to_the_body():
    """A string whose last eps of length carries the mass m (density m / eps) and is
    stiff (tension 1e4) tends to the string with a rigid tip body of mass m: the
    frequency gap falls like eps (first order) as the segment shrinks."""
    m = 0.5
    _, P = _plant("wave", {"left": "fixed", "right": {"ports": ["force"],
                                                      "body": {"mass": m}}}, n_c=80)
    w_body, _ = _frequencies(P, 3)
    np.testing.assert_allclose(w_body, ref.string_frequencies("fixed", {"mass": m}, 3,
                                                               1.0, 1.0, 1.0), rtol=1e-9)
    gaps = []
    for eps in (0.1, 0.05, 0.025):
        def rho(z, eps=eps):
            return np.where(np.asarray(z) > 1.0 - eps, m / eps, 1.0)

        def T(z, eps=eps):
            return np.where(np.asarray(z) > 1.0 - eps, 1e4, 1.0)

        pde = models.wave(T=T, rho=rho, domain=(0.0, 1.0), boundary={
            "left": "fixed", "right": ["force"]})
        # 40 elements of degree 4: the segment is 4, 2 and 1 whole elements; a
        # consistent mass integrates at interior Gauss points only
        S = galerkin.discretize(pde, 160, method="fem", degree=4, mass="consistent")
        w, _ = _frequencies(S, 3)
        gaps.append(np.abs(w - w_body).max() / w_body.max())
    assert gaps[0] > gaps[1] > gaps[2]
    assert 1.5 < gaps[0] / gaps[1] < 3.0 and 1.5 < gaps[1] / gaps[2] < 3.0
    assert gaps[2] < 0.05            # the segment's mass sits eps / 2 inside the tip


def test_body_energy_is_part_of_the_hamiltonian():
    """Q = I with the body state x = p / sqrt(m): a body moving at velocity v with the
    field at rest has H = m v^2 / 2, and its port's output is v."""
    m = 0.7
    _, P = _plant("wave", {"left": "fixed", "right": {"ports": ["force"],
                                                      "body": {"mass": m}}}, n_c=20)
    x = np.zeros(P.n)
    v = 1.3
    x[P.body_states] = np.sqrt(m) * v
    assert P.energy(x) == pytest.approx(0.5 * m * v * v, rel=1e-14)
    assert (P.C @ x)[0] == pytest.approx(v, rel=1e-14)



# ------------------------------------------------ a body driven from the other end
# A rigid body at one end and an effort port at the other on the same pair: the pair is
# integrated as the paper's (momenta continuous), the body's inertia joins the end node
# (galerkin.merged_bodies). The references are the frequency equations of
# reference_frequencies.py, in displacement form.
MERGED_STRING = [
    ({"left": {"condition": "free", "body": {"mass": 0.3}}, "right": ["force"]},
     {"mass": 0.3}, "free"),
    ({"left": ["force"], "right": {"ports": ["force"], "body": {"mass": 0.3}}},
     "free", {"mass": 0.3}),
]


@pytest.mark.parametrize("bnd, rl, rr", MERGED_STRING, ids=["load-left", "body-port-right"])
def test_a_body_driven_from_the_other_end_has_the_strings_frequencies(bnd, rl, rr):
    """Spectral: the frequencies of the string with the body to round-off, and its one
    rigid mode; the body has no state of its own. fem of degree 2: order 4."""
    _, P = _plant("wave", bnd, n_c=80)
    w, zeros = _frequencies(P, 6)
    want = ref.string_frequencies(rl, rr, 6, 1.0, 1.0, 1.0)
    np.testing.assert_allclose(w, want, rtol=1e-11)
    assert zeros == ref.string_rigid_modes(rl, rr) == 1
    assert P.body_states.stop == P.body_states.start
    assert P.basis.merged_bodies == tuple(
        (end, 0) for end in ("left", "right") if isinstance(bnd[end], dict))
    errs = [np.abs(_frequencies(_plant("wave", bnd, n_c=n, disc={"method": "fem",
                                                                 "degree": 2})[1], 6)[0]
                   / want - 1).max() for n in (40, 80)]
    assert 3.6 < np.log2(errs[0] / errs[1]) < 4.6, errs


@pytest.mark.parametrize("disc", ["spectral", {"method": "fem", "degree": 2, "mass": "lumped"}])
def test_a_root_driven_beam_with_a_tip_body_has_the_timoshenko_frequencies(disc):
    """The paper's beam driven by force and torque at its root, free at the tip with a
    body (mass and inertia): the Timoshenko frequency equation with the body's inertia
    terms, and the beam's two rigid modes."""
    body = {"mass": 0.05, "inertia": 2.0e-6}
    _, P = _plant("timoshenko", {"left": ["force", "torque"],
                                 "right": {"condition": "free", "body": body}},
                  n_c=120 if disc == "spectral" else 480, disc=disc,
                  parameters=BEAM, domain=[0.0, 0.3])
    w, zeros = _frequencies(P, 6)
    want = ref.timoshenko_frequencies("free", body, 6, L=0.3, **BEAM)
    np.testing.assert_allclose(w, want, rtol=1e-11 if disc == "spectral" else 1e-3)
    assert zeros == ref.rigid_modes("free", body, 0.3) == 2


@pytest.mark.parametrize("sigma", [2.0, -0.5])
def test_a_merged_body_on_the_general_class_follows_the_sign_table(sigma):
    """The general class with P1 = [[0, sigma], [sigma, 0]]: the body's velocity is
    sigma e_p(a), so its m v^2 / 2 is m sigma^2 e_p(a)^2 / 2. The model's frequencies
    are the exact plant's (transfer-matrix spectrum, certified), to 1e-9."""
    from phsdesign.analysis.pde_spectrum import plant_spectrum
    from phsdesign.plant.exact import exact_plant

    cfg, P = _plant("general", {"left": {"condition": "free", "body": {"p": 0.3}},
                                "right": ["q"]}, n_c=80,
                    variables=["q", "p"], kinds=["strain", "momentum"],
                    P1=[[0, sigma], [sigma, 0]], P0=[[0, 0], [0, 0]], G0=[[0, 0], [0, 0]],
                    L=[1.5, 0.8])
    assert P.basis.merged_bodies == (("left", 0),)
    w, _ = _frequencies(P, 6)
    zs = plant_spectrum(exact_plant(cfg), 1.1 * w[-1])
    assert zs.certified
    r = np.sort(np.asarray(zs.roots).imag)
    np.testing.assert_allclose(w, r[r > 1e-6][:6], rtol=1e-9)


@pytest.mark.parametrize("bnd", [b for b, _, _ in MERGED_STRING], ids=["load-left",
                                                                      "body-port-right"])
@pytest.mark.parametrize("disc", ["spectral", "fem"])
def test_a_merged_bodys_momentum_and_energy(bnd, disc):
    """The total momentum, the field's plus the body's m v(end), rises at rate u under
    each force (on the body or at the other end) and is conserved without input; the
    energy of the end moving at v with the field's strain at rest holds the body's
    m v^2 / 2."""
    _, P = _plant("wave", bnd, n_c=40, disc=disc)
    end = "left" if isinstance(bnd["left"], dict) else "right"
    zb = P.pde.domain[0 if end == "left" else 1]
    m = 0.3
    v_row = np.zeros(P.n)  # the end's velocity e_p(end) = L_p z_p(end) (rho = 1)
    v_row[P.block(1)] = P.basis.values(1, np.array([zb]))[0]
    mom = _integral_rows(P, 1) + m * v_row
    for j in range(P.m):
        assert mom @ P.B[:, j] == pytest.approx(1.0, rel=1e-12), P.pde.port_list[j]
    assert np.abs(mom @ P.A).max() < 1e-10 * np.abs(P.A).max()
    # a rigid translation at v (every nodal co-energy v, the strain 0): H holds the
    # body's m v^2 / 2 beside the string's (length 1, rho 1), and every output is v
    v = 1.3
    T = P.basis.T[1]  # energy coordinates -> nodal co-energy coefficients
    e = np.full(P.block(1).stop - P.block(1).start, v)
    x = np.zeros(P.n)
    x[P.block(1)] = e / T if T.ndim == 1 else np.linalg.solve(T, e)
    np.testing.assert_allclose(P.basis.values(1, np.linspace(*P.pde.domain, 7)) @ x[P.block(1)],
                               v, rtol=1e-12)
    assert P.energy(x) == pytest.approx(0.5 * (1.0 + m) * v * v, rel=1e-12)
    np.testing.assert_allclose(P.C @ x, v, rtol=1e-12)
    # the left end (a merged body, or force-driven) moves with the field's velocity
    # there, whatever the inputs (the body's velocity was once read as an input's)
    from phsdesign.plant import reconstruct as rc

    (mo,) = rc.left_motion(P)
    assert mo["x"] @ x == pytest.approx(v, rel=1e-12)
    assert not mo["u"].any()


# --------------------------------------------------------------------- config
def test_paper_configuration_resolves_as_before():
    """The resolved boundary of the shipped configs is the form earlier versions wrote
    (so their config hashes, and the paper's results, are unchanged)."""
    cfg = config_mod.load_config("configs/beam.yaml")
    assert cfg["plant"]["boundary"] == {"left": "clamped", "right": ["force", "torque"]}
    cfg = config_mod.load_config("configs/wave.yaml")
    assert cfg["plant"]["boundary"] == {"left": "fixed", "right": ["force"]}


@pytest.mark.parametrize("bnd, key, fragment", [
    ({"left": "hinged"}, "plant.boundary.left", "'hinged'"),
    ({"right": ["force", "velocity"]}, "plant.boundary.right", "one port per component"),
    ({"right": ["thrust"]}, "plant.boundary.right", "'thrust'"),
    ({"left": "free", "right": "free"}, "plant.boundary", "at least one port"),
    ({"right": {"ports": ["velocity"], "body": {"mass": 1.0}}}, "plant.boundary.right.body",
     "velocity-driven"),
    ({"right": {"ports": ["force"], "body": {"mass": -1.0}}},
     "plant.boundary.right.body.mass", "-1"),
    ({"left": ["velocity"], "right": ["force"]}, "plant.boundary", "causality"),
    ({"right": {"ports": ["force"], "colour": 1}}, "plant.boundary.right", "colour"),
])
def test_bad_boundaries_name_their_key(bnd, key, fragment):
    with pytest.raises(ConfigError) as exc:
        _plant("wave", bnd, n_c=20)
    msg = str(exc.value)
    assert msg.startswith(key) and fragment in msg, msg
    assert "\n" not in msg


def test_staggered_grid_refuses_other_boundaries_and_names_the_alternative():
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": {"model": "timoshenko", "boundary": {"left": "free"}}})
    msg = str(exc.value)
    assert msg.startswith("plant.boundary.left") and "fem or spectral" in msg
    with pytest.raises(ConfigError) as exc:
        config_mod.resolve({"plant": {"model": "wave", "boundary": {
            "right": {"ports": ["force"], "body": {"mass": 1.0}}}}})
    assert str(exc.value).startswith("plant.boundary.right")


def test_example_configs_design_and_ports(tmp_path):
    """Each shipped boundary example resolves and builds with the ports its README line
    states."""
    want = {"beam_tip_body": ("force", "torque"),
            "beam_both_ends": ("left.force", "left.torque", "right.force", "right.torque"),
            "beam_hub": ("torque",), "wave_free": ("force",), "transmission_line": ("q",),
            "beam_arm_payload": ("torque",)}
    for name, ports in want.items():
        cfg = config_mod.load_config(f"configs/{name}.yaml")
        assert tuple(config_mod.plant_ports(cfg["plant"])) == ports


def test_robust_perturbs_the_bodies_mass_and_inertia():
    """robust draws a factor for each body's mass and inertia (whatever the profile),
    and the sample's plant carries the scaled body."""
    from phsdesign.analysis import robust as R

    cfg = config_mod.load_config("configs/beam_tip_body.yaml")
    assert R.parameter_names(cfg)[-2:] == ["right.body.mass", "right.body.inertia"]
    for profile in ("constant", "smooth"):
        spec = R.RobustSpec(samples=3, spread=0.3, profile=profile)
        s = R.draw(cfg, spec, 1)
        f = s["factors"]["right.body.mass"]
        assert 1 / 1.3 <= f <= 1.3 and f != 1.0
        pde = config_mod.build_pde(R.sample_config(cfg, s)["plant"])
        assert pde.bodies[0][2] == pytest.approx(0.05 * f, rel=1e-15)


def test_verify_reports_the_plants_own_size(tmp_path):
    """A tip-body plant at n_c = 80 has 84 states: verify at the design's n_c is "the
    design size", and the summary says both numbers."""
    from phsdesign.analysis.verify import verify
    from phsdesign.synthesis.pipeline import design

    cfg = config_mod.load_config("configs/beam_tip_body.yaml", ["plant.n_c=40"])
    d = design(cfg)
    assert d.plant.n == 44          # strains N + 1 each (two flow ends), two bodies
    same = verify(d, 40)
    assert same.n == 44 and same.n_c == 40 and same.refinement == "same"
    assert same.summary()["plant_n"] == 44 and same.stable
    finer = verify(d, 48)
    assert finer.n == 52 and finer.refinement == "finer"


# --------------------------------------------------------------------- review fixes
def _cli(*args):
    from typer.testing import CliRunner

    from phsdesign.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def test_every_command_on_a_general_plant_and_rigid_modes(tmp_path):
    """reduce and robust --simulate on the transmission line (no displacement: they
    follow the first output), exact with only the rigid mode in its band, and digital
    on a string with a rigid mode (which bounds no sample time)."""
    d = tmp_path / "tl"
    assert _cli("design", "configs/transmission_line.yaml", "--set", "plant.n_c=20",
                "--out", d, "--no-plot").exit_code == 0
    r = _cli("reduce", d, "--order", "8", "--nc", "40", "--out", tmp_path / "red")
    assert r.exit_code == 0, r.output
    assert "deviation of the first output" in r.stdout
    r = _cli("robust", d, "--samples", "2", "--nc", "40", "--simulate", "--jobs", "1",
             "--out", tmp_path / "rob")
    assert r.exit_code == 0, r.output
    w = tmp_path / "wf"
    assert _cli("design", "configs/wave_free.yaml", "--set", "plant.n_c=20", "--out", w,
                "--no-plot").exit_code == 0
    r = _cli("exact", w, "--band", "2", "--out", tmp_path / "ex")
    assert r.exit_code == 0, r.output
    r = _cli("digital", w, "--dt", "1e-2", "--nc", "40", "--out", tmp_path / "dig")
    assert r.exit_code in (0, 1), r.output      # a verdict, not a refused sample time


def test_every_command_on_a_merged_body(tmp_path):
    """The arm with a payload (a body merged into the tip node on the torque's pair, a
    body state on the other): design, verify, simulate, reduce, robust (which perturbs
    the payload), digital and exact (the PDE loop, certified) all run."""
    d = tmp_path / "arm"
    small = ["--set", "plant.n_c=40"]
    r = _cli("design", "configs/beam_arm_payload.yaml", *small, "--out", d, "--no-plot")
    assert r.exit_code == 0, r.output
    r = _cli("verify", d, "--nc", "80")
    assert r.exit_code == 0 and "stable" in r.stdout, r.output
    r = _cli("simulate", d, "--nc", "60", "--t-end", "0.3", "--out", tmp_path / "sim")
    assert r.exit_code == 0, r.output
    r = _cli("reduce", d, "--order", "8", "--nc", "60", "--out", tmp_path / "red")
    assert r.exit_code == 0, r.output
    r = _cli("robust", d, "--samples", "2", "--nc", "40", "--jobs", "1",
             "--out", tmp_path / "rob")
    assert r.exit_code == 0, r.output
    r = _cli("digital", d, "--dt", "1e-5", "--nc", "60", "--out", tmp_path / "dig")
    assert r.exit_code in (0, 1), r.output      # a verdict, not a refused sample time
    r = _cli("exact", d, "--band", "3e4", "--no-plot", "--out", tmp_path / "ex")
    assert r.exit_code == 0 and "certified" in r.stdout, r.output


def test_review_refusals_and_names():
    # a port and a condition on the same pair
    with pytest.raises(ConfigError) as exc:
        _plant("wave", {"right": {"ports": ["force"], "zero": ["velocity"]}}, n_c=20)
    assert str(exc.value).startswith("plant.boundary.right.zero")
    # spectral with two segments: sizes are multiples of 2 x variables, named as given
    cfg = config_mod.resolve({"plant": {"model": "wave", "discretization": "spectral",
                                        "parameters": {"rho": {"piecewise": {
                                            "breaks": [0.5], "values": [1, 4]}}}}})
    with pytest.raises(ConfigError) as exc:
        config_mod.check_plant_size(cfg["plant"], 42, "--nc")
    assert str(exc.value).startswith("--nc") and "multiple of 4" in str(exc.value)
    # a current-driven line's output is the voltage: named after its strain's effort
    cfg = config_mod.load_config("configs/transmission_line.yaml",
                                 ["plant.boundary.right=[phi]",
                                  "simulate.reference=[{time: 20.0, port: phi, value: 1.0}]"])
    assert config_mod.build_plant(cfg).output_names == ("q_effort",)
