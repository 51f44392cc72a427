"""Physical fields from a model's state: displacement, rotation, tip values, and static
equilibria under tip loads (the paper's initial condition, from the physics).

Defined for the ``timoshenko`` and ``wave`` models, whose displacement is the integral
of a strain variable. Each function asks the model, not the method: the staggered grid
integrates its grid values with the scheme's own difference and average rules; a mixed
Galerkin model (``P.basis``, :mod:`phsdesign.plant.galerkin`) integrates its polynomial
fields exactly.
"""

from __future__ import annotations

import numpy as np

from .discretize import PHSystem
from .models import PortHamiltonianPDE


def nodes(P: PHSystem) -> np.ndarray:
    """Nodes where displacement and rotation are reconstructed: a, a + j h (j = 1..N), b
    on the staggered grid; a and the momentum nodes (b the last) of a Galerkin model."""
    a, b = P.pde.domain
    if P.basis is not None:
        return np.r_[a, P.basis.node_positions("momentum")]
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
    if name not in ("timoshenko", "wave"):
        raise ValueError(f"displacement reconstruction is defined for the timoshenko and "
                         f"wave models, not {name!r}")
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
    """Row vector c with w(b) = c @ x."""
    return displacement_operators(P)["w"][-1]


def fields(P: PHSystem, x: np.ndarray) -> dict:
    """Physical fields of a state vector (or of columns of a matrix of states).

    Returns {name: (coordinates, values)}: the energy variables, the co-energies
    (velocity, angular velocity, forces), and displacement w (and rotation phi for the
    beam) at :func:`nodes`.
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
    if P.pde.name in ("timoshenko", "wave"):
        z = nodes(P)
        for k, M in displacement_operators(P).items():
            out[{"w": "displacement", "phi": "rotation"}[k]] = (z, M @ x)
    return out


def static_tip_load(P: PHSystem, force: float = 0.0, torque: float = 0.0) -> np.ndarray:
    """State of static equilibrium under a tip force (and torque) at zeta = b.

    From the physics, not from typed-in numbers: for the clamped Timoshenko beam the
    shear force is constant and the bending moment linear, z1 = F / T(zeta),
    z3 = (F (b - zeta) + M) / EI(zeta), momenta zero; for the string z1 = F / T(zeta).
    (The paper's initial condition z1 = 0.2896e-4, z3 = -0.2702 zeta + 0.0811 is this
    state for F = 10 N.)
    """
    x = np.zeros(P.n)
    _, b = P.pde.domain
    name = P.pde.name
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
    if pde.name == "wave":
        return force * Ln / float(pde.parameters["T"](np.array(a)))
    raise ValueError(pde.name)
