"""Benchmark runner behind ``make bench``.

Each ``benchmarks/bench_*.py`` module defines ``BENCHMARKS``: a list of dicts with
  name      case name
  func      callable running one repetition (no arguments)
  repeat    number of timed repetitions (after one untimed warm-up unless warmup=False)
  target_s  the issue's target in seconds, or None
  baseline  name of a case in the same run to divide by (ratio column), or None
  setup     optional callable run once before the case
  interleave  optional group name: the consecutive cases of one group are timed in turn
            (one run of each, then the next round), so that their ratios are measured
            side by side, in the same moments of a machine whose speed drifts
Prints a Markdown table of medians; ``--json FILE`` also writes the numbers. A module may
also define ``REPORTS``: callables returning Markdown tables (not timings) printed after
it.
Run: python benchmarks/run.py [-k SUBSTRING[|SUBSTRING...]] [--repeat N] [--json FILE]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def load_cases(filter_=None, reports=None):
    cases = []
    for path in sorted(HERE.glob("bench_*.py")):
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        for c in mod.BENCHMARKS:
            c = dict(c, module=path.stem)
            if filter_ is None or any(f in c["name"] for f in filter_.split("|")):
                cases.append(c)
        if reports is not None and (filter_ is None or any(f in path.stem for f in
                                                            filter_.split("|"))):
            reports.extend(getattr(mod, "REPORTS", []))
    return cases


def time_case(c, repeat=None):
    if c.get("setup"):
        c["setup"]()
    if c.get("warmup", True):
        c["func"]()
    n = repeat or c.get("repeat", 5)
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        c["func"]()
        ts.append(time.perf_counter() - t0)
    return ts


def time_group(group, repeat=None):
    """Times of the cases of one ``interleave`` group, round-robin (module docstring)."""
    for c in group:
        if c.get("setup"):
            c["setup"]()
        if c.get("warmup", True):
            c["func"]()
    n = repeat or max(c.get("repeat", 5) for c in group)
    ts = [[] for _ in group]
    for _ in range(n):
        for c, t in zip(group, ts, strict=True):
            t0 = time.perf_counter()
            c["func"]()
            t.append(time.perf_counter() - t0)
    return ts


def _groups(cases):
    """The cases in order, consecutive ones of one interleave group together."""
    out = []
    for c in cases:
        g = c.get("interleave")
        if g is not None and out and out[-1][0].get("interleave") == g:
            out[-1].append(c)
        else:
            out.append([c])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", default=None, help="only cases whose name contains this (or one "
                    "of several, separated by |)")
    ap.add_argument("--repeat", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    reports = []
    cases = load_cases(args.k, reports)
    rows, med = [], {}
    for group in _groups(cases):
        names = ", ".join(c["name"] for c in group)
        print(f"running {names} ...", file=sys.stderr, flush=True)
        times = ([time_case(group[0], args.repeat)] if len(group) == 1
                 else time_group(group, args.repeat))
        for c, ts in zip(group, times, strict=True):
            m = statistics.median(ts)
            med[c["name"]] = m
            rows.append((c, m, min(ts), len(ts)))
    print("\n| case | median [s] | min [s] | runs | target [s] | within target "
          "| speed-up: baseline median / this median |")
    print("|---|---:|---:|---:|---:|:---:|---|")
    out = []
    for c, m, mn, n in rows:
        tgt = c.get("target_s")
        ok = "" if tgt is None else ("yes" if m <= tgt else "NO")
        base = c.get("baseline")
        ratio = ""
        if base and base in med:
            ratio = f"{med[base] / m:.2f} (baseline: {base})" if m > 0 else ""
        print(f"| {c['name']} | {m:.4f} | {mn:.4f} | {n} | "
              f"{'' if tgt is None else f'{tgt:g}'} | {ok} | {ratio} |")
        out.append({"name": c["name"], "median_s": m, "min_s": mn, "runs": n,
                    "target_s": tgt, "baseline": base,
                    "baseline_median_s": med.get(base) if base else None})
    for rep in reports:  # tables that are not timings (bench_fidelity.py)
        print("\n" + rep())
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
