"""Design time with the boundaries of issue 19 against the paper's configuration.

Target: the design (discretize + LQR + R_c auto + Riccati + controller, in process)
with these boundaries within 1.5x that of the paper's configuration at the same n_c
and discretization. Baseline: ``boundary: paper n_c=80`` (the paper's beam, clamped at
z = 0 with force and torque at z = 0.3), on the spectral element of the example
configs, R_c auto; each other case is an example config at the same n_c.
"""

from pathlib import Path

import phsdesign
from phsdesign.synthesis.pipeline import design

ROOT = Path(__file__).resolve().parent.parent
_cfg = {}
CASES = {"tip body": "beam_tip_body.yaml", "both ends": "beam_both_ends.yaml",
         "hub": "beam_hub.yaml"}


def _setup():
    if _cfg:
        return
    _cfg["paper"] = phsdesign.load_config(ROOT / "configs" / "beam_tip_body.yaml",
                                          ["plant.boundary.right=[force, torque]"])
    for k, f in CASES.items():
        _cfg[k] = phsdesign.load_config(ROOT / "configs" / f)


BASE = "boundary: paper n_c=80"
BENCHMARKS = [dict(name=BASE, func=lambda: design(_cfg["paper"]), setup=_setup, repeat=5,
                   target_s=None, baseline=None)]
BENCHMARKS += [dict(name=f"boundary: {k} n_c=80", func=(lambda k=k: design(_cfg[k])),
                    setup=_setup, repeat=5, target_s=None, baseline=BASE) for k in CASES]
