"""Mixed Galerkin port-Hamiltonian discretizations: finite elements and one spectral element.

The plant of eq. (Sys:Plant), dz/dt = P1 (L z)' + (P0 - G0) L z, with its energy
variables in conjugate (strain, momentum) pairs, is discretized by the partitioned
finite element method (Cardoso-Ribeiro, Matignon & Lefevre 2021): strains in V_s
(polynomials of degree p - 1 on each element, discontinuous), momenta in V_m
(continuous polynomials of degree p that vanish at the clamped end zeta = a). Per
variable both spaces have N = E p functions on E elements, so n_c = N x (number of
variables) keeps its meaning. ``spectral`` is one element of degree N (strains in
P_{N-1}, momenta in P_N): spectral accuracy for smooth coefficients.

Weak forms, with test functions phi in V_s and psi in V_m and the co-energies
e_i = L_i z_i replaced by their L2 projections e^_i onto the space of z_i:

    strain q:    int phi dz_q/dt = sigma int phi (e^_p)'  + sum_c P0[q,c] int phi e^_c
    momentum p:  int psi dz_p/dt = sigma psi(b) u_q - sigma int psi' e^_q + ...

(sigma = P1[q, p]). The momentum equations are integrated by parts, so the boundary
effort u_q at zeta = b (a force, a torque) enters weakly and an un-actuated effort
vanishes there naturally (free end); psi(a) = 0 is the clamped end. With mass matrices
M, the energy matrix K (int phi L phi^T) and D (the P1 and P0 terms, skew by
construction) this is

    x^' = M^-1 (D - R_G) e^ + M^-1 Bu u,   e^ = M^-1 K x^,

a port-Hamiltonian system with Q = K, J = M^-1 D M^-1, R = M^-1 R_G M^-1 and output
y = Bu^T e^ = sigma e^_p(b): the exact boundary velocity (for a constant L_p) at b,
the collocated output of the PDE with its sign (as :mod:`phsdesign.plant.exact`).

Coordinates. The state of a :class:`PHSystem` built here is in energy coordinates:
x = C^T x^ with K = C C^T, so that Q = I and H = |x|^2 / 2. The weights the designer
gives (Q_LQR = w I, R_c = alpha I) then mean the same thing for every n_c, element
degree and basis (Q_LQR = w I penalizes 2 w H). In raw coefficients Q spans ten
orders of magnitude at n_c = 80 and R_c = alpha I would be admissible only for alpha
below 1e-35 (NUMERICS.md).

Mass. ``lumped`` (the default of ``fem``) integrates strain products on the p Gauss
points and momentum products on the p + 1 Gauss-Lobatto points of each element, the
nodes of the bases: M, K and the damping are diagonal and J, R are sparse (banded),
so refined plants of 1e5 states fit. Degree 1 is then the lowest-order PFEM with a
trapezoidal mass, a staggered scheme in its own right. ``consistent`` (the default of
``spectral``) integrates exactly for constant coefficients (p + 2 Gauss points, 2p + 2
when a coefficient varies); J is then dense.

Damping. Viscous damping c on a momentum is an R_G block int psi c psi^T. Kelvin-Voigt
damping tau on a strain s adds tau L_s ds/dt to its stress; as on the staggered grid
(:mod:`phsdesign.plant.damping`) this gives R = J S C_tau S^T J^T >= 0 with
C_tau = int phi tau L_s phi^T, because J has no strain-strain block.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sps

from ..errors import ConfigError
from .models import PortHamiltonianPDE
from .quadrature import gauss, lagrange, lagrange_dx, lobatto

#: Sample points at which a coefficient is tested for being constant.
_SAMPLES = 101


def _is_constant(fn, a, b) -> bool:
    z = np.linspace(a, b, _SAMPLES)
    v = np.broadcast_to(np.asarray(fn(z), float), z.shape)
    return bool(np.ptp(v) <= 1e-14 * max(np.abs(v).max(), 1e-300))


class ElementBasis:
    """What the element bases of the Galerkin models share: their sizes, variables
    named by index or kind, and the evaluation and exact integration of a variable's
    field element by element. A basis supplies ``edges``, ``degree``, ``kinds`` and the
    hooks ``_shape`` (its local functions), ``_element_dofs``, ``_inv`` (1/L of a
    co-energy variable), ``size`` and ``_integral_points``."""

    @property
    def n_elements(self) -> int:
        return len(self.edges) - 1

    @property
    def N(self) -> int:
        return self.n_elements * self.degree

    def _index(self, i) -> int:
        """A variable index, or the first variable of a kind (``"momentum"``)."""
        return self.kinds.index(i) if isinstance(i, str) else int(i)

    def _raw_values(self, i: int, z) -> np.ndarray:
        """(len(z), size): variable ``i`` at ``z`` over its basis coefficients."""
        i = self._index(i)
        z = np.atleast_1d(np.asarray(z, float))
        e = np.clip(np.searchsorted(self.edges, z, side="right") - 1, 0, self.n_elements - 1)
        x0, he = self.edges[e], self.edges[e + 1] - self.edges[e]
        t = 2.0 * (z - x0) / he - 1.0
        Phi = self._shape(i, t, he)
        dofs = self._element_dofs(i)[e]
        out = np.zeros((len(z), self.size(i)))
        rows = np.repeat(np.arange(len(z)), Phi.shape[1])
        cols = dofs.ravel()
        keep = cols >= 0
        np.add.at(out, (rows[keep], cols[keep]), Phi.ravel()[keep])
        inv = self._inv(i)
        if inv is not None:
            tc = np.clip(t, -1.0 + 1e-13, 1.0 - 1e-13)     # inside element e
            out *= np.asarray(inv(x0 + (tc + 1.0) * he / 2), float)[:, None]
        return out

    def integral(self, i: int, z, order: int = 1) -> np.ndarray:
        """(len(z), size): int_a^z (z - t)^(order-1) / (order-1)! z_i(t) dt, exactly
        (Gauss quadrature of degree enough for the polynomial integrand). order 2 is
        the double integral (Cauchy's formula), e.g. w = int (z1 + int z3)."""
        i = self._index(i)
        z = np.atleast_1d(np.asarray(z, float))
        inv = self._inv(i)
        # with 1/L in the integrand (co-energy variables) a few more points: exact for
        # piecewise constant L, which the element boundaries follow
        tq, wq = gauss(self._integral_points(order) + (4 if inv is not None else 0))
        dofs = self._element_dofs(i)
        out = np.zeros((len(z), self.size(i)))
        fact = float(np.prod(np.arange(1, order)))
        for e in range(self.n_elements):
            lo = self.edges[e]
            hi = np.minimum(z, self.edges[e + 1])
            act = np.flatnonzero(hi > lo)
            if not len(act):
                continue
            he = self.edges[e + 1] - lo
            width = hi[act] - lo                                   # (k,)
            tt = lo + (tq[None, :] + 1.0) * width[:, None] / 2     # (k, nq) physical
            ww = wq[None, :] * width[:, None] / 2
            ker = ww * (z[act, None] - tt) ** (order - 1) / fact
            if inv is not None:
                ker = ker * np.asarray(inv(tt), float)
            t = 2.0 * (tt.ravel() - lo) / he - 1.0
            Phi = self._shape(i, t, np.full(t.size, he))
            Phi = Phi.reshape(len(act), len(tq), -1)
            loc = np.einsum("kq,kqj->kj", ker, Phi)
            for j, d in enumerate(dofs[e]):
                if d >= 0:
                    out[act, d] += loc[:, j]
        return self._to_state(i, out)


@dataclass(frozen=True)
class GalerkinBasis(ElementBasis):
    """The basis of a mixed Galerkin model: what consumers ask to reconstruct fields.

    Attributes
    ----------
    method : str
        ``"fem"`` or ``"spectral"``.
    edges : ndarray (E + 1,)
        Element boundaries.
    degree : int
        p: strains of degree p - 1, momenta of degree p on each element.
    mass : str
        ``"lumped"`` or ``"consistent"``.
    kinds : tuple of str
        ``"strain"`` or ``"momentum"`` per variable.
    T : tuple
        Per variable, x^_i = T_i x_i maps the energy coordinates of the state to the
        coefficients of the nodal basis (a vector: diagonal; or a matrix).
    rules : dict
        The quadrature rule (nodes, weights on [-1, 1]) of each pair of kinds.
    """

    method: str
    edges: np.ndarray
    degree: int
    mass: str
    kinds: tuple
    T: tuple
    rules: dict
    #: Per variable: ``"L2"`` (discontinuous, degree p - 1) or ``"H1"`` (continuous,
    #: degree p), and the ends (left, right) where an H1 space vanishes (essential).
    spaces: tuple = ()
    drops: tuple = ()
    #: Per variable None, or 1/L_i: the variable is discretized by its co-energy
    #: e_i = L_i z_i (the nodal coefficients are e_i's, z_i = e_i / L_i). The H1
    #: variables of a plant with piecewise coefficients: across a material interface the
    #: co-energy (velocity, stress) is continuous, the energy variable is not.
    inverse_L: tuple = ()
    #: A full L couples the variables' energy coordinates: x^ = T_state x over all the
    #: fields (T is then unused); None for a diagonal L
    T_state: np.ndarray | None = None
    offsets: tuple = ()
    #: (end, pair index) of the rigid bodies merged into an end node
    #: (:func:`merged_bodies`): no states of their own.
    merged_bodies: tuple = ()

    def state_values(self, i: int, z) -> np.ndarray:
        """(len(z), fields): energy variable ``i`` at ``z`` as a map of the whole field
        state (with a full L the variables' coordinates are coupled)."""
        if self.T_state is None:
            sizes = [self.size(k) for k in range(len(self.kinds))]
            off = np.r_[0, np.cumsum(sizes)]
            out = np.zeros((np.atleast_1d(z).size, int(off[-1])))
            out[:, off[i]:off[i + 1]] = self.values(i, z)
            return out
        raw = self._raw_values(i, z)
        return raw @ self.T_state[self.offsets[i]:self.offsets[i + 1], :]

    def _inv(self, i: int):
        return self.inverse_L[i] if self.inverse_L else None

    def space(self, i: int) -> str:
        if self.spaces:
            return self.spaces[i]
        return "L2" if self.kinds[i] == "strain" else "H1"

    def drop(self, i: int) -> tuple:
        if self.drops:
            return self.drops[i]
        return (False, False) if self.kinds[i] == "strain" else (True, False)

    def size(self, i: int) -> int:
        """Functions of variable ``i``: N for L2, N + 1 minus its essential ends for H1."""
        return dof_count(self.space(i), self.n_elements, self.degree, *self.drop(i))

    def local_nodes(self, i) -> np.ndarray:
        i = self._index(i)
        return gauss(self.degree)[0] if self.space(i) == "L2" else lobatto(self.degree + 1)[0]

    def _dofs(self, i) -> np.ndarray:
        i = self._index(i)
        return dof_map(self.space(i), self.n_elements, self.degree, *self.drop(i))

    _element_dofs = _dofs

    def _shape(self, i, t, he) -> np.ndarray:
        """Its local functions: Lagrange at the element's nodes (he unused)."""
        return lagrange(self.local_nodes(i), t)

    def _integral_points(self, order: int) -> int:
        return self.degree + order + 1

    def node_positions(self, i) -> np.ndarray:
        """Physical positions of the nodal functions of variable ``i`` (an index, or a
        kind: its first variable)."""
        i = self._index(i)
        t = self.local_nodes(i)
        x0, he = self.edges[:-1], np.diff(self.edges)
        z = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        dofs = self._dofs(i)
        out = np.empty(self.size(i))
        keep = dofs >= 0
        out[dofs[keep]] = z[keep]
        return out

    def _to_state(self, i: int, M: np.ndarray) -> np.ndarray:
        """Columns over nodal coefficients of variable i -> columns over its energy
        coordinates (right-multiply by T_i)."""
        T = self.T[i]
        return M * T[None, :] if T.ndim == 1 else M @ T

    def values(self, i: int, z) -> np.ndarray:
        """(len(z), N): the value of energy variable ``i`` at ``z`` from its block of
        the state."""
        if self.T_state is not None:
            raise ValueError("with a full L a variable depends on the whole state: "
                             "use state_values")
        return self._to_state(i, self._raw_values(i, z))

    def load(self, i: int, fn) -> np.ndarray:
        """State block of variable ``i`` whose projected co-energy e^_i is the L2
        projection of ``fn`` (a callable of zeta): x_i = T_i^T int phi fn, by the
        quadrature of the mass matrix. Used for static equilibria: with the exact
        stresses projected, J e + B u = 0 holds for the discrete model."""
        sp = self.space(i)
        t, w = self.rules[(sp, sp)]
        nodes = self.local_nodes(i)
        Phi = lagrange(nodes, t)
        x0, he = self.edges[:-1], np.diff(self.edges)
        zq = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        f = np.broadcast_to(np.asarray(fn(zq), float), zq.shape)
        inv = self._inv(i)
        if inv is not None:
            # the weighted projection (weight 1/L, the co-energy's mass matrix)
            tc = np.clip(t, -1.0 + 1e-13, 1.0 - 1e-13)
            zc = x0[:, None] + (tc[None, :] + 1.0) * he[:, None] / 2
            f = f * np.broadcast_to(np.asarray(inv(zc), float), zc.shape)
        loc = np.einsum("eq,qj->ej", f * w[None, :] * he[:, None] / 2, Phi)
        b = np.zeros(self.size(i))
        dofs = self._dofs(i)
        keep = dofs >= 0
        np.add.at(b, dofs[keep], loc[keep])
        T = self.T[i]
        return T * b if T.ndim == 1 else T.T @ b


def dof_map(space: str, E: int, p: int, drop_left: bool = True,
            drop_right: bool = False) -> np.ndarray:
    """(E, nloc) global index of each local function of E elements of degree p: ``L2``
    (also ``"strain"``) element by element, ``H1`` (also ``"momentum"``) continuous
    across elements (shared end nodes); -1 where an H1 function vanishes at an
    essential end (the paper's clamped end: psi(a) = 0, the default)."""
    if space in ("L2", "strain"):
        return np.arange(E * p).reshape(E, p)
    d = (np.arange(E)[:, None] * p + np.arange(p + 1)[None, :]) - int(drop_left)
    if drop_right:
        d[d == E * p - int(drop_left)] = -1
    return d


def dof_count(space: str, E: int, p: int, drop_left: bool, drop_right: bool) -> int:
    """Functions of a space (:func:`dof_map`)."""
    if space in ("L2", "strain"):
        return E * p
    return E * p + 1 - int(drop_left) - int(drop_right)


def slowness(pde: PortHamiltonianPDE, z) -> np.ndarray:
    """1 / (wave speed) at the points z: the largest |eigenvalue| of P1^-1 L(z)^-1 (for
    the Euler-Bernoulli beam (rho / EI)^(1/4), its wavenumber per sqrt(rad/s))."""
    z = np.atleast_1d(np.asarray(z, float))
    if pde.name == "euler_bernoulli":
        rho, EI = pde.parameters["rho"], pde.parameters["EI"]
        return (np.asarray(rho(z), float) / np.asarray(EI(z), float)) ** 0.25
    Linv = np.linalg.inv(pde.L_matrix(z))
    return np.abs(np.linalg.eigvals(np.linalg.inv(pde.P1)[None] @ Linv)).max(axis=1)


def segment_weights(pde: PortHamiltonianPDE) -> np.ndarray:
    """Per segment between the breaks: its travel time, length x the largest slowness
    (:func:`slowness` at 9 inner points): how many elements it needs for the same
    resolution as the others."""
    a, b = pde.domain
    cuts = np.array([a, *pde.breaks, b], float)
    out = []
    for lo, hi in pairwise(cuts):
        z = lo + (hi - lo) * np.linspace(0.05, 0.95, 9)
        out.append((hi - lo) * float(slowness(pde, z).max()))
    return np.array(out)


def mesh_for(N: int, method: str, degree: int | None, domain,
             breaks=(), weights=None) -> tuple[np.ndarray, int]:
    """Element boundaries and degree for N functions per variable. With ``breaks`` (the
    interfaces of piecewise coefficients) every break is an element boundary: the
    spectral method becomes one element per segment (degree N / segments), fem spreads
    its N / p elements over the segments in proportion to ``weights`` (their travel
    times, :func:`segment_weights`: a slow segment needs finer elements, or its
    discrete waves stop where the others' still run; default their lengths), at least
    one each, uniform within each segment."""
    a, b = domain
    cuts = np.array([a, *sorted(breaks), b], float)
    S = len(cuts) - 1
    if method == "spectral":
        if S == 1:
            return np.array([a, b], float), int(N)
        if N % S:
            raise ConfigError("plant.n_c", f"a multiple of {S} x (number of variables) "
                              f"(the spectral method puts one element on each of the {S} "
                              "segments of the piecewise coefficients)",
                              f"{N} functions per variable")
        return cuts, N // S
    p = int(degree)
    if N % p:
        raise ConfigError("plant.n_c", f"a multiple of (number of variables) x degree "
                          f"{p} (fem elements of degree {p} have {p} functions per "
                          "variable each)", f"{N} functions per variable")
    E = N // p
    if S == 1:
        return np.linspace(a, b, E + 1), p
    if E < S:
        raise ConfigError("plant.n_c", f"at least {S} elements (one per segment of the "
                          f"piecewise coefficients): n_c >= {S * p} x (number of "
                          "variables)", f"{E} elements")
    lengths = np.diff(cuts) if weights is None else np.asarray(weights, float)
    share = 1 + (E - S) * lengths / lengths.sum()
    counts = np.floor(share).astype(int)
    rest = E - counts.sum()
    counts[np.argsort(-(share - counts), kind="stable")[:rest]] += 1
    edges = [np.linspace(cuts[k], cuts[k + 1], counts[k] + 1)[:-1] for k in range(S)]
    return np.r_[np.concatenate(edges), b], p


def _rules(p: int, mass: str, varying: bool) -> dict:
    """Quadrature per pair of spaces (``L2``, ``H1``); the kinds name the spaces of
    the paper's configuration (strain: L2, momentum: H1), kept for callers."""
    if mass == "lumped":
        r = {("L2", "L2"): gauss(p), ("H1", "H1"): lobatto(p + 1),
             ("L2", "H1"): gauss(p + 1), ("H1", "L2"): gauss(p + 1)}
    else:
        nq = p + 2 + (p if varying else 0)
        r = {(k1, k2): gauss(nq) for k1 in ("L2", "H1") for k2 in ("L2", "H1")}
    name = {"L2": "strain", "H1": "momentum"}
    r.update({(name[k1], name[k2]): v for (k1, k2), v in list(r.items())})
    return r


def _check_coupled_ends(pde: PortHamiltonianPDE, drops) -> None:
    """With a full L a held end sets z_i = 0 strongly, which is e_i = (L z)_i = 0 only
    if every variable L couples to i is held there too: otherwise a ConfigError (the
    condition would be on the wrong co-energy)."""
    a, b = pde.domain
    Ls = np.abs(pde.L_matrix(np.linspace(a, b, 33))).max(axis=0)
    n = pde.n
    for e, end in enumerate(("left", "right")):
        held = {i for i in range(n) if drops[i][e]}
        for i in held:
            for j in range(n):
                if j != i and Ls[i, j] > 0 and j not in held:
                    raise ConfigError(f"plant.boundary.{end}", "held co-energies of "
                                      "variables that L couples only together (a full L "
                                      "mixes them: holding one alone is not built)",
                                      f"{pde.variables[i]!r} held, {pde.variables[j]!r} "
                                      "not")


def schemes(pde: PortHamiltonianPDE) -> list:
    """Per conjugate pair, the integration by parts: ``A`` (the momentum equation's:
    efforts natural, strains L2 and momenta H1; the paper's configuration) or ``B``
    (the strain equation's: flows natural, strains H1 and momenta L2), and the essential
    ends (left, right) of its H1 variable. An end that gives an effort through a port
    needs A; one that gives a flow through a port or a body needs B, except a body
    with an effort port at the other end: then A, with the body's mass merged into the
    end node of the momentum (:func:`merged_bodies`)."""
    out = []
    for k, (q, pm) in enumerate(pde.pairs):
        ends = [pde.terminations[e][k] for e in ("left", "right")]
        need_a = [t.given == "effort" and t.port is not None for t in ends]
        flow_port = [t.given == "flow" and t.port is not None and t.body is None
                     for t in ends]
        body = [t.body is not None for t in ends]
        if any(need_a) and any(flow_port):
            names = (pde.variables[q], pde.variables[pm])
            raise ConfigError("plant.boundary", "on each conjugate pair, ports of one "
                              "causality (an effort given at one end and a flow at the "
                              "other need a domain split, not built)",
                              f"pair {names}: an effort port at the "
                              f"{'left' if need_a[0] else 'right'} end and a flow port at "
                              f"the {'left' if flow_port[0] else 'right'} end")
        if any(flow_port) or (any(body) and not any(need_a)):
            out.append(("B", tuple(t.given == "effort" and t.port is None for t in ends)))
        else:
            out.append(("A", tuple(t.given == "flow" and t.port is None and t.body is None
                                   for t in ends)))
    return out


def merged_bodies(pde: PortHamiltonianPDE, sch=None) -> tuple:
    """(end, pair index) of the rigid bodies on a pair integrated as the paper's (scheme
    A: momenta H1, efforts natural), which it has where an effort port drives the
    other end. Such a body is no state of its own: rigidly attached, it moves with the
    end, and its inertia m joins the end node of the momentum's co-energy mass
    (int psi L_p^-1 psi + m sigma^2 at the end, sigma = P1[q, p]: the body's velocity
    is sigma e_p(end)), as a tip mass joins a finite element model; a port on it is the
    end's effort port. The other bodies are states coupled by a gyrator (scheme B)."""
    sch = schemes(pde) if sch is None else sch
    return tuple((end, k) for end, k, _, _ in pde.bodies if sch[k][0] == "A")


def discretize(pde: PortHamiltonianPDE, N: int, method: str = "fem", degree: int | None = 1,
               mass: str | None = None, sparse: bool = False, symmetrize: bool = True):
    """The mixed Galerkin model of ``pde`` with N functions per variable.

    Returns a :class:`~phsdesign.plant.discretize.PHSystem` in energy coordinates
    (Q = I) whose ``basis`` is a :class:`GalerkinBasis`. ``method``: ``fem`` (elements
    of ``degree`` p) or ``spectral`` (one element of degree N). ``mass``: ``lumped``
    or ``consistent`` (defaults: lumped for fem, consistent for spectral). ``sparse``
    returns CSR matrices (dense content for a consistent mass). ``symmetrize=False``
    returns J and R as assembled, before their round-off asymmetry is removed (the
    tests check that assembly, not the symmetrization).

    Boundaries (``pde.terminations``, :mod:`phsdesign.spec.boundary`): each conjugate
    pair is integrated by parts in the equation whose boundary term its ports need
    (:func:`schemes`); an H1 variable vanishes at its held ends. A variable then has
    N functions (L2, or H1 with one essential end), N + 1 or N - 1; rigid bodies add one
    state each, after the fields: x_body = momentum / sqrt(m), coupled to the field's
    flow port by a skew block of J (a gyrator: the body's velocity drives the end,
    the end's force acts back on the body).
    """
    from .discretize import PHSystem

    if int(N) != N or N < 1:
        raise ConfigError("plant.n_c", "a positive multiple of the number of variables",
                          f"{N} functions per variable")
    N = int(N)
    mass = mass or ("consistent" if method == "spectral" else "lumped")
    a, b = pde.domain
    breaks = pde.breaks
    edges, p = mesh_for(N, method, degree, pde.domain, breaks,
                        segment_weights(pde) if breaks else None)
    E = len(edges) - 1
    n, kinds = pde.n, pde.kinds
    damp = getattr(pde, "damping", None) or {}
    kv, visc = damp.get("kelvin_voigt") or {}, damp.get("viscous") or {}
    coeffs = list(pde.L_diag) + list(kv.values()) + list(visc.values())
    varying = not all(_is_constant(f, a, b) for f in coeffs)
    rules = _rules(p, mass, varying)
    # per variable: its space and essential ends, from the scheme of its pair
    sch = schemes(pde)
    spaces, drops = [None] * n, [None] * n
    for (q, pm), (kind, ess) in zip(pde.pairs, sch, strict=True):
        h1, l2 = (pm, q) if kind == "A" else (q, pm)
        spaces[h1], drops[h1] = "H1", ess
        spaces[l2], drops[l2] = "L2", (False, False)
    for (q, _), (kind, _) in zip(pde.pairs, sch, strict=True):
        if kind == "B" and q in kv:
            raise ConfigError("plant.damping.kelvin_voigt", "Kelvin-Voigt damping on a "
                              "pair driven by a velocity or holding a body (its strain "
                              "rate then depends on the input; not built)",
                              f"damping on {pde.variables[q]!r}")
    nodes = {"L2": gauss(p)[0], "H1": lobatto(p + 1)[0]}
    x0, he = edges[:-1], np.diff(edges)
    dofs = [dof_map(spaces[i], E, p, *drops[i]) for i in range(n)]
    sizes = [dof_count(spaces[i], E, p, *drops[i]) for i in range(n)]
    if min(sizes) < 1:
        raise ConfigError("plant.n_c", "more functions per variable (both ends of a "
                          "variable are held)", f"{N} functions per variable")

    def form(r, c, coef=None, deriv=False):
        """Matrix of int phi_r coef phi_c (phi_c' with ``deriv``) between the spaces of
        variables r and c, CSR."""
        sr, sc = spaces[r], spaces[c]
        t, w = rules[(sr, sc)]
        Pr = lagrange(nodes[sr], t)
        Pc = lagrange_dx(nodes[sc], t) if deriv else lagrange(nodes[sc], t)
        zq = x0[:, None] + (t[None, :] + 1.0) * he[:, None] / 2
        wq = w[None, :] * he[:, None] / 2
        if coef is not None:
            if breaks:
                # Gauss-Lobatto end nodes lie on element boundaries, some on a break:
                # each element sees its own segment's coefficient (13 digits inside)
                tc = np.clip(t, -1.0 + 1e-13, 1.0 - 1e-13)
                zq = x0[:, None] + (tc[None, :] + 1.0) * he[:, None] / 2
            wq = wq * np.broadcast_to(np.asarray(coef(zq), float), zq.shape)
        if deriv:
            wq = wq * (2.0 / he)[:, None]
        loc = np.einsum("qi,eq,qj->eij", Pr, wq, Pc)
        rows = np.broadcast_to(dofs[r][:, :, None], loc.shape).ravel()
        cols = np.broadcast_to(dofs[c][:, None, :], loc.shape).ravel()
        keep = (rows >= 0) & (cols >= 0)
        M = sps.coo_matrix((loc.ravel()[keep], (rows[keep], cols[keep])),
                           shape=(sizes[r], sizes[c]))
        M = M.tocsr()
        M.eliminate_zeros()
        return M

    lumped = mass == "lumped"
    # per variable: mass M_i, energy K_i, and Y_i = M_i^-1 C_i, T_i = C_i^-T (K = C C^T);
    # a co-energy variable (H1 with piecewise coefficients): its mass int psi L^-1 psi
    # = C C^T, and e^ = C^-T x, so Y_i = T_i = C_i^-T
    inv_L = [None] * n
    merged = merged_bodies(pde, sch)
    if merged and getattr(pde, "coupled", False):
        raise ConfigError("plant.boundary", "a rigid body on a pair driven by an effort "
                          "at its other end with a diagonal L (a full L with it is not "
                          "built)", f"a body at the {merged[0][0]} end and a full L")
    end_mass = [np.zeros(sz) for sz in sizes]  # merged bodies: m sigma^2 at the end node
    for end, k in merged:
        q, pm = pde.pairs[k]
        node = 0 if end == "left" else sizes[pm] - 1
        end_mass[pm][node] += float(pde.terminations[end][k].body) * float(pde.P1[q, pm]) ** 2
    for i in range(n):
        if spaces[i] == "H1" and (breaks or end_mass[i].any()):
            inv_L[i] = (lambda z, f=pde.L_diag[i]: 1.0 / np.asarray(f(z), float))
    Ys, Ts = [], []
    for i in range(n):
        if inv_L[i] is not None:
            Mc = form(i, i, inv_L[i])
            if end_mass[i].any():
                Mc = Mc + sps.diags(end_mass[i])
            if lumped:
                md = Mc.diagonal()
                if not np.all(np.isfinite(md)) or md.min() <= 0:
                    raise ConfigError("plant.parameters", "L(zeta) > 0 at every node",
                                      f"min 1/L mass {md.min():.4g}")
                c = np.sqrt(md)
                Ys.append(1.0 / c)
                Ts.append(1.0 / c)
            else:
                Cl = np.linalg.cholesky(0.5 * (Mc.toarray() + Mc.toarray().T))
                Ti = sla.solve_triangular(Cl, np.eye(sizes[i]), lower=True).T  # C^-T
                Ys.append(Ti)
                Ts.append(Ti)
            continue
        M = form(i, i)
        K = form(i, i, pde.L_diag[i])
        if lumped:
            m, kd = M.diagonal(), K.diagonal()
            if not np.all(np.isfinite(kd)) or kd.min() <= 0:
                raise ConfigError("plant.parameters", "L(zeta) > 0 at every node",
                                  f"min {kd.min():.4g}")
            c = np.sqrt(kd)
            Ys.append(c / m)
            Ts.append(1.0 / c)
        else:
            Md, Kd = M.toarray(), K.toarray()
            try:
                Cl = np.linalg.cholesky(0.5 * (Kd + Kd.T))
            except np.linalg.LinAlgError:
                raise ConfigError("plant.parameters", "L(zeta) > 0 on the domain (a "
                                  "positive definite energy matrix)", "an indefinite one") \
                    from None
            Ys.append(sla.cho_solve(sla.cho_factor(Md), Cl))
            Ts.append(sla.solve_triangular(Cl, np.eye(sizes[i]), lower=True).T)  # C^-T

    def congruence(X, r, c):
        """Y_r^T X Y_c (the blocks of J, R in energy coordinates)."""
        Yr, Yc = Ys[r], Ys[c]
        if lumped:
            return sps.diags(Yr) @ X @ sps.diags(Yc)
        return Yr.T @ (X @ Yc)

    Jb = [[None] * n for _ in range(n)]
    Rb = [[None] * n for _ in range(n)]
    coupled = bool(getattr(pde, "coupled", False))
    raw_J = [[None] * n for _ in range(n)]
    raw_R = [[None] * n for _ in range(n)]

    def add(blocks, r, c, X):
        blocks[r][c] = X if blocks[r][c] is None else blocks[r][c] + X

    def contrib(blocks, r, c, X):
        """Add the raw block X (r, c): in energy coordinates per block (a diagonal L),
        or kept raw for the one global congruence of a full L."""
        if coupled:
            add(raw_J if blocks is Jb else raw_R, r, c, X)
        else:
            add(blocks, r, c, congruence(X, r, c))

    for (q, pm), (kind, _) in zip(pde.pairs, sch, strict=True):
        s = pde.P1[q, pm]
        if kind == "A":
            G = form(q, pm, deriv=True)                      # int phi_q psi_p'
            contrib(Jb, q, pm, s * G)
            contrib(Jb, pm, q, -s * G.T)
        else:
            G = form(pm, q, deriv=True)                      # int psi_p phi_q'
            contrib(Jb, pm, q, s * G)
            contrib(Jb, q, pm, -s * G.T)
    P0 = 0.5 * (pde.P0 - pde.P0.T)
    for r in range(n):
        for c in range(n):
            if r != c and P0[r, c] != 0:
                contrib(Jb, r, c, P0[r, c] * form(r, c))
    G0 = 0.5 * (pde.G0 + pde.G0.T)
    for r in range(n):
        for c in range(n):
            if G0[r, c] != 0:
                contrib(Rb, r, c, G0[r, c] * form(r, c))
    for pm, cfn in visc.items():
        contrib(Rb, pm, pm, form(pm, pm, cfn))

    def assemble(blocks):
        def zero(r, c):
            return sps.csr_matrix((sizes[r], sizes[c]))

        if lumped:
            return sps.bmat([[X if X is not None else zero(r, c)
                              for c, X in enumerate(row)] for r, row in enumerate(blocks)],
                            format="csr")
        return np.block([[np.asarray(X.toarray() if sps.issparse(X) else X)
                          if X is not None else np.zeros((sizes[r], sizes[c]))
                          for c, X in enumerate(row)] for r, row in enumerate(blocks)])

    Yg = Tg = None
    if coupled:
        # a full L: K = int Phi^T L Phi couples the variables; x = C^T x^ with K = C C^T
        # over all fields, e^ = M^-1 K x^ = M^-1 C x (M the block-diagonal mass)
        off_ = np.r_[0, np.cumsum(sizes)].astype(int)
        nf_ = int(off_[-1])
        Kd = np.zeros((nf_, nf_))
        Md = np.zeros((nf_, nf_))
        for r in range(n):
            Md[off_[r]:off_[r + 1], off_[r]:off_[r + 1]] = form(r, r).toarray()
            for c in range(n):
                Kd[off_[r]:off_[r + 1], off_[c]:off_[c + 1]] = form(
                    r, c, pde.L_full[r][c]).toarray()
        try:
            Cl = np.linalg.cholesky(0.5 * (Kd + Kd.T))
        except np.linalg.LinAlgError:
            raise ConfigError("plant.L", "a positive definite energy matrix (L positive "
                              "definite on the domain)", "an indefinite one") from None
        Yg = sla.cho_solve(sla.cho_factor(Md), Cl)
        Tg = sla.solve_triangular(Cl, np.eye(nf_), lower=True).T
        for blocks, raw in ((Jb, raw_J), (Rb, raw_R)):
            Dd = np.zeros((nf_, nf_))
            for r in range(n):
                for c in range(n):
                    if raw[r][c] is not None:
                        X = raw[r][c]
                        Dd[off_[r]:off_[r + 1], off_[c]:off_[c + 1]] = (
                            X.toarray() if sps.issparse(X) else X)
            full = Yg.T @ Dd @ Yg
            for r in range(n):
                for c in range(n):
                    blocks[r][c] = full[off_[r]:off_[r + 1], off_[c]:off_[c + 1]]
        lumped = False   # dense from here on
    J = assemble(Jb)
    R = assemble(Rb)
    if symmetrize:
        J = 0.5 * (J - J.T)
        R = 0.5 * (R + R.T)

    offsets = np.r_[0, np.cumsum(sizes)].astype(int)
    nf = int(offsets[-1])
    if coupled:
        _check_coupled_ends(pde, drops)

    def end_column(k, end):
        """The boundary column (raw coefficients) of pair k's natural port at ``end``:
        scheme A, an effort u enters the momentum equation (sigma psi(b) u,
        +sigma psi(a) u at a with u = -e_q(a)); scheme B, a flow u = sigma e_p enters
        the strain equation (phi(b) u, -phi(a) u)."""
        q, pm = pde.pairs[k]
        kind = sch[k][0]
        var = pm if kind == "A" else q
        col = np.zeros(nf)
        node = 0 if end == "left" else sizes[var] - 1
        val = pde.P1[q, pm] if kind == "A" else (1.0 if end == "right" else -1.0)
        col[offsets[var] + node] = val
        return col

    def to_energy(col):
        if Yg is not None:
            return Yg.T @ col
        out = np.zeros_like(col)
        for i in range(n):
            blk = slice(offsets[i], offsets[i + 1])
            out[blk] = (Ys[i] * col[blk]) if lumped else Ys[i].T @ col[blk]
        return out

    plist = pde.port_list
    bodies = [bd for bd in pde.bodies if (bd[0], bd[1]) not in merged]
    nb = len(bodies)
    nc = nf + nb
    B = np.zeros((nc, len(plist)))
    for j, port in enumerate(plist):
        if port.given == "body" and (port.end, port.pair) not in merged:
            continue  # the effort on a body state (below)
        B[:nf, j] = to_energy(end_column(port.pair, port.end))
    if nb:
        Cb = np.zeros((nf, nb))
        for j, (end, k, m_, pidx) in enumerate(bodies):
            Cb[:, j] = to_energy(end_column(k, end)) / np.sqrt(m_)
            if pidx is not None:
                B[nf + j, pidx] = 1.0 / np.sqrt(m_)
        if sps.issparse(J):
            Cs = sps.csr_matrix(Cb)
            J = sps.bmat([[J, Cs], [-Cs.T, None]], format="csr")
            R = sps.bmat([[R, None], [None, sps.csr_matrix((nb, nb))]], format="csr")
        else:
            J = np.block([[J, Cb], [-Cb.T, np.zeros((nb, nb))]])
            R = np.block([[R, np.zeros((nf, nb))], [np.zeros((nb, nf)), np.zeros((nb, nb))]])

    if kv:
        strains = sorted(kv)
        for s1 in strains:
            for s2 in range(n):
                if kinds[s2] == "strain" and Jb[s1][s2] is not None:
                    raise ConfigError("plant.damping.kelvin_voigt", "damped strains that "
                                      "J does not couple to another strain",
                                      f"a P0 coupling of strains {s1} and {s2}")
        cols, mids = [], []
        for s_ in strains:
            Ct = form(s_, s_,
                      lambda z, s_=s_: np.asarray(kv[s_](z), float) * pde.L_diag[s_](z))
            T = Ts[s_]
            mids.append(sps.diags(T * Ct.diagonal() * T) if lumped
                        else T.T @ Ct.toarray() @ T)
            cols.append(np.arange(offsets[s_], offsets[s_ + 1]))
        idx = np.concatenate(cols)
        JS = J[:, idx]
        Cm = sps.block_diag(mids, format="csr") if lumped else sla.block_diag(*mids)
        Rk = JS @ Cm @ JS.T
        R = R + (0.5 * (Rk + Rk.T) if symmetrize else Rk)

    if lumped and not sparse:
        J, R = J.toarray(), R.toarray()
    elif not lumped and sparse:
        J, R = sps.csr_matrix(J), sps.csr_matrix(R)
    if sparse:
        J, R = sps.csr_matrix(J), sps.csr_matrix(R)
        Q = sps.identity(nc, format="csr")
    else:
        Q = np.eye(nc)
    basis = GalerkinBasis(method, edges, p, mass, tuple(kinds), tuple(Ts), rules,
                          tuple(spaces), tuple(drops),
                          tuple(inv_L) if any(f is not None for f in inv_L) else (),
                          Tg, tuple(int(o) for o in offsets), merged)
    grid = {name: basis.node_positions(i) for i, name in enumerate(pde.variables)}
    # h: the element length of fem; for the one spectral element the mean spacing of its
    # N functions, so that orders fitted against h (exact's convergence table) see N grow
    h = float((b - a) / (N if method == "spectral" else E))
    uniform = all(sz == N for sz in sizes) and not nb
    return PHSystem(J=J, R=R, Q=Q, B=B, grid=grid, h=h, N=N, pde=pde,
                    input_names=pde.input_names or tuple(pde.ports),
                    output_names=pde.output_list or tuple(
                        pde.output_names.get(p_, p_) for p_ in pde.ports),
                    basis=basis, offsets=None if uniform else tuple(int(o) for o in offsets))
