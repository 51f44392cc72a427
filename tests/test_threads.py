"""phsdesign.threads.blas_threads: every BLAS library in the process limited, slycot's
own among them (it is imported on the LQR's first use, inside the design's block)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("threadpoolctl")

# a fresh process: in this one slycot may be loaded already, which would hide the case
CODE = """
import json, sys
import numpy, scipy.linalg
from threadpoolctl import threadpool_info
from phsdesign.threads import blas_threads
assert "slycot" not in sys.modules
with blas_threads(80):
    from phsdesign.synthesis.feedback import lqr_gain
    import numpy as np
    A = -np.eye(4) + np.diag(np.ones(3), 1)
    lqr_gain(A, np.eye(4)[:, :1], np.eye(4), np.eye(1), None)
    inside = {d["filepath"]: d["num_threads"] for d in threadpool_info()
              if d["user_api"] == "blas"}
print(json.dumps({"inside": inside, "slycot": "slycot" in sys.modules}))
"""


def test_blas_libraries_loaded_inside_the_block_run_on_one_thread():
    res = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                         check=True)
    got = json.loads(res.stdout)
    if not got["slycot"]:
        pytest.skip("slycot is not installed: the LQR takes scipy's route")
    assert any("slycot" in path for path in got["inside"]), got
    assert set(got["inside"].values()) == {1}, got
