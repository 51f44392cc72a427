"""Is a controller positive real, and is it strictly positive real? For any LTI controller.

The controller's feedback part G_c(s) = C_c (sI - A_c)^-1 B_y + D_c (y -> y_c) is

- positive real (PR) when it is analytic in Re s > 0, its poles on the imaginary axis
  are simple with Hermitian positive semidefinite residues, and Phi(jw) = G_c(jw) +
  G_c(jw)^H >= 0 for every other real w;
- strictly positive real (SPR, the paper's definition: G_c(s - eps) is PR for some
  eps > 0) when A_c is Hurwitz, Phi(jw) > 0 for every finite w, and at w = infinity
  either D_c + D_c^T > 0 or, for a strictly proper G_c, the asymptotic condition
  lim w^2 Phi(jw) > 0 (Tao & Ioannou 1988; with C_c B_y symmetric the limit is
  -(C_c A_c B_y + (C_c A_c B_y)^T)).

Phi(jw) can only change sign where it is singular, that is at the zeros of the Popov
function Phi(s) = G_c(s) + G_c(-s)^T on the imaginary axis. Its realization is
A_F = blkdiag(A_c, -A_c^T), B_F = [B_y; C_c^T], C_F = [C_c, -B_y^T], D_F = D_c + D_c^T,
and its finite zeros are found as follows:

- D_F > 0 (a proper G_c): the eigenvalues of H = A_F - B_F D_F^-1 C_F, the Hamiltonian
  matrix of the positive-real lemma (2n x 2n);
- D_F = 0 (strictly proper, the observer-based controllers), C_F B_F = 0 and
  M_2 = C_F A_F B_F well conditioned: Phi has relative degree 2, and its finite zeros
  are the eigenvalues of the zero dynamics F = A_F - B_F M_2^-1 C_F A_F^2 restricted to
  ker [C_F; C_F A_F] ((2n - 2m) x (2n - 2m));
- otherwise (D_F singular but not zero, or M_2 ill conditioned): the finite
  generalized eigenvalues of the Popov pencil [[A_F, B_F], [C_F, D_F]] - s
  blkdiag(I, 0), by QZ.

An eigenvalue counts as imaginary by the condition-number rule that design uses for
Assump:Rc (:func:`phsdesign.numerics.imaginary_axis_test`), applied to the balanced
matrix: unbalanced, the strictly proper Hamiltonian's norm grows like ||A_c||^2 (1e13
for a 320-state beam controller) and the rule would call zeros at 2 % of their
frequency off the axis "imaginary". Between consecutive crossing frequencies the sign
of Phi is constant, so one evaluation per interval decides PR. No LMI is solved:
``control.ispassive`` needs cvxopt and took 236 s on design 1's 80-state controller;
this test takes milliseconds.

A discrete controller (dt > 0) is mapped to continuous time by the Cayley transform
z = (1 + s)/(1 - s), which takes the unit circle to the imaginary axis (z = e^{j theta}
to w = tan(theta / 2)) and keeps PR and SPR. On the unit circle SPR asks
Phi(e^{j theta}) > 0 on all of [0, pi], Nyquist included, so the image must have
D_F > 0.

Cross-check: the smallest eigenvalue of Phi on a dense frequency grid (2000
frequencies, log-spaced over [1e-2 min |pole|, 1e2 max |pole|], and w = 0; for a
discrete controller over [0, pi / dt]), refined near its minimum by a golden-section
search with linear solves. A clearly negative value found there is a witness,
evaluated directly, and overrides the Hamiltonian test (the controller is then not
PR). For a strictly proper continuous G_c, Phi(jw) tends to 0 like -M_2 / w^2, so the
grid works with the weighted (1 + (w / w_ref)^2) Phi(jw), w_ref = sqrt(||M_2|| /
||Phi(0)||) the frequency where Phi rolls off; it is positive on [0, infinity] exactly
when G_c is SPR.

The reported ``margin`` is the grid minimum (with its limit at infinity, D_F or
-M_2 / w_ref^2) relative to the largest value on the grid and at the frequencies of the
controller's poles (|Im lambda|; their angles for a discrete controller), where lightly
damped resonances peak between grid points: 1 for 1/(s + 1). It is > 0 for SPR and
< 0 for not PR; a PR but not SPR controller has a margin of zero or within round-off
of it. The decisions' round-off tolerance (MARGIN_RTOL) is relative to the grid's
largest value only: a sharp resonance's peak would otherwise excuse a real dip of Phi
elsewhere.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from ..controller import Controller
from ..numerics import (
    EPS,
    NOISE_FACTOR,
    AxisTest,
    FrequencyResponse,
    golden_section,
    imaginary_axis_test,
)
from ..threads import blas_threads

#: Frequencies of the cross-check grid.
GRID_POINTS = 2000
#: The grid spans [POLE_SPAN^-1 min |pole|, POLE_SPAN max |pole|].
POLE_SPAN = 100.0
#: A relative margin within this much of 0 counts as zero (round-off of Phi).
MARGIN_RTOL = 1e-9
#: D_F counts as zero below this many times its own round-off level.
ROUNDOFF_FACTOR = 1e3
#: The zero-dynamics route needs cond(M_2) below this; the pencil is used above.
M2_COND_MAX = 1e8
#: Relative tolerance of the residue test at poles on the stability boundary.
RESIDUE_RTOL = 1e-6


@dataclass(frozen=True)
class PassivityResult:
    """The passivity test of the module docstring.

    ``margin``: min over the grid (refined) of lambda_min(weight(w) Phi(jw)) divided by
    max ||weight(w) Phi(jw)||_2 over the grid and the poles' frequencies, the weight
    1 + (w / ``weight_frequency``)^2 for a strictly proper continuous controller, else 1
    (``margin_absolute``: undivided).
    ``worst_frequency`` is where it is reached, in rad/s (inf: in the limit
    w -> infinity; for a discrete controller pi / dt is the Nyquist frequency).
    ``crossings``: frequencies where Phi is singular (imaginary eigenvalues of the
    Hamiltonian). ``reasons``: why a property fails.
    """

    positive_real: bool
    strictly_positive_real: bool
    margin: float
    margin_absolute: float
    worst_frequency: float
    stable: bool
    method: str
    crossings: tuple = ()
    weight_frequency: float | None = None
    asymptotic_min_eig: float | None = None
    noise_ratio: float = float("inf")
    reasons: tuple = ()
    dt: float = 0.0
    ph_epsilon: float | None = None
    grid: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"positive_real": self.positive_real,
                "strictly_positive_real": self.strictly_positive_real,
                "margin": self.margin, "margin_absolute": self.margin_absolute,
                "worst_frequency": self.worst_frequency,
                "worst_at_infinity": bool(np.isinf(self.worst_frequency)),
                "stable": self.stable,
                "method": self.method, "crossing_frequencies": list(self.crossings),
                "weight_frequency": self.weight_frequency,
                "asymptotic_min_eig": self.asymptotic_min_eig,
                "hamiltonian_noise_ratio": self.noise_ratio,
                "noise_factor_required": NOISE_FACTOR,
                "reasons": list(self.reasons), "dt": self.dt,
                "ph_kyp_epsilon": self.ph_epsilon, "grid": dict(self.grid)}


def cayley(A, B, C, D):
    """Continuous image of a discrete system under z = (1 + s)/(1 - s):
    A' = (I + A)^-1 (A - I), B' = sqrt 2 (I + A)^-1 B, C' = sqrt 2 C (I + A)^-1,
    D' = D - C (I + A)^-1 B, so that G'(s) = G((1 + s)/(1 - s)) and G'(inf) = G(-1)."""
    n = A.shape[0]
    M = np.eye(n) + A
    lu = sla.lu_factor(M)
    Ap = sla.lu_solve(lu, A - np.eye(n))
    MiB = sla.lu_solve(lu, B)
    CMi = sla.lu_solve(lu, C.T, trans=1).T
    return Ap, np.sqrt(2.0) * MiB, np.sqrt(2.0) * CMi, D - C @ MiB


def _phi_eigs(G) -> np.ndarray:
    """Eigenvalues (ascending) of G + G^H for a stack of square matrices (k, m, m)."""
    return np.linalg.eigvalsh(G + np.conj(np.swapaxes(G, -1, -2)))


def _popov(A, B, C):
    """A_F, B_F, C_F of the Popov function Phi(s) = G(s) + G(-s)^T (without D_F)."""
    n = A.shape[0]
    Z = np.zeros((n, n))
    return np.block([[A, Z], [Z, -A.T]]), np.vstack([B, C.T]), np.hstack([C, -B.T])


def _zero_dynamics(A, B, C, M2):
    """Finite zeros of a strictly proper Phi with C_F B_F = 0 and M_2 = C_F A_F B_F
    invertible: F = A_F - B_F M_2^-1 C_F A_F^2 on ker [C_F; C_F A_F], in an orthonormal
    basis ((2n - 2m) x (2n - 2m))."""
    AF, BF, CF = _popov(A, B, C)
    CFA = CF @ AF
    V = sla.null_space(np.vstack([CF, CFA]))
    AV = AF @ V
    FV = AV - BF @ np.linalg.solve(M2, CFA @ AV)
    return V.T @ FV


def _pencil_test(A, B, C, D, top: float) -> AxisTest:
    """Finite zeros of Phi as the finite generalized eigenvalues of the Popov pencil,
    with the imaginary-axis rule on the generalized eigenvalue condition numbers.
    Eigenvalues larger than 1e6 top are taken as infinite."""
    n = B.shape[0]
    AF, BF, CF = _popov(A, B, C)
    M = np.block([[AF, BF], [CF, D + D.T]])
    M = sla.matrix_balance(M, permute=False)[0] if n else M
    Nm = np.zeros_like(M)
    Nm[:2 * n, :2 * n] = np.eye(2 * n)
    (al, be), vl, vr = sla.eig(M, Nm, left=True, right=True, homogeneous_eigvals=True)
    nM = float(np.linalg.norm(M))
    fin = np.abs(be) > 1e-12 * np.abs(al)
    lam = np.full(al.shape, np.inf, complex)
    lam[fin] = al[fin] / be[fin]
    fin &= np.abs(lam) <= 1e6 * max(top, 1.0)
    lam, vl, vr = lam[fin], vl[:, fin], vr[:, fin]
    num = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    den = np.abs(np.sum(vl.conj() * (Nm @ vr), axis=0))
    kappa = np.where(den > 0, num / np.maximum(den, 1e-300), np.inf)
    ratio = np.abs(lam.real) / (EPS * (nM + np.abs(lam)) * kappa)
    return AxisTest(eigenvalues=lam, ratio=ratio, norm=nM, noise_factor=NOISE_FACTOR)


def _at_infinity(A, B, C, D, ev, dt, zero_tol, reasons):
    """Phi at w = infinity of the continuous image (z = -1 for a discrete controller):
    "ok" (strict: D + D^T > 0, or the asymptotic condition), "zero" (>= 0 but not
    strict), "negative" (not PR), and the axis test whose imaginary eigenvalues are the
    crossing frequencies (None when the realization has no states). Returns
    (class, test, M2, method)."""
    n = A.shape[0]
    R0 = D + D.T
    r0 = np.linalg.eigvalsh(0.5 * (R0 + R0.T))
    where = "at w = infinity" if dt == 0 else "at the Nyquist frequency (z = -1)"
    top = float(np.abs(ev).max()) if n else 1.0
    if r0.min() < -zero_tol:
        reasons.append(f"D + D^T is not >= 0: Phi < 0 {where}")
        return "negative", None, None, "asymptotics"
    if r0.min() > zero_tol:
        if n == 0:
            return "ok", None, None, "static gain"
        AF, BF, CF = _popov(A, B, C)
        H = AF - BF @ np.linalg.solve(R0, CF)
        return "ok", imaginary_axis_test(H, balance=True, vectors=True), None, \
            "hamiltonian (positive-real lemma)"
    if np.abs(R0).max() > zero_tol:
        reasons.append(f"D + D^T is singular {where}: not strict")
        t = _pencil_test(A, B, C, D, top) if n else None
        return "zero", t, None, "popov pencil"
    # strictly proper at infinity
    if n == 0:
        return "zero", None, None, "static gain"
    strict_class = "ok"
    if dt > 0:
        reasons.append("Phi(-1) = 0: not strict at the Nyquist frequency")
        strict_class = "zero"
    nB, nC = float(np.linalg.norm(B)), float(np.linalg.norm(C))
    X1 = C @ B - (C @ B).T
    if np.linalg.norm(X1) > 1e-8 * nC * nB:
        reasons.append("C_c B_y is not symmetric: Phi(jw) ~ -j (C B - (C B)^T) / w has a "
                       f"negative eigenvalue {where}")
        return "negative", None, None, "asymptotics"
    AF, BF, CF = _popov(A, B, C)
    M2 = CF @ AF @ BF
    a2 = np.linalg.eigvalsh(-0.5 * (M2 + M2.T))
    big = max(float(np.abs(a2).max()), 1e-300)
    if a2.min() < -1e-10 * big:
        reasons.append(f"lim w^2 Phi(jw) is not >= 0: Phi < 0 {where}")
        return "negative", None, M2, "asymptotics"
    if a2.min() <= 1e-10 * big:
        reasons.append("the asymptotic condition lim w^2 Phi(jw) > 0 fails")
        return "zero", _pencil_test(A, B, C, D, top), M2, "popov pencil"
    if np.linalg.cond(M2) < M2_COND_MAX:
        t = imaginary_axis_test(_zero_dynamics(A, B, C, M2), balance=True, vectors=True)
        return strict_class, t, M2, "zero dynamics (strictly proper)"
    return strict_class, _pencil_test(A, B, C, D, top), M2, "popov pencil"


def _residues_ok(A, B, C, lam, V, boundary, reasons) -> bool:
    """PR at poles on the imaginary axis: each simple, with a Hermitian positive
    semidefinite residue (C v)(w^H B) / (w^H v)."""
    W = np.linalg.inv(V)  # rows: left eigenvectors with W V = I
    for i in np.flatnonzero(boundary):
        if np.sum(np.abs(lam - lam[i]) <= 1e-8 * max(abs(lam[i]), 1.0)) > 1:
            reasons.append(f"a repeated pole on the imaginary axis at {lam[i]:.4g}: "
                           "not certified PR")
            return False
        K = np.outer(C @ V[:, i], W[i] @ B)
        nK = max(float(np.abs(K).max()), 1e-300)
        herm = np.abs(K - K.conj().T).max() <= RESIDUE_RTOL * nK
        psd = np.linalg.eigvalsh(0.5 * (K + K.conj().T))[0] >= -RESIDUE_RTOL * nK
        if not (herm and psd):
            reasons.append(f"the residue at the imaginary-axis pole {lam[i]:.4g} is not "
                           "Hermitian positive semidefinite: not PR")
            return False
    return True


def _off_poles(pts, poles) -> np.ndarray:
    """Which evaluation points lie off the ``poles`` (those on the stability boundary),
    by more than 1e-6 of their own magnitude (or of 1)."""
    if poles.size == 0:
        return np.ones(pts.shape, bool)
    return np.min(np.abs(pts[:, None] - poles[None, :]), axis=1) > \
        1e-6 * np.maximum(np.abs(pts), 1.0)


def passivity(ctrl: Controller, grid_points: int = GRID_POINTS) -> PassivityResult:
    """The passivity test of the module docstring for ``ctrl`` (continuous or discrete).

    Runs with one BLAS thread below :data:`phsdesign.threads.SINGLE_THREAD_BELOW`
    (the Hamiltonian has 2n rows).
    """
    with blas_threads(2 * ctrl.n), np.errstate(all="ignore"):
        return _passivity(ctrl, grid_points)


def _passivity(ctrl: Controller, grid_points: int) -> PassivityResult:
    A, B, C, D = ctrl.Ac, ctrl.By, ctrl.Cc, ctrl.Dc
    n, dt = ctrl.n, ctrl.dt
    reasons: list[str] = []
    ph_eps = None
    if ctrl.ph is not None:
        ph = ctrl.ph
        QRQ2 = 2.0 * ph.Qc @ ph.Rc @ ph.Qc
        try:
            ph_eps = float(sla.eigh(0.5 * (QRQ2 + QRQ2.T), ph.Qc, eigvals_only=True)[0])
        except np.linalg.LinAlgError:
            ph_eps = None

    # ---- poles, and the continuous image (Cayley for a discrete controller)
    if n:
        lam, V = np.linalg.eig(A)
    else:
        lam, V = np.zeros(0, complex), np.zeros((0, 0))
    noise = 100.0 * EPS * float(np.linalg.norm(A))
    if dt > 0:
        dist = np.abs(lam) - 1.0
        image = cayley(A, B, C, D) if n and np.abs(lam + 1.0).min() > 1e-10 else None
    else:
        dist = lam.real
        image = (A, B, C, D)
    unstable = bool(n and dist.max() > noise)
    boundary = np.abs(dist) <= noise
    stable = bool(not unstable and not boundary.any())
    if unstable:
        reasons.append("poles outside the stability region (not PR)")
    elif boundary.any():
        reasons.append("poles on the stability boundary: not strict")

    # ---- Phi at infinity (Nyquist) and the axis test of its finite zeros
    at_inf, test, M2, method = "zero", None, None, "frequency grid"
    if image is None:
        reasons.append("a pole at z = -1 (the Nyquist frequency): not strict")
    else:
        Ai, Bi, Ci, Di = image
        # D_F's own round-off level: exact for a continuous D, eps-sized terms of the
        # Cayley transform otherwise
        lvl = float(np.abs(Di).max(initial=0.0))
        if dt > 0:
            lvl += float(np.linalg.norm(C)) * float(np.linalg.norm(Bi)) / np.sqrt(2.0)
        zero_tol = ROUNDOFF_FACTOR * EPS * lvl
        ev_i = (lam - 1.0) / (lam + 1.0) if (dt > 0 and n) else lam
        at_inf, test, M2, method = _at_infinity(Ai, Bi, Ci, Di, ev_i, dt, zero_tol, reasons)

    # ---- the frequency grid, on the controller itself (not on its image)
    mags = np.abs(lam[np.abs(lam) > 0])
    if dt > 0:
        theta = np.unique(np.r_[np.linspace(0.0, np.pi, grid_points),
                                np.geomspace(1e-6, np.pi, grid_points // 4)])
        pts, freq = np.exp(1j * theta), theta / dt
    else:
        lo = mags.min() / POLE_SPAN if mags.size else 1e-3
        hi = mags.max() * POLE_SPAN if mags.size else 1e3
        freq = np.r_[0.0, np.geomspace(lo, hi, grid_points - 1)]
        pts = 1j * freq
    if n and boundary.any():  # no grid point on a pole
        keep = _off_poles(pts, lam[boundary])
        pts, freq = pts[keep], freq[keep]
        if dt > 0:
            theta = theta[keep]
    probe = pts[np.linspace(0, len(pts) - 1, 5).astype(int)]
    # the grid is a search: the modal form to 1e-6, every value that decides is
    # re-evaluated by a linear solve (the minimum, its refinement, the interval signs)
    resp = FrequencyResponse(A, B, C, D, probe, lam=lam if n else None, V=V if n else None,
                             rtol=1e-6)

    def direct(s):
        try:
            return resp.direct(s)
        except np.linalg.LinAlgError:
            return np.full((ctrl.m, ctrl.m), np.nan, complex)

    w_ref = None
    if dt == 0 and M2 is not None:  # strictly proper: weight by the roll-off frequency
        phi0 = np.abs(_phi_eigs(direct(0.0)[None])).max()
        w_ref = float(np.sqrt(np.linalg.norm(M2, 2) / phi0)) if np.isfinite(phi0) and \
            phi0 > 0 else (float(mags.max()) if mags.size else 1.0)

    def weight(w):
        return 1.0 + (w / w_ref) ** 2 if w_ref else 1.0

    E = _phi_eigs(resp(pts)) * np.atleast_1d(weight(freq))[:, None]
    ok = np.all(np.isfinite(E), axis=1)
    E, freq_g = E[ok], freq[ok]
    lmin = E[:, 0]
    # the decisions' round-off scale: the grid's largest value (a resonance's peak,
    # however high, must not excuse a dip elsewhere)
    norm = float(np.abs(E).max()) if E.size else 0.0
    scale = norm  # the reported margin's: also at the poles' frequencies, where lightly
    # damped resonances peak between grid points (design 1: 3.5x the grid's largest)
    if n and E.size:
        if dt > 0:
            th = np.abs(np.angle(lam))
            ppts, pfreq = np.exp(1j * th), th / dt
        else:
            pfreq = np.abs(lam.imag)
            ppts = 1j * pfreq
        far = _off_poles(ppts, lam[boundary])  # as the grid: not on a boundary pole
        if far.any():
            Ep = _phi_eigs(resp(ppts[far])) * np.atleast_1d(weight(pfreq[far]))[:, None]
            Ep = Ep[np.all(np.isfinite(Ep), axis=1)]
            scale = max(scale, float(np.abs(Ep).max(initial=0.0)))
    k = int(np.argmin(lmin)) if lmin.size else 0
    worst = float(freq_g[k]) if lmin.size else float("nan")
    margin = 0.0
    if lmin.size:  # the grid's minimum, evaluated directly
        s_k = np.exp(1j * worst * dt) if dt > 0 else 1j * worst
        margin = float(_phi_eigs(direct(s_k)[None])[0, 0]) * weight(worst)
        if not np.isfinite(margin):
            margin = float(lmin[k])
    if lmin.size and 0 < k < len(freq_g) - 1 and freq_g[k - 1] > 0:  # refine
        if dt > 0:
            f = lambda t: float(_phi_eigs(direct(np.exp(1j * t))[None])[0, 0])  # noqa: E731
            bounds, back = (freq_g[k - 1] * dt, freq_g[k + 1] * dt), (lambda t: t / dt)
        else:
            def f(lw):
                w = np.exp(lw)
                return float(_phi_eigs(direct(1j * w)[None])[0, 0]) * weight(w)
            bounds, back = (np.log(freq_g[k - 1]), np.log(freq_g[k + 1])), np.exp
        x_best, f_best = golden_section(f, *bounds)
        if np.isfinite(f_best) and f_best < margin:
            margin, worst = float(f_best), float(back(x_best))
    if dt == 0 and ctrl.m and image is not None:  # the limit w -> infinity
        if M2 is not None and w_ref:
            lim = float(np.linalg.eigvalsh(-0.5 * (M2 + M2.T))[0]) / w_ref**2
        else:
            lim = float(np.linalg.eigvalsh(D + D.T)[0])
        if lim < margin:
            margin, worst = lim, float("inf")
    rel = margin / norm if norm > 0 else 0.0
    witness = rel < -MARGIN_RTOL  # a negative value of Phi, evaluated directly

    # ---- crossings: imaginary zeros of Phi
    crossings: list[float] = []
    ratio = float("inf")
    if test is not None and test.eigenvalues.size:
        ratio = test.min_ratio
        w_im = np.sort(np.abs(test.eigenvalues[test.imaginary].imag))
        for v in w_im:
            if not (crossings and abs(v - crossings[-1]) <= 1e-7 * max(v, 1.0)):
                crossings.append(float(v))
        if dt > 0:  # back from the image w' to the circle: theta = 2 arctan w'
            crossings = [float(2.0 * np.arctan(w) / dt) for w in crossings]
        if crossings:
            reasons.append("Phi is singular at w = "
                           + ", ".join(f"{w:.6g}" for w in crossings[:20]) + " rad/s"
                           + (f" and {len(crossings) - 20} more" if len(crossings) > 20
                              else ""))

    # ---- decide
    if unstable or at_inf == "negative":
        positive_real = False
    elif witness:
        positive_real = False
        reasons.append(f"Phi < 0 at {worst:.6g} rad/s (relative {rel:.3g}, evaluated "
                       "directly)")
    elif boundary.any():
        cont = image if image is not None else (A, B, C, D)
        li, Vi = np.linalg.eig(cont[0]) if n else (lam, V)
        bi = np.abs(li.real) <= 100.0 * EPS * float(np.linalg.norm(cont[0]))
        positive_real = _residues_ok(cont[0], cont[1], cont[2], li, Vi, bi, reasons)
    elif test is not None:
        edges = [0.0, *crossings, np.pi / dt if dt > 0 else np.inf]
        signs = []
        for a, b in itertools.pairwise(edges):
            if np.isfinite(b) and b <= a * (1 + 1e-9):
                continue  # a crossing at w = 0
            if not np.isfinite(b):
                w = 2.0 * a if a > 0 else (float(freq_g[int(np.argmax(np.abs(lmin)))])
                                           if lmin.size else 1.0)
            else:
                w = 0.5 * b if a == 0 else float(np.sqrt(a * b))
            s_ = np.exp(1j * w * dt) if dt > 0 else 1j * w
            val = float(_phi_eigs(direct(s_)[None])[0, 0]) * weight(w)
            signs.append(val / norm if norm > 0 else 0.0)
        positive_real = all(v >= -MARGIN_RTOL for v in signs if np.isfinite(v))
    else:
        positive_real = bool(rel >= -MARGIN_RTOL)
    if not positive_real:
        strict = False
    elif test is not None:
        strict = bool(stable and at_inf == "ok" and not crossings and rel > -MARGIN_RTOL)
    else:
        strict = bool(stable and at_inf == "ok" and rel > MARGIN_RTOL)
    if strict and rel <= MARGIN_RTOL:
        reasons.append(f"SPR by the {method}; the grid margin {rel:.3g} is at round-off")
    return PassivityResult(
        positive_real=bool(positive_real), strictly_positive_real=strict,
        margin=float(margin / scale) if scale > 0 else 0.0,
        margin_absolute=float(margin), worst_frequency=worst, stable=stable, method=method,
        crossings=tuple(crossings), weight_frequency=w_ref,
        asymptotic_min_eig=None if M2 is None else
        float(np.linalg.eigvalsh(-0.5 * (M2 + M2.T))[0]),
        noise_ratio=ratio, reasons=tuple(reasons), dt=dt, ph_epsilon=ph_eps,
        grid={"points": len(freq_g), "modal": bool(resp.modal),
              "f_min": float(freq_g[0]) if freq_g.size else None,
              "f_max": float(freq_g[-1]) if freq_g.size else None, "max_norm": norm,
              "margin_scale": scale})
