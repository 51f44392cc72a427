"""Physical fields from a model's state: displacement, rotation, tip values, and static
equilibria under tip loads (the paper's initial condition, from the physics).

Defined for the ``timoshenko`` and ``wave`` models, whose displacement is the integral
of a strain variable. Each function asks the model, not the method: the staggered grid
integrates its grid values with the scheme's own difference and average rules; a mixed
Galerkin model (``P.basis``, :mod:`phsdesign.plant.galerkin`) integrates its polynomial
fields exactly.

Left end. The strains give the displacement relative to the left end: w(zeta) =
w(a) + (zeta - a) phi(a) + int_a^zeta (z1 + phi - phi(a)) (beam; w(a) + int z1 for
the string). With the left end held (clamped, fixed: the paper's configuration) w(a) =
phi(a) = 0 and the displacement is a function of the state
(:func:`displacement_operators`). Otherwise (free, pinned, a velocity-driven port or a
rigid body at a) the rigid coordinates w(a), phi(a) are not: they are the time
integrals of the left end's velocities, which :func:`left_motion` gives as linear maps
of the state and the input, so that a simulation can integrate them exactly by
augmenting its state (:mod:`phsdesign.analysis.simulate`).
"""

from __future__ import annotations

import numpy as np

from .discretize import PHSystem
from .models import PortHamiltonianPDE


def has_displacement(P) -> bool:
    """The model defines a displacement (and the beams a rotation): timoshenko, wave,
    euler_bernoulli."""
    pde = getattr(P, "pde", P)
    return pde.name in ("timoshenko", "wave", "euler_bernoulli")


def _held(t) -> bool:
    return t.given == "flow" and t.port is None and t.body is None


def left_held(P) -> bool:
    """Every conjugate pair is held (velocity 0, no port, no body) at the left end, as in
    the paper's configuration (clamped beam, fixed string): the displacement is then a
    function of the strains alone, and static equilibria under tip loads exist."""
    pde = getattr(P, "pde", P)
    return all(_held(t) for t in pde.terminations["left"])


def nodes(P: PHSystem) -> np.ndarray:
    """Nodes where displacement and rotation are reconstructed: a, a + j h (j = 1..N), b
    on the staggered grid; a, the nodes of the (transverse) momentum and b (the last)
    of a Galerkin model; for the Euler-Bernoulli beam the element boundaries and 3
    points inside each element, or more on fewer than 12 elements (48 intervals on the
    one element of ``spectral``)."""
    a, b = P.pde.domain
    if P.pde.name == "euler_bernoulli":  # element boundaries and points inside each:
        e = P.basis.edges                # 3, or enough for 48 intervals on few elements
        k = max(4, -(-48 // (len(e) - 1)))
        inner = e[:-1, None] + np.diff(e)[:, None] * (np.arange(1, k) / k)[None, :]
        return np.unique(np.r_[e, inner.ravel()])
    if P.basis is not None:
        z = np.sort(np.asarray(P.grid[P.pde.variables[P.pde.pairs[0][1]]], float))
        tol = 1e-12 * (b - a)
        z = z[z > a + tol]  # a momentum node at a (a free left end): a comes first anyway
        if z.size == 0 or z[-1] < b - tol:  # b held: no momentum node there
            z = np.r_[z, b]
        return np.r_[a, z]
    return np.r_[a, a + P.h * np.arange(1, P.N + 1), b]


def _galerkin_displacement(P: PHSystem) -> dict:
    """w and phi at :func:`nodes` as exact integrals of the model's polynomial fields:
    phi = int z3, w = int (z1 + phi) = int z1 + int (zeta - t) z3(t) dt."""
    z, bas, n = nodes(P), P.basis, P.n
    W = np.zeros((len(z), n))
    W[:, P.block(0)] = bas.integral(0, z)
    if P.pde.name == "wave":
        return {"w": W}
    Phi = np.zeros((len(z), n))
    Phi[:, P.block(2)] = bas.integral(2, z)
    W[:, P.block(2)] += bas.integral(2, z, order=2)
    return {"w": W, "phi": Phi}


def _cumulative(N: int, h: float) -> np.ndarray:
    """(N + 2) x N matrix: values at the nodes of the integral (from a) of a field
    sampled at the half points (midpoint rule on full cells, the last half cell from
    the last sample)."""
    S = np.zeros((N + 2, N))
    S[1:N + 1] = h * np.tril(np.ones((N, N)))
    S[N + 1] = S[N]
    S[N + 1, N - 1] += h / 2
    return S


def displacement_operators(P: PHSystem) -> dict:
    """Linear maps from the state x to the fields at :func:`nodes` (shape (N+2, n)).

    Timoshenko: z3 = phi_zeta, z1 = w_zeta - phi, clamped at a (w = phi = 0), so
    phi(zeta_j) = sum_{i<=j} h z3_i, and w_j = w_{j-1} + h (z1_j + (phi_{j-1} + phi_j)/2):
    the discrete inverse of the scheme's difference (D h) and average (F h) operators.
    Wave: z1 = w_zeta, w(a) = 0. Returns {"w": W} and, for the beam, {"phi": Phi}.
    """
    N, h, n = P.N, P.h, P.n
    name = P.pde.name
    if name not in ("timoshenko", "wave", "euler_bernoulli"):
        raise ValueError(f"displacement reconstruction is defined for the timoshenko, "
                         f"wave and euler_bernoulli models, not {name!r}")
    if name == "euler_bernoulli":
        # z2 = w_zz: phi = w_z = int z2, w = int (zeta - t) z2(t) dt (from a held end)
        z, bas = nodes(P), P.basis
        W, Phi = np.zeros((len(z), n)), np.zeros((len(z), n))
        W[:, P.block(1)] = bas.integral(1, z, order=2)
        Phi[:, P.block(1)] = bas.integral(1, z)
        return {"w": W, "phi": Phi}
    if P.basis is not None:
        return _galerkin_displacement(P)
    S = _cumulative(N, h)
    if name == "wave":
        W = np.zeros((N + 2, n))
        W[:, P.block(0)] = S
        return {"w": W}
    Phi = np.zeros((N + 2, n))
    Phi[:, P.block(2)] = S
    # w at the nodes: integral of z1 + phi, phi averaged over each cell (trapezoid)
    Z1 = np.zeros((N + 2, n))
    Z1[:, P.block(0)] = S
    avg = np.zeros((N + 2, N + 2))  # integral of phi over [a, node] by trapezoid rule
    widths = np.diff(nodes(P))
    for k in range(1, N + 2):
        avg[k] = avg[k - 1]
        avg[k, k - 1] += widths[k - 1] / 2
        avg[k, k] += widths[k - 1] / 2
    W = Z1 + avg @ Phi
    return {"w": W, "phi": Phi}


def tip_displacement_operator(P: PHSystem) -> np.ndarray:
    """Row vector c with w(b) = c @ x (relative to the left end's rigid motion, which
    :func:`left_motion` gives when the left end is not held)."""
    return displacement_operators(P)["w"][-1]


def left_motion(P: PHSystem) -> list[dict]:
    """The rigid coordinates of the left end that move, with their rates.

    One entry per conjugate pair not held at zeta = a (beam: pair 0 gives w(a), pair 1
    gives phi(a); string: w(a)), each a dict

    - ``name``: ``"w"`` or ``"phi"``;
    - ``x`` (n,) and ``u`` (m,): d/dt (that coordinate) = x @ state + u @ input, the
      velocity e_p(a) of the pair's momentum co-energy (w_t = e_2 = z2 / rho,
      phi_t = e_4 = z4 / I_rho);
    - ``lever``: {field: (n_z,)}: its contribution to each field of
      :func:`displacement_operators` at :func:`nodes` (w gets w(a) + (zeta - a) phi(a),
      phi gets phi(a)).

    The velocity at a is, by the end's termination
    (:mod:`phsdesign.spec.boundary`): a rigid body's velocity v = x_body / sqrt(m) from
    its state (``P.body_states``: momentum / sqrt(m), in the order of ``pde.bodies``),
    over sigma; a velocity-driven port's input u = sigma e_p(a), over sigma; at a free
    or force-driven end e_p(a) = L_p(a) z_p(a) from the momentum field: exact at the
    nodes of a lumped mass, where the co-energy is nodal (a continuous momentum, the
    momentum equation integrated by parts); for a consistent mass, or a discontinuous
    momentum (the pair integrated the other way, for a body or velocity port at b), the
    field's value at a, accurate to the order of the basis. Empty for a held left end,
    and for models without a displacement.
    """
    pde = P.pde
    if not has_displacement(P) or left_held(P):
        return []
    if P.basis is None:
        raise ValueError("the staggered grid represents a held left end only")
    a, _ = pde.domain
    z = nodes(P)
    merged = set(getattr(P.basis, "merged_bodies", ()))  # bodies without states
    bodies = [bd for bd in pde.bodies if (bd[0], bd[1]) not in merged]
    b0 = P.body_states.start if hasattr(P, "body_states") else P.n - len(bodies)
    out = []
    for k, t in enumerate(pde.terminations["left"]):
        if _held(t):
            continue
        if pde.name == "euler_bernoulli":
            q, p = 1, 0      # both components read the velocity field (value, slope)
        else:
            q, p = pde.pairs[k]
        sigma = float(pde.P1[q, p])
        vx, vu = np.zeros(P.n), np.zeros(P.m)
        if t.body is not None and ("left", k) not in merged:
            j = next(i for i, bd in enumerate(bodies) if bd[0] == "left" and bd[1] == k)
            vx[b0 + j] = 1.0 / (sigma * np.sqrt(t.body))
        elif t.given == "flow" and t.body is None:  # a velocity port: u = sigma e_p(a)
            vu[t.port] = 1.0 / sigma
        elif pde.name == "euler_bernoulli":  # the velocity field's value or slope at a
            vx[P.block(0)] = P.basis.end_value(0, "left", derivative=k,
                                               L=float(pde.L_at(0, np.array([a]))[0]))
        else:  # free, force-driven or a merged body: the momentum's co-energy at a
            vals = P.basis.values(p, np.array([a]))[0]
            vx[P.block(p)] = float(pde.L_at(p, np.array([a]))[0]) * vals
        if k == 0:
            lever = {"w": np.ones(z.size)}
            if pde.name in ("timoshenko", "euler_bernoulli"):
                lever["phi"] = np.zeros(z.size)
            out.append({"name": "w", "x": vx, "u": vu, "lever": lever})
        else:
            out.append({"name": "phi", "x": vx, "u": vu,
                        "lever": {"w": z - a, "phi": np.ones(z.size)}})
    return out


def fields(P: PHSystem, x: np.ndarray, left: dict | None = None) -> dict:
    """Physical fields of a state vector (or of columns of a matrix of states).

    Returns {name: (coordinates, values)}: the energy variables, the co-energies
    (velocity, angular velocity, forces), and displacement w (and rotation phi for the
    beam) at :func:`nodes`. ``left``: the rigid coordinates {"w": w(a), "phi": phi(a)}
    of a left end that is not held (:func:`left_motion`; default 0, the displacement
    relative to the left end).
    """
    x = np.asarray(x, dtype=float)
    out = {}
    for i, var in enumerate(P.pde.variables):
        pts = P.grid[var]
        vals = x[P.block(i)] if P.basis is None else P.basis.values(i, pts) @ x[P.block(i)]
        out[var] = (pts, vals)
        co = P.pde.L_at(i, pts)
        co = co.reshape((-1,) + (1,) * (x.ndim - 1))
        out[f"{var}_coenergy"] = (pts, co * vals)
    if P.pde.name == "timoshenko":
        out["velocity"] = out.pop("momentum_coenergy")
        out["angular_velocity"] = out.pop("angular_momentum_coenergy")
        out["shear_force"] = out.pop("shear_strain_coenergy")
        out["bending_moment"] = out.pop("curvature_coenergy")
    elif P.pde.name == "wave":
        out["velocity"] = out.pop("momentum_coenergy")
        out["force"] = out.pop("strain_coenergy")
    elif P.pde.name == "euler_bernoulli":
        out["velocity"] = out.pop("momentum_coenergy")
        out["bending_moment"] = out.pop("curvature_coenergy")
    if has_displacement(P):
        z = nodes(P)
        for k, M in displacement_operators(P).items():
            vals = M @ x
            for mo in left_motion(P) if left else ():
                lev = mo["lever"][k].reshape((-1,) + (1,) * (x.ndim - 1))
                vals = vals + lev * np.asarray(left.get(mo["name"], 0.0))
            out[{"w": "displacement", "phi": "rotation"}[k]] = (z, vals)
    return out


def static_tip_load(P: PHSystem, force: float = 0.0, torque: float = 0.0) -> np.ndarray:
    """State of static equilibrium under a tip force (and torque) at zeta = b.

    From the physics, not from typed-in numbers: for the clamped Timoshenko beam the
    shear force is constant and the bending moment linear, z1 = F / T(zeta),
    z3 = (F (b - zeta) + M) / EI(zeta), momenta zero; for the string z1 = F / T(zeta).
    (The paper's initial condition z1 = 0.2896e-4, z3 = -0.2702 zeta + 0.0811 is this
    state for F = 10 N.) Bodies at the right end rest (their momenta are 0). Zero loads
    give the rest state of any plant; nonzero loads need a held left end (ValueError).
    """
    x = np.zeros(P.n)
    if force == 0 and torque == 0:
        return x  # rest: the equilibrium of every plant
    _, b = P.pde.domain
    name = P.pde.name
    if name in ("timoshenko", "wave", "euler_bernoulli") and not left_held(P):
        raise ValueError("a static equilibrium under a tip load exists only with the left "
                         "end held (clamped/fixed): a free, pinned or driven left end lets "
                         "the loaded plant move off")
    if name == "euler_bernoulli":  # the moment F (b - z) + torque, projected
        x[P.block(1)] = P.basis.load(1, lambda z: force * (b - z) + torque)
        return x
    if P.basis is not None and name in ("timoshenko", "wave"):
        # the stresses of the equilibrium, projected: J e + B u = 0 holds exactly for the
        # model (galerkin.GalerkinBasis.load), whatever the coefficients
        if name == "wave" and torque:
            raise ValueError("the string has no torque input")
        x[P.block(0)] = P.basis.load(0, lambda z: np.full(np.shape(z), float(force)))
        if name == "timoshenko":
            x[P.block(2)] = P.basis.load(2, lambda z: force * (b - z) + torque)
        return x
    if name == "timoshenko":
        z1, z3 = P.grid["shear_strain"], P.grid["curvature"]
        x[P.block(0)] = force / P.pde.L_at(0, z1)
        x[P.block(2)] = (force * (b - z3) + torque) / P.pde.L_at(2, z3)
    elif name == "wave":
        if torque:
            raise ValueError("the string has no torque input")
        x[P.block(0)] = force / P.pde.L_at(0, P.grid["strain"])
    else:
        raise ValueError(f"static_tip_load is defined for timoshenko and wave, not {name!r}")
    return x


def static_tip_deflection(pde: PortHamiltonianPDE, force: float) -> float:
    """Analytic tip deflection of the clamped beam with constant parameters under a tip
    force: F L / T + F L^3 / (3 EI) (Timoshenko cantilever); F L / T for the string."""
    a, b = pde.domain
    Ln = b - a
    if pde.name == "timoshenko":
        T = float(pde.parameters["T"](np.array(a)))
        EI = float(pde.parameters["EI"](np.array(a)))
        return force * Ln / T + force * Ln**3 / (3 * EI)
    if pde.name == "euler_bernoulli":
        return force * Ln**3 / (3 * float(pde.parameters["EI"](np.array(a))))
    if pde.name == "wave":
        return force * Ln / float(pde.parameters["T"](np.array(a)))
    raise ValueError(pde.name)
