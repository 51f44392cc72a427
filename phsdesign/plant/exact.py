"""The plant itself, not a discretization: exact transfer matrices and characteristic
functions of the PDE of the paper's eq. (Sys:Plant) at complex frequencies s.

In the Laplace domain, with the co-energy e = L z, the PDE s z = P1 (L z)' + (P0 - G0) L z
is the linear ODE on [a, b]

    e'(zeta) = M(s, zeta) e(zeta),   M = P1^-1 (s L_eff(s)^-1 - (P0 - G0_eff)).

Structural damping (:mod:`phsdesign.plant.damping`) enters exactly: Kelvin-Voigt on a
strain s multiplies its stiffness, L_s -> L_s (1 + tau s) (the stress is
L_s (z_s + tau z_s')); viscous damping c on a momentum p adds c to G0_pp.

Boundary conditions are those of the discretization (:func:`~phsdesign.plant.
discretize.discretize`): at zeta = a the momentum co-energies vanish (clamped); at
zeta = b the strain co-energy (the effort) of each port is its input u, the other
strain efforts vanish (free), and the output of the port paired with the momentum p is
y = P1[s, p] e_p(b), so that dH/dt = [1/2 e^T P1 e]_a^b - int e^T G0 e = y^T u - ...

Solutions with the left boundary condition are e(zeta) = Phi(zeta, a) S c, with S the
columns of the identity that select the strains. Phi grows like exp(kappa (b - a)),
kappa the largest real part of the eigenvalues of M (evanescent waves of the beam, or
damping); at high frequency one expm over the domain reaches cond ~ 1e21 for the beam.
So the domain is split into segments on which exp(kappa h) stays small (growth at most
``GROWTH`` per segment) and the solution subspace is re-orthonormalized after each one
(Godunov's method; Conte's orthonormalization):

    Phi_k X_{k-1} = X_k R_k  (QR),   X_0 = S,   so   Phi(b, a) S = X_K R_K ... R_1.

Every quantity is then formed from the orthonormal X_K, and the growth sits in the
triangular factors, kept as logarithms:

    G(s) = R_y X_K (R_b X_K)^-1 E                                      (transfer matrix)
    chi(s) = det(R_b Phi(b, a) S) = det(R_b X_K) prod_k det R_k        (entire in s)

with R_b the rows of the strain efforts, E the columns placing the inputs, R_y the
output rows. The zeros of chi are the eigenvalues of the PDE (open loop). With a
controller u = -G_c(s) y (G_c = C_c (sI - A_c)^-1 B_y + D_c), the closed-loop boundary
condition is (R_b + E G_c R_y) e(b) = 0 and

    chi_cl(s) = det(sI - A_c) det((R_b + E G_c(s) R_y) X_K) prod_k det R_k

is entire (the adjugate of sI - A_c is polynomial): its zeros are the closed-loop poles
of the PDE with the controller. Functions return log chi (complex; the phase is the sum
of the factors' phases, continuous up to multiples of 2 pi).

Coefficients that vary along zeta use the fourth-order Magnus method on K segments,
Phi_k = expm(h/2 (A1 + A2) + sqrt(3)/12 h^2 [A2, A1]) with A1, A2 = M at the two Gauss
points of the segment. It is symmetric, so its error expands in even powers (h^4, h^6)
and one Richardson step R_K = (16 G_2K - G_K) / 15 removes the h^4 term. ``transfer``
reports |R_K - R_K/2| plus a round-off term as the error estimate of R_K (in the
asymptotic range it exceeds the true error) and doubles K until it meets the tolerance.
Eigenvalues (:func:`phsdesign.analysis.exact.plant_spectrum`) are extrapolated the same
way from K and 2K, with |l_2K - l_K| / 15 (the error of l_2K) as the estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import ConfigError
from ..numerics import expm_2x2
from ..numerics import expm_stack as expm
from .models import PortHamiltonianPDE

EPS = np.finfo(float).eps
#: Cap of the Magnus segments (varying coefficients): a band of about 2e4 wavelengths.
MAX_SEGMENTS = 20_000
#: 2^4: the Magnus step is of order 4 with an even error expansion (h^4, h^6, ...).
RICHARDSON = 16.0
#: Largest growth exp(kappa h) allowed on one segment (cond(Phi_k) <= GROWTH^2).
GROWTH = np.e**2
#: Matrix entries per batched expm of the Magnus steps (frequencies x segments x n x n):
#: about 16 MB of complex numbers.
MAGNUS_BLOCK_ENTRIES = 1_000_000
#: Points at which :meth:`ExactPlant.phase_rate` evaluates eigenvalues on long inputs.
_RATE_POINTS = 64
#: Sample points on [a, b] at which coefficients are tested for being constant.
_SAMPLES = 101


@dataclass(frozen=True)
class Propagation:
    """The orthonormal basis X_K (k, n, n_s) of the solutions at zeta = b and
    sum_k log det R_k (k,), one per frequency."""

    X: np.ndarray
    logdet: np.ndarray


class ExactPlant:
    """The PDE ``pde`` in the frequency domain (module docstring).

    Parameters
    ----------
    pde : PortHamiltonianPDE
    segments : int, optional
        Segments of the Magnus method for varying coefficients (the coarse level of the
        Richardson pair; default 16). Constant coefficients need none: each segment's
        expm is exact and the count only keeps the growth per segment below GROWTH.
    """

    def __init__(self, pde: PortHamiltonianPDE, segments: int | None = None):
        self.pde = pde
        self.alpha = 1.0  # scale of all damping (G0, Kelvin-Voigt, viscous): scaled()
        self.split = 1    # constant coefficients: segments per growth segment: split()
        n = pde.n
        strains = [i for i, k in enumerate(pde.kinds) if k == "strain"]
        self.strains = strains
        self.n, self.ns, self.m = n, len(strains), len(pde.ports)
        if 2 * self.ns != n:
            raise ConfigError("plant", "as many strains as momenta", f"{self.ns} of {n}")
        self.S = np.eye(n)[:, strains]                 # X_0
        self.Rb = np.eye(n)[strains, :]                # strain efforts at b
        pair = dict(pde.pairs)
        self.E = np.zeros((self.ns, self.m))
        self.Ry = np.zeros((self.m, n))
        for j, qi in enumerate(pde.ports.values()):
            self.E[strains.index(qi), j] = 1.0
            p = pair[qi]
            self.Ry[j, p] = pde.P1[qi, p]
        self.P1inv = np.linalg.inv(pde.P1)
        a, b = pde.domain
        self.a, self.b, self.length = float(a), float(b), float(b) - float(a)
        damp = pde.damping or {}
        self._kv = dict(damp.get("kelvin_voigt") or {})
        self._visc = dict(damp.get("viscous") or {})
        zs = np.linspace(self.a, self.b, _SAMPLES)
        lin, tau, c = self._coefficients(zs)
        self.constant = bool(np.all(np.ptp(lin, axis=0) <= 1e-14 * np.abs(lin).max(axis=0))
                             and np.all(np.ptp(tau, axis=0) <= 1e-14 * (np.abs(tau).max() + 1e-300))
                             and np.all(np.ptp(c, axis=0) <= 1e-14 * (np.abs(c).max() + 1e-300)))
        self.segments = int(segments or 16)
        self.taus = tau.max(axis=0)
        self.lossless = not (np.any(tau) or np.any(c) or np.any(pde.G0))
        #: Segment steps done (points x segments), shared with the scaled() and
        #: with_split() copies: the work that :func:`phsdesign.analysis.
        #: pde_spectrum.estimate_seconds` predicts, reported beside it.
        self.work = [0]

    # -------------------------------------------------------------- coefficients
    def _coefficients(self, zeta):
        """1/L_i(zeta), the Kelvin-Voigt times tau_i(zeta) and viscous c_i(zeta),
        each (len(zeta), n)."""
        zeta = np.atleast_1d(np.asarray(zeta, float))
        n = self.n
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
    def _segment_count(self, Ms: np.ndarray) -> np.ndarray:
        """Segments per frequency so that exp(kappa h) <= GROWTH on each."""
        kappa = np.abs(np.linalg.eigvals(Ms).real).max(axis=-1)
        return np.maximum(1, np.ceil(kappa * self.length / np.log(GROWTH))).astype(int)

    def propagate(self, s, segments: int | None = None) -> Propagation:
        """X_K and sum log det R_k at the points ``s`` (module docstring)."""
        s = np.atleast_1d(np.asarray(s, complex))
        k = s.size
        X = np.broadcast_to(self.S.astype(complex), (k, self.n, self.ns)).copy()
        logdet = np.zeros(k, complex)
        d = self._balance(s)
        bal = d[None, :] / d[:, None]
        if self.constant:
            Ms = self.M(s, [0.5 * (self.a + self.b)])[:, 0]
            K = self._segment_count(Ms) * self.split
            self.work[0] += int(K.sum())
            Phi = expm(Ms * bal * (self.length / K)[:, None, None])
            for j in range(int(K.max())):
                act = j < K
                Y = _apply(Phi[act], X[act]) if not act.all() else _apply(Phi, X)
                X[act], logdet[act] = self._qr_step(Y, logdet[act])
            return self._unbalance(X, logdet, d)
        K0 = int(segments) if segments else self.base_segments(s)
        self.work[0] += k * K0
        h = self.length / K0
        g = np.sqrt(3.0) / 6.0
        # the coefficients at every Gauss point at once, then the fourth-order Magnus
        # steps (two Gauss points per segment) and their exponentials in blocks of
        # segments, one batched expm per block: vectorized over frequencies and segments
        j = np.arange(K0)
        zg = np.column_stack([self.a + (j + 0.5 - g) * h, self.a + (j + 0.5 + g) * h]).ravel()
        lin, tau, c = self._coefficients(zg)
        block = max(1, int(MAGNUS_BLOCK_ENTRIES // max(k * self.n * self.n, 1)))
        for j0 in range(0, K0, block):
            j1 = min(K0, j0 + block)
            sl = slice(2 * j0, 2 * j1)
            A = self._M_from(s, lin[sl], tau[sl], c[sl]) * bal  # (k, 2B, n, n)
            A1, A2 = A[:, 0::2], A[:, 1::2]
            Om = 0.5 * h * (A1 + A2) + (np.sqrt(3.0) / 12.0) * h * h * (
                _apply(A2, A1) - _apply(A1, A2))
            Phi = expm_2x2(Om) if self.n == 2 else expm(Om)
            if self.ns == 1:
                # one column: no subspace to keep independent, so the block's product
                # is formed first (a scaled product tree) and applied once
                Pb, logs = _product_tree(Phi)
                X, logdet = self._qr_step(_apply(Pb, X), logdet + logs)
                continue
            Phi = np.ascontiguousarray(Phi.transpose(1, 0, 2, 3))  # (segment, k, n, n)
            for b in range(j1 - j0):
                X, logdet = self._qr_step(_apply(Phi[b], X), logdet)
        return self._unbalance(X, logdet, d)

    def _balance(self, s) -> np.ndarray:
        """The diagonal d of a similarity D (powers of 2: exact) that balances M at the
        call's largest |s| (LAPACK's balancing of |M| at the domain's middle): the
        beam's M h has a 1-norm of 180 at a spectral radius of 1 (units), which cost
        its exponentials 6 squarings. The steps then propagate e~ = D^-1 e with
        D^-1 M D = M * d_j / d_i (:meth:`_unbalance` goes back); the same in exact
        arithmetic."""
        top = s[np.argmax(np.abs(s))] if s.size else 1j
        Mt = np.abs(self.M(np.array([top]), [0.5 * (self.a + self.b)])[0, 0])
        if not np.all(np.isfinite(Mt)):
            return np.ones(self.n)
        return np.asarray(sla.matrix_balance(Mt + 1e-300 * np.eye(self.n), permute=False,
                                             separate=True)[1][0], float)

    def _unbalance(self, X, logdet, d) -> Propagation:
        """Back from e~ = D^-1 e: the propagated basis of D^-1 Phi S diag(d_strains) is
        X~ prod R; so Phi S = (D X~) prod R / diag(d_strains): rows scaled by d, and
        sum log d over the strains taken off the log-determinant."""
        return Propagation(X * d[None, :, None],
                           logdet - float(np.log(d[self.strains]).sum()))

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
        """Y = Q R with orthonormal Q; logdet + log det R. One or two columns (every
        shipped model) by Gram-Schmidt with a second projection ("twice is enough"),
        elementwise over the stack; more by LAPACK's QR. det R's phase depends on the
        factorization's convention, not chi = det(R_b X_K) prod det R_k."""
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
            Q = np.stack([q1, y2 / r2[:, None]], axis=-1)
            return Q, logdet + np.log(r1) + np.log(r2)
        Q, R = np.linalg.qr(Y)
        d = np.diagonal(R, axis1=-2, axis2=-1)
        return Q, logdet + np.log(d).sum(axis=-1)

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
        zs = [0.5 * (self.a + self.b)] if self.constant else np.linspace(self.a, self.b, 9)
        mu = np.abs(np.linalg.eigvals(self.M(s, zs))).sum(axis=-1).max(axis=-1)
        return self.length * mu / np.maximum(np.abs(s), 1e-3 * np.abs(s).max() + 1e-300)

    # -------------------------------------------------------------- plant functions
    def _transfer_at(self, s, segments=None) -> np.ndarray:
        P = self.propagate(s, segments)
        Z = self.Rb @ P.X                                  # (k, ns, ns)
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
        K_each = self.segments_each(s)
        level = np.ceil(np.log2(np.maximum(K_each, 1) / self.segments)).clip(0)
        groups = np.unique(level)
        if groups.size > 1:
            G = np.zeros((s.size, self.m, self.m), complex)
            est = np.zeros(s.size)
            for lv in groups:
                idx = np.flatnonzero(level == lv)
                G[idx], est[idx] = self._transfer_richardson(
                    s[idx], int(min(self.segments * 2**int(lv), MAX_SEGMENTS)), rtol,
                    max_segments)
            return G, est
        return self._transfer_richardson(s, int(K_each.max()), rtol, max_segments)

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
        sign, logabs = np.linalg.slogdet(self.Rb @ P.X)
        with np.errstate(divide="ignore"):
            return logabs + np.log(sign) + P.logdet

    def char_normalized(self, s, segments=None) -> np.ndarray:
        """chi(s) / prod_k |det R_k| = det(R_b X_K) exp(i sum_k arg det R_k): chi with
        its growth removed (|value| <= 1), continuous in s, with the zeros of chi. On
        the imaginary axis of a lossless plant it is real
        (:func:`phsdesign.analysis.exact.axis_roots`)."""
        P = self.propagate(s, segments)
        return np.linalg.det(self.Rb @ P.X) * np.exp(1j * P.logdet.imag)

    def log_char_closed(self, s, ctrl_fr, lam_c, segments=None) -> np.ndarray:
        """log chi_cl(s) with a controller (``ctrl_fr``: its frequency response
        G_c(s) of shape (k, m, m); ``lam_c``: the eigenvalues of A_c)."""
        s = np.atleast_1d(np.asarray(s, complex))
        P = self.propagate(s, segments)
        Gc = ctrl_fr(s)
        Bm = self.Rb[None] + self.E[None] @ Gc @ self.Ry[None]
        sign, logabs = np.linalg.slogdet(Bm @ P.X)
        with np.errstate(divide="ignore"):
            out = logabs + np.log(sign) + P.logdet
        if len(lam_c):
            out = out + np.log(s[:, None] - np.asarray(lam_c)[None, :]).sum(axis=1)
        return out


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


def _apply(P: np.ndarray, X: np.ndarray) -> np.ndarray:
    """P @ X for stacks of small matrices (..., n, n) @ (..., n, m). For n <= 2 as n
    broadcast products (5x faster than numpy's batched matmul at 1000 matrices);
    otherwise matmul, which wins from n = 4."""
    n = P.shape[-1]
    if n > 2:
        return P @ X
    Y = P[..., :, 0, None] * X[..., None, 0, :]
    for j in range(1, n):
        Y = Y + P[..., :, j, None] * X[..., None, j, :]
    return Y


def exact_plant(cfg: dict, segments: int | None = None) -> ExactPlant:
    """The exact plant of a resolved config."""
    from ..spec.config import build_pde

    return ExactPlant(build_pde(cfg["plant"]), segments=segments)
