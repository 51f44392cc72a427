"""Independent reference eigenfrequencies of uniform Timoshenko beams and strings.

A test-support module (not a test file). It deliberately imports nothing from
``phsdesign``: everything here is derived from the displacement form of the PDEs,
so it can be used to check the port-Hamiltonian discretization and the exact
transfer-matrix code without sharing any of their assumptions.

Timoshenko beam (constant coefficients)::

    rho   w_tt   = (T (w_z - phi))_z            Q = T (w_z - phi)   shear force
    I_rho phi_tt = (EI phi_z)_z + T (w_z - phi) M = EI phi_z        bending moment

``T = kGA`` [N], ``rho`` [kg/m], ``EI`` [N m^2], ``I_rho`` [kg m], length ``L`` [m].
``T = inf`` gives the Rayleigh beam, and ``T = inf, I_rho = 0`` the Euler-Bernoulli beam.

End conditions (``left`` at z = 0, ``right`` at z = L, independently)::

    'clamped'  w = 0, phi = 0          'free'     Q = 0, M = 0
    'pinned'   w = 0, M = 0            'sliding'  phi = 0, Q = 0
    {'mass': m, 'inertia': J}          rigid body at the end (either key may be left out)
    {'inertia': J, 'w': 0}             hub: w held, rotation carries inertia J
    {'mass': m, 'phi': 0}              rotation held, translation carries mass m

A body at z = L obeys  m w_tt(L) = -Q(L),  J phi_tt(L) = -M(L);  at z = 0
m w_tt(0) = +Q(0),  J phi_tt(0) = +M(0)  (the force the beam exerts on the body is
minus the section force on the outward face).

String ``rho w_tt = (T w_z)_z`` with ends 'fixed', 'free' or {'mass': m}
(m w_tt(L) = -T w_z(L), m w_tt(0) = +T w_z(0)).

Method (Timoshenko): for a trial w, phi ~ exp(s z + i omega t) the dispersion relation
in sigma = s^2 is

    EI sigma^2 + omega^2 (I_rho + rho EI / T) sigma + rho omega^2 (I_rho omega^2 / T - 1) = 0,

whose discriminant is always positive. One root sigma_2 < 0 (propagating, always);
the other sigma_1 is > 0 (evanescent) below the cut-off omega_c = sqrt(T / I_rho),
0 exactly at it and < 0 (propagating) above. For each root the pair of solutions is
written with the entire functions ch = cosh(sqrt(sigma) z), sh = sinh(sqrt(sigma) z)
/ sqrt(sigma) (cos / sin for sigma < 0, 1 / z at sigma = 0)::

    C : w = ch,        phi = (sigma + a) sh,   Q = -rho omega^2 sh,  M = EI (sigma + a) ch
    S : w = sigma sh,  phi = (sigma + a) ch,   Q = -rho omega^2 ch,  M = EI (sigma + a) sigma sh

with a = rho omega^2 / T, so nothing is singular at the cut-off (there C -> (1, a z),
S -> (0, a)) and Q is formed without the cancellation in T (w_z - phi). When the
evanescent branch has kappa L > 2 the pair (C, S) is replaced by exp(-kappa z) and
exp(-kappa (L - z)), which never grow; this change of basis has a positive
determinant (kappa e^{kappa L} / 2), so the sign of the 4x4 boundary determinant is
continuous in omega across the switch. Rows and columns are then scaled by positive
factors. The basis is never degenerate for omega > 0 (sigma_1 != sigma_2 and
sigma != -a), so the determinant vanishes exactly at the eigenfrequencies; it is
real and changes sign at every simple root. Roots are bracketed on a grid uniform
in the total phase  Theta = L (k_2 + k_1)  (k_1 = sqrt(max(-sigma_1, 0))), with
``points_per_pi`` points per pi (default 64), local minima of |det| without a sign
change are re-scanned finely (a pair of close roots from the two branches), and
every bracket is polished with brentq. At the deepest re-scan |det| is minimized, and
a minimum at round-off level is taken as a double root (an exact crossing of the two
branches, possible when the problem separates, e.g. pinned-pinned at special
parameters; counted twice).

Strings: the same scan on the 2x2 determinant in the basis cos(beta z), sin(beta z).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

__all__ = [
    "cutoff_frequency",
    "rigid_modes",
    "string_frequencies",
    "string_rigid_modes",
    "timoshenko_determinant",
    "timoshenko_frequencies",
]

_NAMED_BEAM_ENDS = {
    "clamped": {"w": 0, "phi": 0},
    "free": {},
    "pinned": {"w": 0},
    "sliding": {"phi": 0},
}
_NAMED_STRING_ENDS = {"fixed": {"w": 0}, "free": {}}
_EXP_SWITCH = 2.0  # use the exp(-kappa z), exp(-kappa (L - z)) pair once kappa L > this


# ----------------------------------------------------------------------------- ends
def _parse_end(end, named, allowed):
    """Return (w_held, phi_held, m, J) for an end specification."""
    if isinstance(end, str):
        if end not in named:
            raise ValueError(f"unknown end {end!r}; expected one of {sorted(named)} or a dict")
        spec = named[end]
    elif isinstance(end, dict):
        spec = end
        unknown = set(spec) - set(allowed)
        if unknown:
            raise ValueError(f"unknown keys {sorted(unknown)} in end {end!r}")
    else:
        raise TypeError(f"end must be a string or a dict, got {end!r}")
    for key in ("w", "phi"):
        if key in spec and spec[key] != 0:
            raise ValueError(f"only {key!r}: 0 (held) is supported, got {spec[key]!r}")
    m = float(spec.get("mass", 0.0))
    J = float(spec.get("inertia", 0.0))
    if m < 0 or J < 0:
        raise ValueError(f"mass and inertia must be >= 0 in {end!r}")
    return "w" in spec, "phi" in spec, m, J


def _beam_end(end):
    return _parse_end(end, _NAMED_BEAM_ENDS, ("mass", "inertia", "w", "phi"))


def _string_end(end):
    w_held, _, m, _ = _parse_end(end, _NAMED_STRING_ENDS, ("mass", "w"))
    return w_held, m


def rigid_modes(left, right, L: float = 1.0) -> int:
    """Number of zero frequencies of the Timoshenko beam with these ends.

    At omega = 0 the inertia terms (also those of end bodies) vanish, so the zero modes
    are the strain-free motions w = a + b z, phi = b (Q = 0, M = 0 everywhere) that
    satisfy the kinematic constraints: w(z_e) = 0 -> a + b z_e = 0, phi(z_e) = 0 -> b = 0.
    Count = 2 - rank(constraints). E.g. free-free 2, pinned-free 1 (rotation about the
    pin), sliding-free 1 (translation), sliding-sliding 1, hub-free 1, pinned-pinned 0.
    """
    rows = []
    for end, z in ((left, 0.0), (right, float(L))):
        w_held, phi_held, _, _ = _beam_end(end)
        if w_held:
            rows.append([1.0, z])
        if phi_held:
            rows.append([0.0, 1.0])
    if not rows:
        return 2
    return 2 - int(np.linalg.matrix_rank(np.array(rows)))


def string_rigid_modes(left, right) -> int:
    """Zero frequencies of the string: 1 (translation) unless an end is fixed."""
    return 0 if (_string_end(left)[0] or _string_end(right)[0]) else 1


def cutoff_frequency(T: float, I_rho: float) -> float:
    """omega_c = sqrt(T / I_rho): above it the second Timoshenko branch propagates."""
    if I_rho <= 0 or math.isinf(T):
        return math.inf
    return math.sqrt(T / I_rho)


# ------------------------------------------------------------------- Timoshenko det
def _sigmas(omega, T, rho, EI, I_rho):
    """Both roots (sigma_1, sigma_2) of the dispersion relation, sigma_2 < 0; stable."""
    cT = 0.0 if math.isinf(T) else 1.0 / T
    w2 = omega * omega
    A = EI
    B = w2 * (I_rho + rho * EI * cT)
    C = rho * w2 * (I_rho * w2 * cT - 1.0)
    disc = w2 * w2 * (I_rho - rho * EI * cT) ** 2 + 4.0 * EI * rho * w2  # = B^2 - 4AC > 0
    sigma2 = (-B - np.sqrt(disc)) / (2.0 * A)
    sigma1 = C / (A * sigma2)  # product of the roots is C / A: no cancellation at cut-off
    return sigma1, sigma2, rho * w2 * cT


def _ch_sh(sigma, z):
    """cosh(sqrt(sigma) z) and sinh(sqrt(sigma) z)/sqrt(sigma), real for either sign."""
    x = np.sqrt(np.abs(sigma)) * z
    pos = sigma > 0
    small = x < 1e-4
    xs = np.where(small, 1.0, x)
    xp = np.where(pos, np.minimum(x, 700.0), 0.0)  # larger only where exp columns are used
    ch = np.where(pos, np.cosh(xp), np.cos(x))
    shc_pos = np.where(small, 1.0 + x * x / 6.0, np.sinh(np.where(small, 1.0, xp)) / xs)
    shc_neg = np.where(small, 1.0 - x * x / 6.0, np.sin(xs) / xs)
    sh = z * np.where(pos, shc_pos, shc_neg)
    return ch, sh


def _branch_columns(sigma, a, rho_w2, EI, L):
    """Values (w, phi, Q, M) at z = 0 and z = L of the C and S solutions of one branch.

    Returns array (..., 2 ends, 4 quantities, 2 columns).
    """
    n = np.shape(sigma)
    out = np.empty((*n, 2, 4, 2))
    sa = sigma + a
    # z = 0: ch = 1, sh = 0
    out[..., 0, :, 0] = np.stack([np.ones(n), np.zeros(n), np.zeros(n), EI * sa], axis=-1)
    out[..., 0, :, 1] = np.stack([np.zeros(n), sa, -rho_w2, np.zeros(n)], axis=-1)
    ch, sh = _ch_sh(sigma, L)
    out[..., 1, :, 0] = np.stack([ch, sa * sh, -rho_w2 * sh, EI * sa * ch], axis=-1)
    out[..., 1, :, 1] = np.stack([sigma * sh, sa * ch, -rho_w2 * ch, EI * sa * sigma * sh],
                                 axis=-1)
    return out


def _exp_columns(kappa, a, rho_w2, EI, L):
    """(w, phi, Q, M) at both ends of exp(-kappa z) and exp(-kappa (L - z))."""
    n = np.shape(kappa)
    out = np.empty((*n, 2, 4, 2))
    r = kappa + a / kappa  # phi / w ratio magnitude
    q = rho_w2 / kappa
    m = EI * (kappa * kappa + a)
    d = np.exp(-kappa * L)
    one = np.ones(n)
    # E1 = exp(-kappa z): w = e, phi = -r e, Q = +q e, M = m e
    out[..., 0, :, 0] = np.stack([one, -r, q, m], axis=-1)
    out[..., 1, :, 0] = np.stack([d, -r * d, q * d, m * d], axis=-1)
    # E2 = exp(kappa (z - L)): w = e, phi = r e, Q = -q e, M = m e
    out[..., 0, :, 1] = np.stack([d, r * d, -q * d, m * d], axis=-1)
    out[..., 1, :, 1] = np.stack([one, r, -q, m], axis=-1)
    return out


def _boundary_rows(end, e, sgn, omega2):
    """Coefficients (on w, phi, Q, M at end e) of the two boundary conditions."""
    w_held, phi_held, m, J = _beam_end(end)
    n = np.shape(omega2)
    rows = np.zeros((*n, 2, 4))
    if w_held:
        rows[..., 0, 0] = 1.0
    else:  # sgn Q - m omega^2 w = 0   (sgn = +1 at z = L, -1 at z = 0)
        rows[..., 0, 2] = sgn
        rows[..., 0, 0] = -m * omega2
    if phi_held:
        rows[..., 1, 1] = 1.0
    else:  # sgn M - J omega^2 phi = 0
        rows[..., 1, 3] = sgn
        rows[..., 1, 1] = -J * omega2
    return rows


def _timoshenko_matrix(omega, left, right, T, rho, EI, I_rho, L):
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    s1, s2, a = _sigmas(omega, T, rho, EI, I_rho)
    rho_w2 = rho * omega * omega
    cols2 = _branch_columns(s2, a, rho_w2, EI, L)
    cols1 = _branch_columns(s1, a, rho_w2, EI, L)
    use_exp = (s1 > 0) & (np.sqrt(np.abs(s1)) * L > _EXP_SWITCH)
    if np.any(use_exp):
        kap = np.sqrt(np.where(use_exp, s1, 1.0))
        cols1 = np.where(use_exp[:, None, None, None],
                         _exp_columns(kap, a, rho_w2, EI, L), cols1)
    vals = np.concatenate([cols1, cols2], axis=-1)  # (n, 2 ends, 4 quantities, 4 columns)
    # Positive, smooth, never-vanishing scalings (the sign of D and its smoothness in
    # omega are kept): quantities made dimensionless, each column divided by the norm of
    # its end values (never zero: at z = 0 the C column has w = 1 and the S column
    # phi = sigma + a != 0, or Q != 0), each condition row by the norm of its coefficients.
    qs = np.array([1.0 / L, 1.0, L * L / EI, L / EI])
    vals = vals * qs[None, None, :, None]
    vals = vals / np.sqrt(np.sum(vals * vals, axis=(1, 2), keepdims=True))
    omega2 = omega * omega
    R0 = _boundary_rows(left, 0, -1.0, omega2) / qs
    RL = _boundary_rows(right, 1, +1.0, omega2) / qs
    R0 = R0 / np.linalg.norm(R0, axis=-1, keepdims=True)
    RL = RL / np.linalg.norm(RL, axis=-1, keepdims=True)
    top = np.einsum("nrq,nqc->nrc", R0, vals[:, 0])
    bot = np.einsum("nrq,nqc->nrc", RL, vals[:, 1])
    return np.concatenate([top, bot], axis=1)


def timoshenko_determinant(omega, left, right, T, rho, EI, I_rho, L):
    """Scaled real boundary determinant D(omega); zeros are the eigenfrequencies > 0."""
    return np.linalg.det(_timoshenko_matrix(omega, left, right, T, rho, EI, I_rho, L))


def _phase(omega, T, rho, EI, I_rho, L):
    """Total phase L (k_2 + k_1) (k_1 = 0 below cut-off); increasing, 0 at omega = 0."""
    omega = np.asarray(omega, dtype=float)
    pos = omega > 0
    s1, s2, _ = _sigmas(np.where(pos, omega, 1.0), T, rho, EI, I_rho)
    return np.where(pos, L * (np.sqrt(-s2) + np.sqrt(np.maximum(-s1, 0.0))), 0.0)


# --------------------------------------------------------------------- root finding
def _roots_on_grid(f, grid, fine=40, depth=3, scale=None):
    """Roots of the vectorized real function f on [grid[0], grid[-1]].

    Returns (simple, double): sign changes between grid samples, polished by brentq, and
    even-order zeros. A local minimum of |f| with no sign change on either side may hide
    a close pair of roots: when the parabola through the three samples comes near zero
    (its vertex below a quarter of the middle value) the two cells are re-scanned with
    ``fine`` points, ``depth`` times; at the last level |f| is minimized there and a
    minimum below 1e-9 of the local size of |f| is taken as a double root.
    """
    vals = f(grid)
    simple, double = [], []

    def g(x):
        return float(f(np.array([x]))[0])

    for i in range(len(grid) - 1):
        a, b = grid[i], grid[i + 1]
        fa, fb = vals[i], vals[i + 1]
        if fa == 0.0:
            simple.append(a)
        elif fa * fb < 0.0:
            simple.append(brentq(g, a, b, xtol=1e-15 * b, rtol=4 * np.finfo(float).eps,
                                 maxiter=200))
    if vals[-1] == 0.0:
        simple.append(grid[-1])
    av = np.abs(vals)
    for i in range(1, len(grid) - 1):
        if not (av[i] < av[i - 1] and av[i] < av[i + 1]
                and vals[i - 1] * vals[i] > 0 and vals[i] * vals[i + 1] > 0):
            continue
        x0, x1, x2 = grid[i - 1], grid[i], grid[i + 1]
        y0, y1, y2 = av[i - 1], av[i], av[i + 1]
        d01, d12 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
        c2 = (d12 - d01) / (x2 - x0)  # p(x) = y0 + d01 (x - x0) + c2 (x - x0)(x - x1)
        slope_x1 = d01 + c2 * (x1 - x0)
        vertex = y1 - slope_x1 ** 2 / (4.0 * c2) if c2 > 0 else y1
        if vertex >= 0.25 * y1:
            continue
        local = max(y0, y2) if scale is None else scale  # size of |f| at the top level
        if depth > 0:
            s_, d_ = _roots_on_grid(f, np.linspace(x0, x2, fine + 1), fine, depth - 1, local)
            simple.extend(s_)
            double.extend(d_)
        else:
            res = minimize_scalar(lambda x: abs(g(x)), bounds=(x0, x2), method="bounded",
                                  options={"xatol": 1e-15 * x2})
            if res.fun < 1e-9 * local:
                double.append(float(res.x))
    return simple, double


def _collect(found_simple, found_double, simple, double):
    """Merge new roots into the running lists; return the sorted multiset of roots."""
    found_simple.extend(simple)
    found_double.extend(double)
    s = np.sort(np.asarray(found_simple, dtype=float))
    keep = []
    for r in s:  # the same root can be bracketed twice (chunk edges): keep one
        if not keep or r - keep[-1] > 1e-10 * r:
            keep.append(r)
    dbl = []
    for r in np.sort(np.asarray(found_double, dtype=float)):
        if not dbl or r - dbl[-1] > 1e-10 * r:
            dbl.append(r)
    # a simple root found next to a double one is part of the same near-degenerate pair
    keep = [r for r in keep if all(abs(r - d) > 1e-7 * d for d in dbl)]
    return np.sort(np.array(keep + dbl + dbl, dtype=float))


def timoshenko_frequencies(left, right, k, T, rho, EI, I_rho, L, points_per_pi=64):
    """Lowest ``k`` angular frequencies omega > 0 [rad/s] of the Timoshenko beam, ascending.

    Rigid-body modes (omega = 0) are not included; ``rigid_modes(left, right)`` counts them.
    ``T = inf`` gives the Rayleigh beam (and with ``I_rho = 0`` the Euler-Bernoulli beam).
    """
    k = int(k)
    if k <= 0:
        return np.zeros(0)
    for name, v in (("rho", rho), ("EI", EI), ("L", L), ("T", T)):
        if not v > 0:
            raise ValueError(f"{name} must be > 0, got {v}")
    if I_rho < 0:
        raise ValueError(f"I_rho must be >= 0, got {I_rho}")
    _beam_end(left), _beam_end(right)  # validate early

    def f(om):
        return timoshenko_determinant(om, left, right, T, rho, EI, I_rho, L)

    def phase(om):
        return float(_phase(np.array([om]), T, rho, EI, I_rho, L)[0])

    # roughly one root per pi of total phase; rigid bodies can pull roots down,
    # so aim above k and extend until k roots are in hand
    theta_max = (k + 4) * math.pi
    omega_lo = 0.0
    found, fs, fd = np.zeros(0), [], []
    for _ in range(60):
        hi = max(omega_lo, (theta_max / L) ** 2 * math.sqrt(EI / rho))  # EB estimate
        while phase(hi) < theta_max:
            hi *= 2.0
        lo_b = hi
        while lo_b > omega_lo and phase(lo_b) >= theta_max:
            lo_b /= 2.0
        omega_hi = brentq(lambda x, t=theta_max: phase(x) - t, lo_b, hi, xtol=1e-12 * hi)
        # grid uniform in the phase: invert the monotone phase on a dense table
        theta_lo = phase(omega_lo) if omega_lo > 0 else 0.0
        n_pts = max(int(points_per_pi * (theta_max - theta_lo) / math.pi), 16)
        table_w = np.concatenate([
            np.geomspace(omega_hi * 1e-9, omega_hi, 4000),
            np.linspace(omega_lo, omega_hi, 4000),
        ])
        oc = cutoff_frequency(T, I_rho)
        if omega_lo < oc < omega_hi:  # resolve the square-root kink of k_1 at cut-off
            table_w = np.concatenate([table_w, oc * (1 + np.geomspace(1e-12, 1e-1, 400)),
                                      oc * (1 - np.geomspace(1e-12, 1e-1, 400))])
        table_w = np.unique(table_w[(table_w >= omega_lo) & (table_w <= omega_hi)])
        table_t = _phase(table_w, T, rho, EI, I_rho, L)
        table_t, idx = np.unique(table_t, return_index=True)
        table_w = table_w[idx]
        targets = np.linspace(theta_lo, theta_max, n_pts + 1)
        grid = np.interp(targets, table_t, table_w)
        grid = np.unique(np.concatenate([[omega_lo, omega_hi], grid]))
        if grid[0] == 0.0:  # omega = 0 is a zero of D (rigid modes, or the basis degenerates):
            # start just above it, geometrically, for a root far below the first phase step
            # (a very heavy end body); D keeps its sign down there (no cancellation)
            grid = np.concatenate([grid[1] * np.geomspace(1e-6, 1.0, 25)[:-1], grid[1:]])
        found = _collect(fs, fd, *_roots_on_grid(f, grid))
        if found.size >= k:
            return found[:k]
        omega_lo = omega_hi
        theta_max *= 1.5
    raise RuntimeError(f"found only {found.size} of {k} frequencies")


# ----------------------------------------------------------------------------- string
def _string_det(omega, left, right, T, rho, L):
    """Real 2x2 boundary determinant in the basis cos(beta z), sin(beta z), beta = omega/c."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    beta = omega * math.sqrt(rho / T)
    c, s = np.cos(beta * L), np.sin(beta * L)
    # (w, T w_z) of the two basis functions at both ends
    w0 = np.stack([np.ones_like(beta), np.zeros_like(beta)], -1)
    f0 = np.stack([np.zeros_like(beta), T * beta], -1)
    wL = np.stack([c, s], -1)
    fL = np.stack([-T * beta * s, T * beta * c], -1)
    rows = []
    for end, w, fz, sgn in ((left, w0, f0, -1.0), (right, wL, fL, 1.0)):
        held, m = _string_end(end)
        if held:
            rows.append(w)
        else:  # sgn T w_z - m omega^2 w = 0
            rows.append(sgn * fz - (m * omega * omega)[:, None] * w)
    Mat = np.stack(rows, axis=1)
    Mat = Mat / np.max(np.abs(Mat), axis=2, keepdims=True)
    return np.linalg.det(Mat)


def string_frequencies(left, right, k, T, rho, L, points_per_pi=64):
    """Lowest ``k`` angular frequencies omega > 0 [rad/s] of the string, ascending.

    Ends: 'fixed', 'free', {'mass': m}. The zero mode of a string without a fixed end
    is not included (``string_rigid_modes``).
    """
    k = int(k)
    if k <= 0:
        return np.zeros(0)
    _string_end(left), _string_end(right)
    c = math.sqrt(T / rho)
    scale = c / L  # omega per unit of beta L

    def f(om):
        return _string_det(om, left, right, T, rho, L)

    # about one root per pi of beta L; scan further until k are found
    bl_max = (k + 2) * math.pi
    lo = 0.0
    found, fs, fd = np.zeros(0), [], []
    while True:
        grid = np.linspace(lo, bl_max, int(points_per_pi * (bl_max - lo) / math.pi) + 1) * scale
        if grid[0] == 0.0:
            grid = np.concatenate([grid[1] * np.geomspace(1e-6, 1.0, 25)[:-1], grid[1:]])
        found = _collect(fs, fd, *_roots_on_grid(f, grid))
        if found.size >= k:
            return found[:k]
        lo, bl_max = bl_max, bl_max * 1.5
