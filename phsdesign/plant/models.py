"""The distributed port-Hamiltonian plants of the paper, eq. (Sys:Plant).

A plant is

    dz/dt = P1 d/dzeta (L(zeta) z) + (P0 - G0) L(zeta) z,   zeta in [a, b],

with boundary inputs and collocated outputs. :class:`PortHamiltonianPDE` is that data
model; :func:`timoshenko` and :func:`wave` are the two named instances of the paper
(Section 4 and Example 1). :func:`general` builds one from user-given matrices.

The staggered-grid discretization (:mod:`phsdesign.plant.discretize`) needs the energy
variables to come in conjugate pairs (a "strain" q and a "momentum" p with
P1[q, p] = P1[p, q] != 0, all other entries of P1 zero) and a diagonal L. Both of the
paper's examples have that form; :meth:`PortHamiltonianPDE.__post_init__` checks it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConfigError

ParamFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PortHamiltonianPDE:
    """A 1D boundary-controlled port-Hamiltonian PDE, paper eq. (Sys:Plant).

    Parameters
    ----------
    name : str
        Model name (``timoshenko``, ``wave``, ``general``).
    variables : tuple of str
        Names of the energy variables z_1..z_n.
    kinds : tuple of str
        ``"strain"`` or ``"momentum"`` for each variable. Strains live on the half
        grid (j - 1/2) h, momenta on the integer grid j h.
    P1, P0, G0 : ndarray (n, n)
        P1 = P1^T non-singular, P0 = -P0^T, G0 = G0^T >= 0.
    L_diag : tuple of callables
        The diagonal of L(zeta); each maps an array of zeta to positive values.
    domain : (a, b)
    ports : dict
        Port name -> index of the strain variable whose co-energy is the boundary
        effort at zeta = b (for the beam: force -> z1, torque -> z3).
    output_names : dict
        Port name -> name of the collocated output (velocity, angular velocity).
    parameters : dict
        The named physical parameters (callables of zeta).
    damping : dict
        Structural damping: ``{"kelvin_voigt": {i: tau}, "viscous": {i: c}}`` with i
        the index of a strain variable (Kelvin-Voigt: its stress gets tau times its
        strain rate) or of a momentum variable (viscous: a force c times its velocity
        per unit length), each a callable of zeta (:mod:`phsdesign.plant.damping`).
    """

    name: str
    variables: tuple
    kinds: tuple
    P1: np.ndarray
    P0: np.ndarray
    G0: np.ndarray
    L_diag: tuple
    domain: tuple
    ports: dict
    output_names: dict = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    damping: dict = field(default_factory=dict)
    terminations: dict = field(default_factory=dict)
    port_list: tuple = ()
    #: A full L(zeta): an n x n tuple of callables (L_diag holds its diagonal), or None
    #: for a diagonal L. Only the general class has one.
    L_full: tuple | None = None

    def __post_init__(self):
        n = len(self.variables)
        for key in ("P1", "P0", "G0"):
            M = np.asarray(getattr(self, key), dtype=float)
            if M.shape != (n, n):
                raise ConfigError(f"plant.{key}", f"a {n}x{n} matrix", f"shape {M.shape}")
            object.__setattr__(self, key, M)
        if len(self.kinds) != n or len(self.L_diag) != n:
            raise ConfigError("plant", f"{n} kinds and {n} entries of L", "a mismatch")
        if not np.allclose(self.P1, self.P1.T):
            raise ConfigError("plant.P1", "a symmetric matrix", "a non-symmetric one")
        if abs(np.linalg.det(self.P1)) < 1e-12:
            raise ConfigError("plant.P1", "a non-singular matrix", "a singular one")
        if not np.allclose(self.P0, -self.P0.T):
            raise ConfigError("plant.P0", "a skew-symmetric matrix", "a non-skew one")
        if not np.allclose(self.G0, self.G0.T) or np.linalg.eigvalsh(self.G0).min() < -1e-12:
            raise ConfigError("plant.G0", "a symmetric positive semidefinite matrix",
                              "one that is not")
        for k in self.kinds:
            if k not in ("strain", "momentum"):
                raise ConfigError("plant.kinds", "'strain' or 'momentum'", repr(k))
        _ = self.pairs  # evaluated for its check: raises ConfigError on a bad pairing
        if not self.terminations:
            # the paper's configuration: held at a, the ports' efforts given at b
            object.__setattr__(self, "terminations", _paper_terminations(self))

    def L_matrix(self, zeta) -> np.ndarray:
        """L(zeta) as matrices, shape (len(zeta), n, n)."""
        z = np.atleast_1d(np.asarray(zeta, float))
        n = self.n
        out = np.zeros((z.size, n, n))
        if self.L_full is None:
            for i in range(n):
                out[:, i, i] = self.L_at(i, z)
            return out
        for i in range(n):
            for j in range(n):
                out[:, i, j] = np.broadcast_to(np.asarray(self.L_full[i][j](z), float),
                                               z.shape)
        return out

    @property
    def coupled(self) -> bool:
        """L has off-diagonal entries (a full L)."""
        return self.L_full is not None

    @property
    def breaks(self) -> tuple:
        """The interfaces of piecewise coefficients (parameters, L, damping), sorted:
        where the Galerkin models put element boundaries and exact splits the domain."""
        from ..spec.piecewise import breaks_of

        fns = list(self.parameters.values()) + list(self.L_diag)
        for sect in (self.damping or {}).values():
            fns += list(sect.values())
        return tuple(sorted({b for f in fns for b in breaks_of(f)}))

    @property
    def input_names(self) -> tuple:
        return tuple(p.name for p in self.port_list)

    @property
    def output_list(self) -> tuple:
        return tuple(p.output for p in self.port_list)

    @property
    def paper_boundary(self) -> bool:
        """Held at a, free or force-driven at b, no bodies: the paper's configuration
        (the one the staggered grid represents)."""
        from ..spec.boundary import is_paper_boundary

        return is_paper_boundary(self.terminations)

    @property
    def bodies(self) -> list:
        """(end, pair index, inertia, port index or None) of each rigid body."""
        return [(end, k, t.body, t.port) for end in ("left", "right")
                for k, t in enumerate(self.terminations[end]) if t.body is not None]

    @property
    def n(self) -> int:
        """Number of energy variables (state variables per grid point)."""
        return len(self.variables)

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Conjugate (strain, momentum) index pairs from the pattern of P1."""
        out = []
        for i, kind in enumerate(self.kinds):
            nz = np.flatnonzero(np.abs(self.P1[i]) > 0)
            if len(nz) != 1 or nz[0] == i or self.kinds[nz[0]] == kind:
                raise ConfigError(
                    "plant.P1",
                    "one off-diagonal entry per row pairing a strain with a momentum "
                    "(the form the staggered-grid scheme needs)",
                    f"row {i} = {self.P1[i].tolist()}",
                )
            if kind == "strain":
                out.append((i, int(nz[0])))
        return out

    def L_at(self, i: int, zeta) -> np.ndarray:
        """Entry L_ii evaluated at the points ``zeta``."""
        z = np.asarray(zeta, dtype=float)
        return np.broadcast_to(np.asarray(self.L_diag[i](z), dtype=float), z.shape).copy()


def _paper_terminations(pde) -> dict:
    from ..spec.boundary import Port, Termination

    pairs = pde.pairs
    right, plist = [], []
    for k, (q, _) in enumerate(pairs):
        names = [n for n, qi in pde.ports.items() if qi == q]
        if names:
            right.append(Termination("effort", len(plist)))
            plist.append(Port(names[0], pde.output_names.get(names[0], names[0]), "right",
                              k, "effort"))
        else:
            right.append(Termination("effort"))
    # the ports in the order of pde.ports
    order = {n: i for i, n in enumerate(pde.ports)}
    perm = sorted(range(len(plist)), key=lambda i: order[plist[i].name])
    inv = {old: new for new, old in enumerate(perm)}
    right = [Termination(t.given, inv[t.port]) if t.port is not None else t for t in right]
    object.__setattr__(pde, "port_list", tuple(plist[i] for i in perm))
    return {"left": tuple(Termination("flow") for _ in pairs), "right": tuple(right)}


def _with_boundary(pde: PortHamiltonianPDE, model: str, boundary, comps) -> PortHamiltonianPDE:
    """``pde`` with the resolved ``plant.boundary`` (:mod:`phsdesign.spec.boundary`):
    its terminations, port list, and (for the paper's configuration) the legacy
    ``ports`` map of the staggered grid."""
    from ..spec.boundary import port_list, terminations

    plist = port_list(boundary, comps)
    terms = terminations(boundary, model, comps)
    pairs = pde.pairs
    ports = {p.name: pairs[p.pair][0] if p.pair < len(pairs) else None for p in plist}
    outs = {p.name: p.output for p in plist}
    if model == "general":
        # an effort port's output is the rate of its strain (its conjugate flow); a flow
        # port's is its strain's co-energy, the effort
        outs = {p.name: f"{p.name}_rate" if p.given != "flow" else f"{p.output}_effort"
                for p in plist}
    return replace(pde, ports=ports, output_names=outs, terminations=terms,
                   port_list=tuple(replace(p, output=outs[p.name]) for p in plist))


def _const_or_fn(value) -> ParamFn:
    if callable(value):
        return value
    v = float(value)
    return lambda z: np.full(np.shape(z), v)


def _damping(damping, strain: dict, momentum: dict) -> dict:
    """Named damping coefficients -> {"kelvin_voigt": {index: fn}, "viscous": {...}}."""
    damping = damping or {}
    return {"kelvin_voigt": {strain[k]: _const_or_fn(v)
                             for k, v in (damping.get("kelvin_voigt") or {}).items()},
            "viscous": {momentum[k]: _const_or_fn(v)
                        for k, v in (damping.get("viscous") or {}).items()}}


def timoshenko(T=3.4531e5, rho=0.0643, EI=37.0116, I_rho=2.1485e-6, domain=(0.0, 0.3),
               ports=("force", "torque"), damping=None, boundary=None) -> PortHamiltonianPDE:
    """Timoshenko beam of the paper's Section 4.

    z1 = w_zeta - phi (shear strain), z2 = rho w_t (transverse momentum),
    z3 = phi_zeta (curvature), z4 = I_rho phi_t (angular momentum);
    L = diag(T, 1/rho, EI, 1/I_rho). Clamped at zeta = a; force T z1(b) and torque
    EI z3(b) are the inputs, the tip velocity and angular velocity the outputs; or
    ``boundary``, a resolved ``plant.boundary`` (:mod:`phsdesign.spec.boundary`).
    Each parameter is a number or a callable of zeta. ``damping``:
    ``{"kelvin_voigt": {"shear": tau_s, "bending": tau_b}, "viscous": {"momentum": c_w,
    "angular_momentum": c_phi}}`` (:mod:`phsdesign.plant.damping`).
    """
    fT, frho, fEI, fIr = (_const_or_fn(p) for p in (T, rho, EI, I_rho))
    P1 = np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]], float)
    P0 = np.array([[0, 0, 0, -1], [0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0]], float)
    all_ports = {"force": 0, "torque": 2}
    outs = {"force": "velocity", "torque": "angular_velocity"}
    pde = PortHamiltonianPDE(
        name="timoshenko",
        variables=("shear_strain", "momentum", "curvature", "angular_momentum"),
        kinds=("strain", "momentum", "strain", "momentum"),
        P1=P1, P0=P0, G0=np.zeros((4, 4)),
        L_diag=(fT, lambda z: 1.0 / frho(z), fEI, lambda z: 1.0 / fIr(z)),
        domain=tuple(domain),
        ports={p: all_ports[p] for p in ports},
        output_names={p: outs[p] for p in ports},
        parameters={"T": fT, "rho": frho, "EI": fEI, "I_rho": fIr},
        damping=_damping(damping, {"shear": 0, "bending": 2},
                         {"momentum": 1, "angular_momentum": 3}),
    )
    if boundary is None:
        return pde
    from ..spec.boundary import COMPONENTS

    return _with_boundary(pde, "timoshenko", boundary, COMPONENTS["timoshenko"])


def wave(T=1.0, rho=1.0, domain=(0.0, 1.0), ports=("force",),
         damping=None, boundary=None) -> PortHamiltonianPDE:
    """Vibrating string, the paper's Example 1 (spillover).

    z1 = w_zeta (strain), z2 = rho w_t (momentum); P1 = [[0, 1], [1, 0]], P0 = G0 = 0,
    L = diag(T, 1/rho). Fixed at zeta = a; the force T z1(b) is the input (Neumann
    control) and the tip velocity the collocated output. ``damping``:
    ``{"kelvin_voigt": {"strain": tau}, "viscous": {"momentum": c}}``.
    """
    fT, frho = _const_or_fn(T), _const_or_fn(rho)
    pde = PortHamiltonianPDE(
        name="wave",
        variables=("strain", "momentum"),
        kinds=("strain", "momentum"),
        P1=np.array([[0.0, 1.0], [1.0, 0.0]]), P0=np.zeros((2, 2)), G0=np.zeros((2, 2)),
        L_diag=(fT, lambda z: 1.0 / frho(z)),
        domain=tuple(domain),
        ports={p: {"force": 0}[p] for p in ports},
        output_names=dict.fromkeys(ports, "velocity"),
        parameters={"T": fT, "rho": frho},
        damping=_damping(damping, {"strain": 0}, {"momentum": 1}),
    )
    if boundary is None:
        return pde
    from ..spec.boundary import COMPONENTS

    return _with_boundary(pde, "wave", boundary, COMPONENTS["wave"])


def euler_bernoulli(rho=0.0643, EI=37.0116, domain=(0.0, 0.3), damping=None,
                    boundary=None) -> PortHamiltonianPDE:
    """Euler-Bernoulli beam: z1 = rho w_t (momentum), z2 = w_zz (curvature),
    L = diag(1/rho, EI), J = [[0, -d2/dz2], [d2/dz2, 0]] (a second-order operator: not
    of the first-order class, discretized by :mod:`phsdesign.plant.hermite`). Two
    boundary components per end, as the Timoshenko beam's: force/velocity and
    torque/angular velocity. ``damping``: ``{"kelvin_voigt": {"bending": tau},
    "viscous": {"momentum": c}}``. P1 is formal (it pairs the two variables)."""
    frho, fEI = _const_or_fn(rho), _const_or_fn(EI)
    pde = PortHamiltonianPDE(
        name="euler_bernoulli", variables=("momentum", "curvature"),
        kinds=("momentum", "strain"),
        P1=np.array([[0.0, 1.0], [1.0, 0.0]]), P0=np.zeros((2, 2)), G0=np.zeros((2, 2)),
        L_diag=(lambda z: 1.0 / frho(z), fEI), domain=tuple(domain),
        ports={}, output_names={}, parameters={"rho": frho, "EI": fEI},
        damping=_damping(damping, {"bending": 1}, {"momentum": 0}),
        terminations={"left": (), "right": ()},
    )
    from ..spec.boundary import COMPONENTS

    return _with_boundary(pde, "euler_bernoulli",
                          boundary or {"left": "clamped", "right": ["force", "torque"]},
                          COMPONENTS["euler_bernoulli"])


def first_order_form(pde: PortHamiltonianPDE) -> PortHamiltonianPDE:
    """The plant as a first-order system of the class (Sys:Plant) in its co-energies,
    for the exact solution in zeta (:mod:`phsdesign.plant.exact`): the plant itself,
    except the Euler-Bernoulli beam, whose second-order operator becomes, in
    e = (v, v_z, F, M) with F = -M_z the shear force,

        v' = v_z,  v_z' = s M / EI,  F' = s rho v,  M' = -F,

    i.e. P1 pairing F with v and M with v_z (sigma = 1, the beam's port signs), P0 the
    skew coupling of v_z and F, and L = diag(1/rho, inf, inf, EI): the two components
    without energy are constraints (their 1/L is 0). Kelvin-Voigt damping on the
    bending multiplies EI by (1 + tau s), viscous damping on the momentum adds to G0."""
    if pde.name != "euler_bernoulli":
        return pde
    rho, EI = pde.parameters["rho"], pde.parameters["EI"]

    def inf(z):
        return np.full(np.shape(z), np.inf)

    damp = pde.damping or {}
    kv = list((damp.get("kelvin_voigt") or {}).values())
    visc = list((damp.get("viscous") or {}).values())
    P1 = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]], float)
    P0 = np.array([[0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 0]], float)
    return replace(pde, name="euler_bernoulli_first_order",
                   variables=("velocity", "angular_velocity", "shear_force",
                              "bending_moment"),
                   kinds=("momentum", "momentum", "strain", "strain"),
                   P1=P1, P0=P0, G0=np.zeros((4, 4)),
                   L_diag=(lambda z: 1.0 / np.asarray(rho(z), float), inf, inf, EI),
                   damping={"kelvin_voigt": {3: kv[0]} if kv else {},
                            "viscous": {0: visc[0]} if visc else {}})


def pair_transform(kinds, P1: np.ndarray):
    """None if P1 pairs each strain with one momentum; otherwise T with z = T z' such
    that T^-1 P1 T^-T pairs the k-th strain with the k-th momentum slot (sigma = 1).

    With P1 = [[0, A], [A^T, 0]] over (strains, momenta) and z_m = A^T mu, the new
    momentum co-energies are e_mu = A e_m: the flows conjugate to the strain efforts
    (the boundary power is e_s^T A e_m = e_s^T e_mu). The efforts, the ports on them,
    the energy (L' = T^T L T) and passivity are unchanged (P0' and G0' are congruent)."""
    kinds = list(kinds)
    s_idx = [i for i, k in enumerate(kinds) if k == "strain"]
    m_idx = [i for i, k in enumerate(kinds) if k == "momentum"]
    if len(s_idx) != len(m_idx):
        raise ConfigError("plant.kinds", "as many strains as momenta", f"{len(s_idx)} "
                          f"strains and {len(m_idx)} momenta")
    ss, mm = P1[np.ix_(s_idx, s_idx)], P1[np.ix_(m_idx, m_idx)]
    if np.any(ss) or np.any(mm):
        raise ConfigError("plant.P1", "a P1 that couples strains with momenta only "
                          "(its strain-strain and momentum-momentum blocks zero)",
                          f"P1 = {P1.tolist()}")
    A = P1[np.ix_(s_idx, m_idx)]
    if all(np.count_nonzero(row) == 1 for row in A) and \
            all(np.count_nonzero(col) == 1 for col in A.T):
        return None
    n = len(kinds)
    T = np.eye(n)
    for i, mi in enumerate(m_idx):
        for k, mk in enumerate(m_idx):
            T[mi, mk] = A[k, i]
    return T


def _congruent_L(Lm, T):
    """The callables of T^T L(zeta) T (entries None of L are 0)."""
    n = T.shape[0]

    def entry(i, j):
        terms = [(T[a, i] * T[b, j], Lm[a][b]) for a in range(n) for b in range(n)
                 if Lm[a][b] is not None and T[a, i] * T[b, j] != 0]

        def f(z, terms=terms):
            z = np.asarray(z, float)
            out = np.zeros(np.shape(z))
            for c, fn in terms:
                out = out + c * np.broadcast_to(np.asarray(fn(z), float), np.shape(z))
            return out
        return f

    return tuple(tuple(entry(i, j) for j in range(n)) for i in range(n))


def general(variables, kinds, P1, P0, G0, L, domain, ports,
            boundary=None) -> PortHamiltonianPDE:
    """A plant of the general class (Sys:Plant) from user-given matrices.

    ``L`` is the list of diagonal entries of L(zeta) (numbers or callables), or an
    n x n nested list of them (a full, symmetric positive definite L);
    ``ports`` maps a port name to a strain variable name.
    """
    variables = tuple(variables)
    L_full = None
    if any(isinstance(row, (list, tuple)) for row in L):
        L_full = tuple(tuple(_const_or_fn(v) for v in row) for row in L)
        L = [L_full[i][i] for i in range(len(variables))]
    T = pair_transform(kinds, np.asarray(P1, float))
    if T is not None:
        # a P1 coupling a strain with several momenta: the plant in the variables that
        # pair each strain with one flow (pair_transform), its ports unchanged
        n = len(variables)
        Lm = L_full if L_full is not None else tuple(
            tuple(_const_or_fn(L[i]) if i == j else None for j in range(n))
            for i in range(n))
        L_full = _congruent_L(Lm, T)
        L = [L_full[i][i] for i in range(n)]
        Ti = np.linalg.inv(T)
        P1 = Ti @ np.asarray(P1, float) @ Ti.T
        P1[np.abs(P1) < 1e-14] = 0.0
        P0 = Ti @ np.asarray(P0, float) @ Ti.T
        G0 = Ti @ np.asarray(G0, float) @ Ti.T
        strains = [variables[i] for i in range(n) if kinds[i] == "strain"]
        names = list(variables)
        for k, i in enumerate(i for i in range(n) if kinds[i] == "momentum"):
            names[i] = f"{strains[k]}_flow"
        variables = tuple(names)
    idx = {v: i for i, v in enumerate(variables)}
    port_idx = {}
    for pname, var in ports.items():
        if var not in idx:
            raise ConfigError(f"plant.boundary.right.{pname}", f"one of {list(variables)}",
                              repr(var))
        if kinds[idx[var]] != "strain":
            raise ConfigError(f"plant.boundary.right.{pname}", "a strain variable",
                              f"{var!r} is a momentum")
        port_idx[pname] = idx[var]
    pde = PortHamiltonianPDE(
        name="general", variables=variables, kinds=tuple(kinds),
        P1=np.asarray(P1, float), P0=np.asarray(P0, float), G0=np.asarray(G0, float),
        L_diag=tuple(_const_or_fn(v) for v in L), domain=tuple(domain),
        ports=port_idx, output_names={p: f"{p}_rate" for p in port_idx}, L_full=L_full,
    )
    if boundary is None:
        return pde
    from ..spec.boundary import components

    return _with_boundary(pde, "general", boundary,
                          components("general", variables, kinds, pde.P1.tolist()))


def general_components_of(variables, kinds, P1) -> tuple:
    """The boundary components of a general plant as the user wrote it: per strain,
    (strain, its flow, body key). With a P1 pairing each strain with one momentum the
    flow is that momentum; otherwise ``<strain>_flow`` (:func:`pair_transform`)."""
    from ..spec.boundary import components

    T = pair_transform(kinds, np.asarray(P1, float))
    if T is None:
        return components("general", variables, kinds, P1)
    strains = [v for v, k in zip(variables, kinds, strict=True) if k == "strain"]
    return tuple((q, f"{q}_flow", f"{q}_flow") for q in strains)
