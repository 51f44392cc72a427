"""Resource limits: what a request will cost, estimated before the work starts.

A small input can ask for a lot (issue 14: ``n_c = 100000`` asked for 74.5 GiB, a
sweep ``4:1000000000:4`` for 4.6 GB just to list its sizes). Every command estimates
the memory and the time of its dominant dense computations from the sizes involved
and refuses (ConfigError, exit status 2) what will not fit, unless ``--force`` is
given. The models are fits to runs on the reference machine (2 cores, OpenBLAS):

============================  ==========================  ============================
stage                         time                        memory
============================  ==========================  ============================
design at n_c                 4e-7 n^3 s (R_c search)     150 MB + 330 n^2 bytes
dense closed loop of N        3.1e-9 N^3 s                100 MB + 80 N^2 bytes
sparse closed loop of N       1 s + 5e-4 N s              100 MB + 25 kB N
  with a dense block of n     + S (1e-6 n^2 + 2.1e-10 n^3) + 200 n^2 + 640 S N bytes
  (a controller of order n)   s over S shifts
passivity test, order n       7e-9 n^3 s                  100 MB + 200 n^2 bytes
a controller file, order n    (memory only)               100 MB + max(32 E, 80 n^2)
  declaring E entries                                     bytes (before it is read)
simulation of N states        1 s + 2.7e-9 N^3 s          100 MB + 100 N^2 bytes
  over S samples              + 2e-9 N^2 S s              + 512 S bytes
============================  ==========================  ============================

They are estimates within a factor of about two (measured: design 25 s at n_c = 400,
208 s at 800; dense verify 28 s and 445 MB at N = 2080; simulation 11 s and 366 MB at
N = 1680). Refused: more memory than 80 % of what the machine has available, or more
time than :data:`MAX_SECONDS` (the environment variable ``PHSDESIGN_MAX_SECONDS``
changes it). Counts (sweep sizes, grid points, samples, frequencies) have fixed caps.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

MAX_SECONDS = 3600.0
#: Caps of the counts a command accepts.
MAX_SIZES = 1000          # verify --sweep, verify.n_c lists, reduce --sweep orders
MAX_POINTS = 10_000       # sweep grid points, digital --sweep-dt values
MAX_SAMPLES = 100_000     # robust --samples
MAX_FREQUENCIES = 1_000_000  # exact --omega
MEMORY_FRACTION = 0.8
GiB = float(1 << 30)


@dataclass(frozen=True)
class Estimate:
    """What a request costs: bytes at the peak and seconds, with what it is."""

    what: str
    bytes: float
    seconds: float

    def __add__(self, other: Estimate) -> Estimate:
        return Estimate(f"{self.what} + {other.what}", max(self.bytes, other.bytes),
                        self.seconds + other.seconds)


def design(n: int) -> Estimate:
    return Estimate(f"a design at n_c = {n}", 150e6 + 330.0 * n * n, 4e-7 * float(n) ** 3)


#: Sparse band search: eigenvalues kept per shift (``spectrum.BAND_K``, about half of
#: them new), and the cap of its shifts (``spectrum.BAND_MAX_SHIFTS``).
BAND_PER_SHIFT = 18
BAND_MAX_SHIFTS = 400


def band_shifts(N: int, controller_order: int = 0, band_modes: float | None = None) -> int:
    """Shifts of the sparse band search over ``band_modes`` closed-loop eigenvalues in
    the band (upper half plane; default: all N / 2): about 18 new ones per shift
    (measured 10 to 50 shifts for 140 to 900 eigenvalues)."""
    modes = N / 2.0 if band_modes is None else min(float(band_modes), N / 2.0)
    return int(min(BAND_MAX_SHIFTS, 1 + np.ceil(modes / BAND_PER_SHIFT)))


def closed_loop(N: int, dense: bool, controller_order: int = 0,
                band_modes: float | None = None) -> Estimate:
    """A closed loop of ``N`` states: dense LAPACK eigenvalues, or the sparse band
    search. The sparse one's cost grows with the dense controller block of order
    ``controller_order`` inside the loop: at each shift (:func:`band_shifts`) a sparse LU
    with that dense block (2.1e-10 n^3 s, SuperLU measured at n = 500..2000) and the
    Arnoldi iterations and residuals on its n^2 entries (1e-6 n^2 s, measured at
    n = 80..1600 with a 200-state beam: 0.9 s to 127 s against 0.04 s to 4 s dense)."""
    if dense:
        return Estimate(f"a dense closed loop of {N} states", 100e6 + 80.0 * N * N,
                        3.1e-9 * float(N) ** 3)
    nc = float(controller_order)
    shifts = band_shifts(N, controller_order, band_modes)
    what = f"a sparse closed loop of {N} states" + (
        f" (a dense controller block of order {controller_order}, {shifts} shifts)"
        if controller_order else "")
    return Estimate(what, 100e6 + 25e3 * N + 200.0 * nc * nc + 16.0 * 40 * shifts * N,
                    1.0 + 5e-4 * N + shifts * (1e-6 * nc * nc + 2.1e-10 * nc ** 3))


def plant_assembly(n: int, dense: bool) -> Estimate:
    """Building a plant of ``n`` states: banded families (staggered, lumped fem) cost
    little; a dense one (spectral, consistent mass: congruences with dense n x n factors)
    costs like a dense closed loop (17.5 s at n = 2000 measured on a loaded machine)."""
    if not dense:
        return Estimate(f"a banded plant of {n} states", 2000.0 * n, 1e-6 * float(n))
    return Estimate(f"a dense (spectral or consistent-mass) plant of {n} states",
                    100e6 + 120.0 * n * n, 3e-9 * float(n) ** 3)


def controller_file(n: int, entries: float) -> Estimate:
    """Reading a controller of order ``n`` whose file declares ``entries`` numbers: the
    dense arrays while they are read and checked (about four copies of 8 bytes: the
    reader, the transfer from the reading process, the conversion, the checks), and the
    dense closed loop of at least ``n`` states that every command builds with it."""
    return Estimate(f"a controller file declaring order {n} and {entries:.4g} matrix "
                    "entries", 100e6 + max(32.0 * entries, 80.0 * float(n) ** 2), 0.0)


def passivity(n: int) -> Estimate:
    """The passivity test of a controller of order ``n`` (eigenvalues of a Hamiltonian
    or a pencil of size up to 2n, the frequency grid): 7e-9 n^3 s, measured 3.6 s at
    n = 800 (26 ms at n = 80 for design 1)."""
    return Estimate(f"the passivity test of a controller of order {n}",
                    100e6 + 200.0 * float(n) ** 2, 0.05 + 7e-9 * float(n) ** 3)


def simulation(N: int, steps: int = 0) -> Estimate:
    """A sampled simulation of ``N`` states over ``steps`` samples (the steps: one
    matrix-vector product each at 1 GFLOP/s, 64 stored numbers each)."""
    return Estimate(f"a simulation of {N} states over {steps} samples",
                    100e6 + 100.0 * N * N + 512.0 * steps,
                    1.0 + 2.7e-9 * float(N) ** 3 + 2e-9 * float(N) ** 2 * steps)


def available_bytes() -> float:
    """Memory this process may still use: MemAvailable of /proc/meminfo (Linux), else
    the physical memory."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float("inf")


def max_seconds() -> float:
    raw = os.environ.get("PHSDESIGN_MAX_SECONDS")
    if raw is None:
        return MAX_SECONDS
    try:
        v = float(raw)
    except ValueError:
        raise ConfigError("PHSDESIGN_MAX_SECONDS", "a number of seconds", repr(raw)) from None
    if not v > 0:
        raise ConfigError("PHSDESIGN_MAX_SECONDS", "a positive number of seconds", repr(raw))
    return v


def _fmt_time(s: float) -> str:
    if not s < float("inf"):
        return "an unbounded time"
    if s < 120:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    if s < 3 * 86400:
        return f"{s / 3600:.3g} h"
    return f"{s / 86400:.3g} days"


def check(est: Estimate, key: str, force: bool = False,
          hint: str = "--force runs it anyway") -> Estimate:
    """Refuse ``est`` (ConfigError naming ``key``) when it will not fit, unless
    ``force``. Returns ``est``."""
    if force:
        return est
    mem = MEMORY_FRACTION * available_bytes()
    limit = max_seconds()
    if est.bytes > mem or est.seconds > limit:
        raise ConfigError(key, f"a request within this machine's limits ({mem / GiB:.3g} "
                          f"GiB of memory, {_fmt_time(limit)})",
                          f"{est.what}: an estimated {est.bytes / GiB:.3g} GiB and "
                          f"{_fmt_time(est.seconds)}", hint=hint)
    return est


def check_count(count: int, limit: int, key: str, what: str) -> int:
    """A count (sizes, points, samples) at most ``limit``; ConfigError naming ``key``."""
    if count > limit:
        raise ConfigError(key, f"at most {limit} {what}", f"{count}")
    return count


def repeat(est: Estimate, times: int, jobs: int = 1) -> Estimate:
    """``times`` runs of ``est`` on ``jobs`` workers (each worker holds one at a time)."""
    jobs = max(1, min(int(jobs), int(times)))
    return Estimate(f"{times} x {est.what}" + (f" on {jobs} workers" if jobs > 1 else ""),
                    est.bytes * jobs, est.seconds * -(-int(times) // jobs))
