"""The plant itself, not a discretization: exact transfer matrices and characteristic
functions of the PDE of the paper's eq. (Sys:Plant) at complex frequencies s.

In the Laplace domain, with the co-energy e = L z, the PDE s z = P1 (L z)' + (P0 - G0) L z
is the linear ODE on [a, b]

    e'(zeta) = M(s, zeta) e(zeta),   M = P1^-1 (s L_eff(s)^-1 - (P0 - G0_eff)).

Structural damping (:mod:`phsdesign.plant.damping`) enters exactly: Kelvin-Voigt on a
strain s multiplies its stiffness, L_s -> L_s (1 + tau s) (the stress is
L_s (z_s + tau z_s')); viscous damping c on a momentum p adds c to G0_pp.

Boundary conditions. Each end holds each conjugate pair (q, p), sigma = P1[q, p], by one
row (``pde.terminations``, with the signs of :mod:`phsdesign.spec.boundary`):

=================  ==================================  ==================================
end                right, zeta = b                     left, zeta = a
=================  ==================================  ==================================
effort given       e_q(b) = u   (0 when free)          -e_q(a) = u   (0 when free)
                   y = sigma e_p(b)                    y = sigma e_p(a)
flow given         j sigma e_p(b) = j u (0: held)      j sigma e_p(a) = j u (0: held)
                   y = e_q(b)                          y = -e_q(a)
body, inertia m    e_q(b) + m s sigma e_p(b) = u        -e_q(a) + m s sigma e_p(a) = u
                   y = sigma e_p(b)                    y = sigma e_p(a)
=================  ==================================  ==================================

(u = 0 where no port drives the pair; the rows of a given flow carry a factor j, see
below). With them dH/dt = [1/2 e^T P1 e]_a^b - int e^T G0 e = y^T u - ..., H with the
bodies' kinetic energies. A row is B_0 + s B_1 (s enters through the bodies only), the
inputs enter by the columns E, the outputs are read by the rows C, each at its own end.

Fast path: no input at the left end (the paper's configuration, held at a and the
efforts given at b, is one). The solutions with the left condition are
e(zeta) = Phi(zeta, a) X_0(s) c, X_0 a basis of the null space of the left rows: the
strain column e_q of a held pair (so X_0 = S, the strain columns of the identity, for a
held end, as before), j e_p of a free pair, j (m s sigma e_q + e_p) of a body (a
polynomial in s, so that chi stays entire). Phi grows like exp(kappa (b - a)), kappa
the largest real part of the eigenvalues of M (evanescent waves of the beam, or
damping); at high frequency one expm over the domain reaches cond ~ 1e21 for the beam.
So the domain is split into segments on which exp(kappa h) stays small (growth at most
``GROWTH`` per segment) and the solution subspace is re-orthonormalized after each one
(Godunov's method; Conte's orthonormalization):

    Phi_k X_{k-1} = X_k R_k  (QR),   so   Phi(b, a) X_0 = X_K R_K ... R_1.

Every quantity is then formed from the orthonormal X_K, and the growth sits in the
triangular factors, kept as logarithms:

    G(s) = R_y X_K (R_b X_K)^-1 E                                      (transfer matrix)
    chi(s) = det(R_b Phi(b, a) X_0) = det(R_b X_K) prod_k det R_k      (entire in s)

with R_b = B_0 + s B_1 the rows of the right end, E the columns placing the inputs, R_y
the output rows. The zeros of chi are the eigenvalues of the PDE (open loop).

General path: inputs at the left end (or at both). The boundary rows now act on
e(a) and e(b) together, B(s) = [B_a(s), B_b(s)] (n x 2n), so the propagated object is
the graph of Phi(b, a), the n-dimensional subspace {(e(a), e(b))} = range([I; Phi]) of
C^2n. Its basis starts as [X_0; X_0] with X_0 = the columns e_q, j e_p of every pair and
is propagated like the fast path's, one segment at a time with a QR of the 2n x n
basis per segment (only the lower half is multiplied: [U; V] -> [U; Phi_k V]):

    [X_0; Phi(b, a) X_0] = [U; V] R_K ... R_1,
    chi(s) = det(B(s) [U; V]) prod_k det R_k = det(B_a X_0 + B_b Phi X_0),
    G(s) = C [U; V] (B(s) [U; V])^-1 E.

Each step multiplies by diag(I, Phi_k), whose condition is that of Phi_k (at most
GROWTH^2): the subspace iteration is as stable as the fast path's, for twice the rows
and n instead of n/2 columns. The QR is Gram-Schmidt with a second projection, column by
column, vectorized over the frequencies (:meth:`ExactPlant._qr_step`).

Normalization on the imaginary axis. With J = diag(+1 on strains, -1 on momenta), a
lossless plant (P1^-1 P0 preserving the strain/momentum split, as in every shipped model)
has J M(jw) J = conj(M(jw)), so J Phi J = conj(Phi). The rows and columns above are
chosen J-real (r J = conj(r), J x = conj(x): the factor j on given flows and on the free
and body columns), which makes chi(jw) real in both paths and
chi(s) / prod |det R_k| (:meth:`ExactPlant.char_normalized`) a real function on the axis
(:func:`phsdesign.analysis.pde_spectrum.axis_roots`).

Eigenvalues at s = 0. A plant that no end holds against a rigid motion (free-free:
translation, for the beam also rotation; pinned-free: rotation) has one eigenvalue at
s = 0 per rigid motion (a constant momentum, no strain), and so has one whose ends both
hold the flow of a pair (a fixed-fixed string: the uniform stretch, a constant strain
that held velocities keep). :meth:`ExactPlant.zero_order` gives their number, the
dimension of the kernel of chi's matrix at s = 0 exactly; for a passive plant (a
contraction semigroup) eigenvalues on the axis are semisimple, so it is the order of the
zero of chi at 0 (the argument-principle counts of :mod:`phsdesign.analysis.pde_spectrum`
confirm it). Damping may move them (viscous damping on a rigid translation: s = -c/rho).

With a controller u = -G_c(s) y (G_c = C_c (sI - A_c)^-1 B_y + D_c), the closed-loop
boundary condition is (B + E G_c C) e = 0 and

    chi_cl(s) = det(sI - A_c) det((B + E G_c(s) C) X) prod_k det R_k

(X = X_K with the right rows in the fast path, [U; V] with all rows in the general
one) is entire (the adjugate of sI - A_c is polynomial): its zeros are the closed-loop
poles of the PDE with the controller. Functions return log chi (complex; the phase is
the sum of the factors' phases, continuous up to multiples of 2 pi).

Coefficients that vary along zeta use the fourth-order Magnus method on K segments,
Phi_k = expm(h/2 (A1 + A2) + sqrt(3)/12 h^2 [A2, A1]) with A1, A2 = M at the two Gauss
points of the segment (:mod:`phsdesign.plant.magnus`: the exponent as a polynomial in
s whose matrices are computed once per piece and K, and a Taylor exponential without
solves). It is symmetric, so its error expands in even powers (h^4, h^6)
and one Richardson step R_K = (16 G_2K - G_K) / 15 removes the h^4 term. ``transfer``
reports |R_K - R_K/2| plus a round-off term as the error estimate of R_K (in the
asymptotic range it exceeds the true error) and doubles K until it meets the tolerance.
Eigenvalues (:func:`phsdesign.analysis.exact.plant_spectrum`) are extrapolated the same
way from K and 2K, with |l_2K - l_K| / 15 (the error of l_2K) as the estimate.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import scipy.linalg as sla

from ..errors import ConfigError
from ..numerics import expm_stack as expm
from . import magnus as M4
from .magnus import apply as _apply
from .models import PortHamiltonianPDE, first_order_form

EPS = np.finfo(float).eps
#: Cap of the Magnus segments (varying coefficients): a band of about 2e4 wavelengths.
MAX_SEGMENTS = 20_000
#: 2^4: the Magnus step is of order 4 with an even error expansion (h^4, h^6, ...).
RICHARDSON = 16.0
#: Largest growth exp(kappa h) allowed on one segment (cond(Phi_k) <= GROWTH^2).
GROWTH = np.e**2
#: Matrix entries per block of Magnus steps (frequencies x segments x n x n): about
#: 4 MB of complex numbers (their exponentials in chunks of
#: :data:`phsdesign.plant.magnus.EXPM_CHUNK_ENTRIES`).
MAGNUS_BLOCK_ENTRIES = 262_144
#: Points at which :meth:`ExactPlant.phase_rate` evaluates eigenvalues on long inputs.
_RATE_POINTS = 64
#: Sample points on [a, b] at which coefficients are tested for being constant.
_SAMPLES = 101
#: Singular values of chi's normalized matrix at s = 0 below this are zero eigenvalues
#: (:meth:`ExactPlant.zero_order`; structural zeros come out at round-off, 1e-16).
ZERO_RTOL = 1e-10
#: Step polynomials (:meth:`ExactPlant._step_polynomial`) kept per plant: a few MB each
#: at the largest segment counts.
_STEP_CACHE = 12


@dataclass(frozen=True)
class Propagation:
    """The propagated basis, one per frequency, and sum_k log det R_k (k,). Fast path:
    X_K (k, n, n_s), the solutions at zeta = b; general path: [U; V] (k, 2n, n), the
    graph {(e(a), e(b))} (module docstring). Rows in the plant's coordinates (the
    balancing undone, :meth:`ExactPlant._unbalance`)."""

    X: np.ndarray
    logdet: np.ndarray


def _real_if(A: np.ndarray) -> np.ndarray:
    """A as a real array when it has no imaginary part (the paper's rows stay real)."""
    return A.real.copy() if not np.any(A.imag) else A


def boundary_rows(pde: PortHamiltonianPDE) -> dict:
    """Per end (``left``, ``right``) the rows of its boundary conditions (module
    docstring's table): ``B0``, ``B1`` (n_s x n: the row is B0 + s B1, acting on e at
    that end), ``E`` (n_s x m: the inputs) and ``C`` (m x n: the outputs read e at that
    end). Rows in the order of ``pde.pairs``; inputs in the order of ``pde.port_list``
    (for plants without one, ``pde.ports``: every port an effort at b)."""
    pairs = pde.pairs
    ns, n = len(pairs), pde.n
    m = len(pde.port_list) if pde.port_list else len(pde.ports)
    out = {}
    for end in ("left", "right"):
        sgn = 1.0 if end == "right" else -1.0
        B0 = np.zeros((ns, n), complex)
        B1 = np.zeros((ns, n), complex)
        E = np.zeros((ns, m), complex)
        C = np.zeros((m, n), complex)
        for k, ((q, p), t) in enumerate(zip(pairs, pde.terminations[end], strict=True)):
            sig = float(pde.P1[q, p])
            if t.body is not None:
                # right: m s v = u - e_q(b); left: m s v = u + e_q(a); v = sigma e_p
                B0[k, q] = sgn
                B1[k, p] = float(t.body) * sig
                if t.port is not None:
                    E[k, t.port] = 1.0
                    C[t.port, p] = sig
            elif t.given == "effort":
                # right: e_q(b) = u; left: -e_q(a) = u; y = sigma e_p
                B0[k, q] = sgn
                if t.port is not None:
                    E[k, t.port] = 1.0
                    C[t.port, p] = sig
            elif t.given == "flow":
                # sigma e_p = u (0: held), as j sigma e_p = j u (J-real); y = +-e_q
                B0[k, p] = 1j * sig
                if t.port is not None:
                    E[k, t.port] = 1j
                    C[t.port, q] = sgn
            else:
                raise ConfigError(f"plant.boundary.{end}", "a termination that gives "
                                  "the effort or the flow", repr(t))
        out[end] = {"B0": _real_if(B0), "B1": _real_if(B1), "E": _real_if(E),
                    "C": _real_if(C)}
    return out


def left_null_basis(pde: PortHamiltonianPDE):
    """(X0c, X0s, anchors): the basis X_0(s) = X0c + s X0s (n x n_s) of the null space of
    the left rows of an end without inputs (module docstring: e_q held, j e_p free,
    j (m s sigma e_q + e_p) a body), and per column the row of its s-independent entry
    (for the balancing's exact rescaling)."""
    n = pde.n
    pairs = pde.pairs
    X0c = np.zeros((n, len(pairs)), complex)
    X0s = np.zeros((n, len(pairs)), complex)
    anchors = []
    for k, ((q, p), t) in enumerate(zip(pairs, pde.terminations["left"], strict=True)):
        if t.port is not None:
            raise ConfigError("plant.boundary.left", "an end without inputs (the fast "
                              "path)", f"port {t.port} on pair {k}")
        if t.body is not None:
            X0c[p, k] = 1j
            X0s[q, k] = 1j * float(t.body) * float(pde.P1[q, p])
            anchors.append(p)
        elif t.given == "flow":
            X0c[q, k] = 1.0
            anchors.append(q)
        else:
            X0c[p, k] = 1j
            anchors.append(p)
    return _real_if(X0c), _real_if(X0s), anchors


class ExactPlant:
    """The PDE ``pde`` in the frequency domain (module docstring), with the boundary of
    ``pde.terminations`` at both ends.

    Parameters
    ----------
    pde : PortHamiltonianPDE
    segments : int, optional
        Segments of the Magnus method for varying coefficients (the coarse level of the
        Richardson pair; default 16). Constant coefficients need none: each segment's
        expm is exact and the count only keeps the growth per segment below GROWTH.

    Attributes (fast path, ``fast``: no input at the left end): ``S`` = X_0 at s = 0
    (``X0s`` its s-part), ``Rb`` (``Rb1``: its s-part), ``E``, ``Ry``: the right end's
    rows, inputs and outputs. General path: ``Rb``, ``Rb1`` (n x 2n), ``E`` (n x m),
    ``Ry`` (m x 2n), over (e(a), e(b)); ``S`` = [X_0; X_0]. ``B0``, ``B1`` are aliases
    of ``Rb``, ``Rb1``; ``rows`` (:func:`boundary_rows`) holds each end's own.
    """

    def __init__(self, pde: PortHamiltonianPDE, segments: int | None = None):
        #: the plant as given; ``pde`` is its first-order form (the Euler-Bernoulli
        #: beam's, :func:`~phsdesign.plant.models.first_order_form`)
        self.source_pde = pde
        pde = first_order_form(pde)
        self.pde = pde
        self.alpha = 1.0  # scale of all damping (G0, Kelvin-Voigt, viscous): scaled()
        self.split = 1    # constant coefficients: segments per growth segment: split()
        n = pde.n
        strains = [i for i, k in enumerate(pde.kinds) if k == "strain"]
        self.strains = strains
        self.n, self.ns = n, len(strains)
        if 2 * self.ns != n:
            raise ConfigError("plant", "as many strains as momenta", f"{self.ns} of {n}")
        rows = boundary_rows(pde)
        self.rows = rows
        self.m = rows["right"]["E"].shape[1]
        self.fast = all(t.port is None for t in pde.terminations["left"])
        if self.fast:
            self.S, self.X0s, self.anchors = left_null_basis(pde)   # X_0 = S + s X0s
            r = rows["right"]
            self.Rb, self.Rb1, self.E, self.Ry = r["B0"], r["B1"], r["E"], r["C"]
        else:
            la, rb = rows["left"], rows["right"]
            Z = np.zeros((self.ns, n))
            self.Rb = np.block([[la["B0"], Z], [Z, rb["B0"]]])
            self.Rb1 = np.block([[la["B1"], Z], [Z, rb["B1"]]])
            self.E = np.vstack([la["E"], rb["E"]])
            self.Ry = np.hstack([la["C"], rb["C"]])
            X0 = np.zeros((n, n), complex)
            anchors = []
            for k, (q, p) in enumerate(pde.pairs):
                X0[q, 2 * k] = 1.0
                X0[p, 2 * k + 1] = 1j
                anchors += [q, p]
            self.S = np.vstack([X0, X0])
            self.X0s = np.zeros_like(self.S)
            self.anchors = anchors
        self.B0, self.B1 = self.Rb, self.Rb1
        #: degree of chi's polynomial factor in s (the bodies): for phase_rate
        self._sdeg = int(np.count_nonzero(np.abs(self.Rb1).sum(axis=1))
                         + np.count_nonzero(np.abs(self.X0s).sum(axis=0)))
        self.P1inv = np.linalg.inv(pde.P1)
        a, b = pde.domain
        self.a, self.b, self.length = float(a), float(b), float(b) - float(a)
        damp = pde.damping or {}
        self._kv = dict(damp.get("kelvin_voigt") or {})
        self._visc = dict(damp.get("viscous") or {})
        # the pieces between the breaks of piecewise coefficients: each is propagated
        # on its own (exactly where its coefficients are constant), so an interface
        # costs no accuracy
        cuts = [self.a, *[float(x) for x in pde.breaks], self.b]
        self._pieces = []
        for pa, pb in pairwise(cuts):
            zs = np.linspace(pa, pb, _SAMPLES)[1:-1] if len(cuts) > 2 else \
                np.linspace(pa, pb, _SAMPLES)
            lin, tau, c = self._coefficients(zs)
            const = bool(
                np.all(np.ptp(lin, axis=0) <= 1e-14 * np.abs(lin).max(axis=0))
                and np.all(np.ptp(tau, axis=0) <= 1e-14 * (np.abs(tau).max() + 1e-300))
                and np.all(np.ptp(c, axis=0) <= 1e-14 * (np.abs(c).max() + 1e-300)))
            self._pieces.append((pa, pb, const))
        self.constant = all(p[2] for p in self._pieces)
        if len(self._pieces) > 1:   # the largest damping over the pieces (taus)
            zs = np.concatenate([np.linspace(pa, pb, _SAMPLES)[1:-1]
                                 for pa, pb, _ in self._pieces])
            lin, tau, c = self._coefficients(zs)
        self.segments = int(segments or 16)
        self.taus = tau.max(axis=0)
        self.lossless = not (np.any(tau) or np.any(c) or np.any(pde.G0))
        #: Segment steps done (points x segments), shared with the scaled() and
        #: with_split() copies: the work that :func:`phsdesign.analysis.
        #: spectrum_cost.estimate_seconds` predicts, reported beside it.
        self.work = [0]
        self._zero = {}
        self._steps = {}

    # -------------------------------------------------------------- coefficients
    def _coefficients(self, zeta):
        """1/L_i(zeta), the Kelvin-Voigt times tau_i(zeta) and viscous c_i(zeta),
        each (len(zeta), n)."""
        zeta = np.atleast_1d(np.asarray(zeta, float))
        n = self.n
        if getattr(self.pde, "coupled", False):   # a full L: L(zeta)^-1, (z, n, n)
            lin = np.linalg.inv(self.pde.L_matrix(zeta))
            z0 = np.zeros((zeta.size, n))
            return lin, z0, z0
        lin = np.column_stack([1.0 / self.pde.L_at(i, zeta) for i in range(n)])
        tau = np.zeros((zeta.size, n))
        c = np.zeros((zeta.size, n))
        for i, fn in self._kv.items():
            tau[:, i] = np.broadcast_to(np.asarray(fn(zeta), float), zeta.shape)
        for i, fn in self._visc.items():
            c[:, i] = np.broadcast_to(np.asarray(fn(zeta), float), zeta.shape)
        return lin, self.alpha * tau, self.alpha * c

    def scaled(self, alpha: float) -> ExactPlant:
        """The same plant with all damping multiplied by ``alpha`` (0: lossless); the
        homotopy of :func:`phsdesign.analysis.exact.plant_spectrum`."""
        import copy

        out = copy.copy(self)
        out.alpha = float(alpha)
        out.taus = self.taus * alpha / self.alpha if self.alpha else self.taus * 0
        out.lossless = self.lossless or alpha == 0.0
        return out

    def with_split(self, k: int) -> ExactPlant:
        """The same plant propagated on k times as many segments: the same function,
        rounded differently (constant coefficients; the round-off estimate of roots)."""
        import copy

        out = copy.copy(self)
        out.split = int(k)
        return out

    def singularities(self) -> list[float]:
        """The points s = -1/tau where a Kelvin-Voigt stiffness L (1 + tau s) vanishes
        (M has a pole there; chi is not entire)."""
        return sorted({-1.0 / t for t in self.taus if t > 0})

    def M(self, s, zeta) -> np.ndarray:
        """M(s, zeta), shape (len(s), len(zeta), n, n)."""
        return self._M_from(s, *self._coefficients(zeta))

    def _M_from(self, s, lin, tau, c) -> np.ndarray:
        """M(s, zeta) from the coefficients of :meth:`_coefficients` at the zeta (so that
        the Magnus steps evaluate the coefficient functions once per propagation)."""
        s = np.atleast_1d(np.asarray(s, complex))
        if lin.ndim == 3:   # a full L: M = P1^-1 (s L^-1 - P0 + G0)
            out = np.einsum("ij,kzjl->kzil", self.P1inv,
                            s[:, None, None, None] * lin[None].astype(complex))
            P0eff = self.pde.P0 - self.alpha * self.pde.G0
            return out - (self.P1inv @ P0eff)[None, None]
        if np.any(tau):
            den = 1.0 + s[:, None, None] * tau[None, :, :]
            if np.any(np.abs(den) < 1e-12):
                raise ConfigError("s", "a frequency away from the Kelvin-Voigt pole "
                                  "s = -1/tau", "s on it")
            lam = s[:, None, None] * lin[None] / den          # (k, z, n)
        else:
            lam = s[:, None, None] * lin[None]
        P0eff = self.pde.P0 - self.alpha * self.pde.G0
        out = np.einsum("ij,kzj->kzij", self.P1inv, lam.astype(complex))
        base = self.P1inv @ P0eff
        out = out - base[None, None]
        if np.any(c):
            # -P1^-1 (-diag(c)) = +P1^-1 diag(c)
            out = out + np.einsum("ij,zj->zij", self.P1inv, c)[None]
        return out

    # -------------------------------------------------------------- propagation
    def _segment_count(self, Ms: np.ndarray, length: float | None = None) -> np.ndarray:
        """Segments per frequency so that exp(kappa h) <= GROWTH on each (over
        ``length``, default the domain's)."""
        length = self.length if length is None else length
        kappa = np.abs(np.linalg.eigvals(Ms).real).max(axis=-1)
        return np.maximum(1, np.ceil(kappa * length / np.log(GROWTH))).astype(int)

    def propagate(self, s, segments: int | None = None) -> Propagation:
        """X_K (fast path) or [U; V] (general path) and sum log det R_k at the points
        ``s`` (module docstring)."""
        s = np.atleast_1d(np.asarray(s, complex))
        k = s.size
        logdet = np.zeros(k, complex)
        d = self._balance(s)
        bal = d[None, :] / d[:, None]
        X = self._start(s, d)
        K0 = None
        if not self.constant:
            K0 = int(segments) if segments else self.base_segments(s)
        for pa, pb, const in self._pieces:
            if const:
                X, logdet = self._propagate_constant(s, X, logdet, bal, pa, pb)
            else:
                Kp = K0 if len(self._pieces) == 1 else \
                    max(1, int(np.ceil(K0 * (pb - pa) / self.length)))
                X, logdet = self._propagate_magnus(s, X, logdet, bal, pa, pb, Kp)
        return self._unbalance(X, logdet, d)

    def _propagate_constant(self, s, X, logdet, bal, pa, pb):
        """Constant coefficients on [pa, pb]: one exact expm per growth segment."""
        length = pb - pa
        Ms = self.M(s, [0.5 * (pa + pb)])[:, 0]
        K = self._segment_count(Ms, length) * self.split
        Phi = expm(Ms * bal * (length / K)[:, None, None])
        for j in range(int(K.max())):
            act = j < K
            Y = self._advance(Phi[act], X[act]) if not act.all() else \
                self._advance(Phi, X)
            X[act], logdet[act] = self._qr_step(Y, logdet[act])
            # counted as the steps are made (sum = K.sum()): a long call's progress
            # lines move while it runs
            self.work[0] += int(act.sum())
        return X, logdet

    def _propagate_magnus(self, s, X, logdet, bal, pa, pb, K0):
        """Varying coefficients on [pa, pb]: K0 fourth-order Magnus steps
        (:mod:`phsdesign.plant.magnus`): their exponents from the step polynomial in s
        (or from M at the Gauss points, with Kelvin-Voigt damping) and their
        exponentials in blocks of segments, one batched expm per block: vectorized
        over frequencies and segments."""
        k = s.size
        h = (pb - pa) / K0
        W = self._step_polynomial(pa, pb, K0, bal)
        if W is None:
            lin, tau, c = self._coefficients(M4.gauss_points(pa, pb, K0))
        block = max(1, int(MAGNUS_BLOCK_ENTRIES // max(k * self.n * self.n, 1)))
        for j0 in range(0, K0, block):
            j1 = min(K0, j0 + block)
            self.work[0] += k * (j1 - j0)  # as the blocks are made (sum = k K0)
            if W is not None:
                Om = M4.exponents(s, W, j0, j1)
            else:
                sl = slice(2 * j0, 2 * j1)
                Om = M4.direct_exponents(self, s, lin[sl], tau[sl], c[sl], h, bal)
            Phi = M4.exponentials(Om)
            if self.fast and self.ns == 1:
                # one column: no subspace to keep independent, so the block's product
                # is formed first (a scaled product tree) and applied once
                Pb, logs = _product_tree(Phi)
                X, logdet = self._qr_step(_apply(Pb, X), logdet + logs)
                continue
            Phi = np.ascontiguousarray(Phi.transpose(1, 0, 2, 3))  # (segment, k, n, n)
            for b in range(j1 - j0):
                X, logdet = self._qr_step(self._advance(Phi[b], X), logdet)
        return X, logdet

    def _step_polynomial(self, pa, pb, K0, bal):
        """:func:`phsdesign.plant.magnus.step_polynomial`, kept for the calls that
        follow (a search evaluates the same segments many times): per piece, segment
        count, damping scale and balancing."""
        key = (pa, pb, int(K0), self.alpha, bal.tobytes())
        if key not in self._steps:
            if len(self._steps) >= _STEP_CACHE:
                self._steps.pop(next(iter(self._steps)))
            self._steps[key] = M4.step_polynomial(self, pa, pb, K0, bal)
        return self._steps[key]

    def _start(self, s, d) -> np.ndarray:
        """The first basis in the balanced coordinates e~ = D^-1 e: D^-1 X_0(s) W with
        W = diag(d at each column's anchor), exact for the unit columns (d are powers of
        2), so X_0 = S itself for a held left end; general path: [X_0; X_0]."""
        k = s.size
        X0 = np.broadcast_to(self.S.astype(complex), (k, *self.S.shape))
        if np.any(self.X0s):
            X0 = X0 + s[:, None, None] * self.X0s[None]
        dd = d if self.fast else np.concatenate([d, d])
        w = d[self.anchors]
        return np.ascontiguousarray(X0 * (w[None, None, :] / dd[None, :, None]))

    def _advance(self, Phi, X) -> np.ndarray:
        """One segment: Phi X (fast path), [U; Phi V] (general path)."""
        if self.fast:
            return _apply(Phi, X)
        n = self.n
        return np.concatenate([X[:, :n], _apply(Phi, X[:, n:])], axis=1)

    def _balance(self, s) -> np.ndarray:
        """The diagonal d of a similarity D (powers of 2: exact) that balances M at the
        call's largest |s| (LAPACK's balancing of |M| at the domain's middle): the
        beam's M h has a 1-norm of 180 at a spectral radius of 1 (units), which cost
        its exponentials 6 squarings. The steps then propagate e~ = D^-1 e with
        D^-1 M D = M * d_j / d_i (:meth:`_unbalance` goes back); the same in exact
        arithmetic."""
        top = s[np.argmax(np.abs(s))] if s.size else 1j
        if top == 0:  # M(0) = P1^-1 P0 is mostly zero: nothing to balance (zero_order)
            return np.ones(self.n)
        Mt = np.abs(self.M(np.array([top]), [0.5 * (self.a + self.b)])[0, 0])
        if not np.all(np.isfinite(Mt)):
            return np.ones(self.n)
        with np.errstate(all="ignore"):
            d = np.asarray(sla.matrix_balance(Mt + 1e-300 * np.eye(self.n), permute=False,
                                              separate=True)[1][0], float)
            # near s = 0 (a deflated search about the zeros there) the entries of M can
            # differ by 1e300, and the scaling overflows: then none
            ok = bool(np.all(np.isfinite(d)) and np.all(d > 0) and d.max() / d.min() < 1e150)
        return d if ok else np.ones(self.n)

    def _unbalance(self, X, logdet, d) -> Propagation:
        """Back from e~ = D^-1 e: the propagated basis of D^-1 Phi X_0 W (fast path) is
        X~ prod R; so Phi X_0 = (D X~) prod R W^-1: rows scaled by d, and sum log d over
        the anchors (the strains, for a held left end) taken off the log-determinant.
        General path: both halves' rows scaled by d, all of them taken off."""
        dd = d if self.fast else np.concatenate([d, d])
        return Propagation(X * dd[None, :, None],
                           logdet - float(np.log(d[self.anchors]).sum()))

    def band_segments(self, w_max: float) -> int:
        """:meth:`base_segments` at the top of a band Im s <= w_max (its two corners on
        and left of the axis): the K of the spectra's Magnus products."""
        return self.base_segments(np.array([1j * w_max, -0.01 * w_max + 1j * w_max]))

    def base_segments(self, s) -> int:
        """Varying coefficients: the segments of the Magnus method at the points ``s``:
        at least ``self.segments``, enough for the growth rule, and |mu| h <= 1."""
        return int(self.segments_each(s).max())

    def segments_each(self, s) -> np.ndarray:
        """:meth:`base_segments` of each point of ``s`` on its own."""
        s = np.atleast_1d(np.asarray(s, complex))
        zs = np.linspace(self.a, self.b, 17)
        mu = np.linalg.eigvals(self.M(s, zs)).reshape(s.size, -1)
        kappa = np.abs(mu.real).max(axis=1)
        # growth below GROWTH per segment, and |mu| h <= 1 (the Magnus step resolves
        # the waves)
        K = np.maximum(np.maximum(self.segments,
                                  np.ceil(kappa * self.length / np.log(GROWTH))),
                       np.ceil(np.abs(mu).max(axis=1) * self.length))
        return np.minimum(K, MAX_SEGMENTS).astype(int)

    @staticmethod
    def _qr_step(Y, logdet):
        """Y = Q R with orthonormal Q; logdet + log det R. Gram-Schmidt with a second
        projection ("twice is enough"), elementwise over the stack: one or two columns
        (the fast path of every shipped model) in closed form, more column by column.
        det R is real and positive (the diagonal of R is the norms)."""
        ns = Y.shape[-1]
        if ns == 1:
            r = np.sqrt((Y.real ** 2 + Y.imag ** 2).sum(axis=(1, 2)))
            return Y / r[:, None, None], logdet + np.log(r)
        if ns == 2:
            y1, y2 = Y[..., 0], Y[..., 1]
            r1 = np.sqrt((y1.real ** 2 + y1.imag ** 2).sum(axis=-1))
            q1 = y1 / r1[:, None]
            for _ in range(2):
                y2 = y2 - q1 * np.einsum("ki,ki->k", q1.conj(), y2)[:, None]
            r2 = np.sqrt((y2.real ** 2 + y2.imag ** 2).sum(axis=-1))
            Q = np.empty_like(Y)
            Q[..., 0] = q1
            Q[..., 1] = y2 / r2[:, None]
            return Q, logdet + np.log(r1) + np.log(r2)
        # more columns (the general path's 2n x n graph, n >= 3 pairs): the same,
        # column by column (LAPACK's QR of a stack loops over its matrices: 20 times
        # slower at 1000 8 x 4 matrices)
        Q = np.empty_like(Y)
        logr = np.zeros(Y.shape[0])
        for j in range(ns):
            y = Y[..., j]
            if j:
                Qj = Q[..., :j]
                for _ in range(2):
                    y = y - np.einsum("kij,kj->ki", Qj,
                                      np.einsum("kij,ki->kj", Qj.conj(), y))
            r = np.sqrt((y.real ** 2 + y.imag ** 2).sum(axis=-1))
            Q[..., j] = y / r[:, None]
            logr = logr + np.log(r)
        return Q, logdet + logr

    def phase_rate(self, s) -> np.ndarray:
        """A bound of |d log chi / ds| at the points ``s``: (b - a) sum_i |mu_i| / |s| over
        the eigenvalues mu_i of M (each wave contributes (b - a) d mu_i / ds, and
        |d mu / ds| <= |mu / s| for mu ~ s^q, q <= 1; the sum over all n eigenvalues
        counts each wave twice); the maximum over zeta for varying coefficients. Sets
        the first samples of the argument
        principle (:func:`phsdesign.analysis.zeros.argument_count`)."""
        s = np.atleast_1d(np.asarray(s, complex))
        if s.size > 2 * _RATE_POINTS:
            # smooth in s: eigenvalues at every k-th point, linear in between (the
            # points of an edge of a contour come in order)
            idx = np.unique(np.linspace(0, s.size - 1, _RATE_POINTS).round().astype(int))
            return np.interp(np.arange(s.size), idx, self.phase_rate(s[idx]))
        mids = [0.5 * (pa + pb) for pa, pb, _ in self._pieces]
        zs = mids if self.constant else np.r_[np.linspace(self.a, self.b, 9), mids]
        mu = np.abs(np.linalg.eigvals(self.M(s, zs))).sum(axis=-1).max(axis=-1)
        den = np.maximum(np.abs(s), 1e-3 * np.abs(s).max() + 1e-300)
        if self._sdeg:  # the bodies: about deg / |s| more (it sets the first samples only)
            return (self.length * mu + self._sdeg) / den
        return self.length * mu / den

    # -------------------------------------------------------------- plant functions
    def rows_at(self, s) -> np.ndarray:
        """The boundary rows R_b(s) = B0 + s B1 (fast path: the right end's, n_s x n;
        general path: both ends', n x 2n): one matrix when no body makes them depend on
        s, else a stack (k, ., .)."""
        if not np.any(self.Rb1):
            return self.Rb
        s = np.atleast_1d(np.asarray(s, complex))
        return self.Rb[None] + s[:, None, None] * self.Rb1[None]

    def _transfer_at(self, s, segments=None) -> np.ndarray:
        P = self.propagate(s, segments)
        Z = self.rows_at(s) @ P.X                          # (k, ns, ns)
        Y = self.Ry @ P.X                                  # (k, m, ns)
        return Y @ np.linalg.solve(Z, np.broadcast_to(self.E, (len(Z), *self.E.shape)))

    def transfer(self, s, rtol: float = 1e-10, max_segments: int = 4096):
        """The exact transfer matrix G(s) from u to y, shape (len(s), m, m), and an
        error estimate per point (0 for constant coefficients: each step is exact up to
        round-off). Varying coefficients: one Richardson step on the Magnus method,
        R_K = (16 G_2K - G_K) / 15 (error O(h^6)), doubling K until the estimate
        |R_K - R_K/2| (which bounds the error of R_K in the asymptotic range) is below
        ``rtol`` relative to |G|."""
        s = np.atleast_1d(np.asarray(s, complex))
        if self.constant:
            return self._transfer_at(s), np.zeros(s.size)
        # each frequency with the segments it needs (rounded up to a power of 2 times
        # the least): low frequencies do not pay for the highest one's steps
        G = np.zeros((s.size, self.m, self.m), complex)
        est = np.zeros(s.size)
        for idx, K in self._segment_groups(s):
            G[idx], est[idx] = self._transfer_richardson(s[idx], K, rtol, max_segments)
        return G, est

    def transfer_product(self, s) -> np.ndarray:
        """G(s) of one Magnus product, each point at its own base segments (as the
        first level of :meth:`transfer`), without the Richardson step and its error
        estimate: for identities that every product keeps exactly, such as
        G + G^H = 0 on the imaginary axis of a lossless plant (its Magnus exponentials
        stay in the plant's group at any step)."""
        s = np.atleast_1d(np.asarray(s, complex))
        if self.constant:
            return self._transfer_at(s)
        G = np.zeros((s.size, self.m, self.m), complex)
        for idx, K in self._segment_groups(s):
            G[idx] = self._transfer_at(s[idx], K)
        return G

    def _segment_groups(self, s):
        """(indices, K) per group of points with the same base segments, rounded up to
        a power of 2 times the least (:meth:`transfer`)."""
        K_each = self.segments_each(s)
        level = np.ceil(np.log2(np.maximum(K_each, 1) / self.segments)).clip(0)
        groups = np.unique(level)
        if groups.size == 1:
            return [(np.arange(s.size), int(K_each.max()))]
        return [(np.flatnonzero(level == lv),
                 int(min(self.segments * 2 ** int(lv), MAX_SEGMENTS))) for lv in groups]

    def _transfer_richardson(self, s, K: int, rtol: float, max_segments: int):
        """:meth:`transfer` at the points ``s``, starting from K segments."""
        G1 = self._transfer_at(s, K)
        R_prev = None
        while True:
            G2 = self._transfer_at(s, 2 * K)
            R = (RICHARDSON * G2 - G1) / (RICHARDSON - 1.0)
            if R_prev is not None:
                scale = np.abs(R).max(axis=(1, 2))
                # truncation (Richardson) plus the round-off of 2K products
                est = np.abs(R - R_prev).max(axis=(1, 2)) + 20 * K * EPS * scale
                if np.all(est <= rtol * scale) or 4 * K > max_segments:
                    return R, est
            R_prev, G1, K = R, G2, 2 * K

    def log_char(self, s, segments=None) -> np.ndarray:
        """log chi(s) of the open loop (complex; zeros of chi = eigenvalues)."""
        P = self.propagate(s, segments)
        sign, logabs = np.linalg.slogdet(self.rows_at(s) @ P.X)
        with np.errstate(divide="ignore"):
            return logabs + np.log(sign) + P.logdet

    def char_normalized(self, s, segments=None) -> np.ndarray:
        """chi(s) / prod_k |det R_k| = det(R_b X_K) exp(i sum_k arg det R_k) (general
        path: det(B [U; V]) ...): chi with its growth removed, continuous in s, with the
        zeros of chi. On the imaginary axis of a lossless plant it is real (the J-real
        rows and columns of the module docstring;
        :func:`phsdesign.analysis.pde_spectrum.axis_roots`)."""
        P = self.propagate(s, segments)
        return np.linalg.det(self.rows_at(s) @ P.X) * np.exp(1j * P.logdet.imag)

    def log_char_closed(self, s, ctrl_fr, lam_c, segments=None) -> np.ndarray:
        """log chi_cl(s) with a controller (``ctrl_fr``: its frequency response
        G_c(s) of shape (k, m, m); ``lam_c``: the eigenvalues of A_c)."""
        s = np.atleast_1d(np.asarray(s, complex))
        P = self.propagate(s, segments)
        Gc = ctrl_fr(s)
        R = self.rows_at(s)
        Bm = (R[None] if R.ndim == 2 else R) + self.E[None] @ Gc @ self.Ry[None]
        sign, logabs = np.linalg.slogdet(Bm @ P.X)
        with np.errstate(divide="ignore"):
            out = logabs + np.log(sign) + P.logdet
        if len(lam_c):
            out = out + np.log(s[:, None] - np.asarray(lam_c)[None, :]).sum(axis=1)
        return out

    def zero_order(self, Gc0=None) -> int:
        """The number of eigenvalues at s = 0 (rigid-body modes: a free-free beam 2, a
        free-free string 1, a pinned-free beam 1): the dimension of the kernel of chi's
        matrix R_b(0) X (X the propagated basis at s = 0, in the balanced coordinates,
        rows of R_b D normalized), by its singular values below ZERO_RTOL. For a
        passive plant the eigenvalues on the axis are semisimple, so this is the order
        of the zero of chi at 0 (module docstring). ``Gc0``: with a controller, its
        G_c(0) (finite: no pole at 0), for the closed loop's rows R_b + E G_c(0) R_y.
        Cached per damping scale (open loop)."""
        key = self.alpha
        if Gc0 is None and key in self._zero:
            return self._zero[key]
        s = np.zeros(1, complex)
        P = self.propagate(s)
        R = self.rows_at(s)
        R = R if R.ndim == 2 else R[0]
        if Gc0 is not None:
            R = R + self.E @ np.asarray(Gc0) @ self.Ry
        d = self._balance(s)
        dd = d if self.fast else np.concatenate([d, d])
        Xb = P.X[0] / dd[:, None]                      # the balanced basis (orthonormal)
        RD = R * dd[None, :]
        nrm = np.linalg.norm(RD, axis=1)
        Zn = (RD / np.where(nrm > 0, nrm, 1.0)[:, None]) @ Xb
        sv = np.linalg.svd(Zn, compute_uv=False)
        k = int(np.sum(sv <= ZERO_RTOL))
        if Gc0 is None:
            self._zero[key] = k
        return k


def _product_tree(Phi: np.ndarray):
    """(P, logs) with Phi[:, B-1] ... Phi[:, 1] Phi[:, 0] = exp(logs) P for a stack
    (k, B, n, n) of segment matrices: pairwise products level by level (log2 B
    vectorized steps instead of B), each product divided by its largest entry (logs
    collects the logarithms, so nothing overflows). For one vector no subspace can lose
    its independence; the tree's error bound, eps times the product of the segments'
    norms, is the worst case of the segment-by-segment recursion too (which bounds it
    more tightly when the vector follows the growth). Measured on the general string:
    G and the eigenvalues agree with the recursion to 4e-14 and 2e-16 (relative)."""
    P = Phi
    logs = np.zeros(P.shape[0])
    while P.shape[1] > 1:
        m = P.shape[1] // 2
        Q = _apply(P[:, 1:2 * m:2], P[:, 0:2 * m:2])      # later times earlier
        sc = np.abs(Q).max(axis=(-2, -1))
        sc = np.where(sc > 0, sc, 1.0)
        Q = Q / sc[..., None, None]
        logs = logs + np.log(sc).sum(axis=1)
        P = Q if P.shape[1] == 2 * m else np.concatenate([Q, P[:, 2 * m:]], axis=1)
    return P[:, 0], logs


def exact_plant(cfg: dict, segments: int | None = None) -> ExactPlant:
    """The exact plant of a resolved config."""
    from ..spec.config import build_pde

    return ExactPlant(build_pde(cfg["plant"]), segments=segments)
