"""Issue 20, item 4: estimates that hold, and progress on long runs.

The time estimate of ``exact`` (:func:`phsdesign.analysis.spectrum_cost.estimate_seconds`)
is the work the code does, counted as it does it, times what that work costs on this
machine: a kernel timed once per process scales the per-kind costs
(:func:`~phsdesign.analysis.spectrum_cost.machine_factor`), or the plant's own
propagations are timed (:func:`~phsdesign.analysis.spectrum_cost.calibrate`). Nothing
here asserts a time: the timers are replaced by clocks the tests advance themselves.

Long searches print a plain progress line every few seconds when stderr is not a
terminal (the CLI's :func:`~phsdesign.cli._common.progress`, and the library's
:func:`~phsdesign.analysis.pde_spectrum.progress` through the ``phsdesign`` logger);
here the interval is made tiny so that short runs show them.
"""

from __future__ import annotations

import io
import json
import logging
import re
import sys
import time

import numpy as np
import pytest
from conftest import ROOT

from phsdesign.analysis import pde_spectrum as S
from phsdesign.analysis import spectrum_cost as SC
from phsdesign.cli import _common as C
from phsdesign.cli import app
from phsdesign.plant.exact import exact_plant
from phsdesign.spec.config import load_config

WAVE = ROOT / "configs" / "wave.yaml"
STRING = ROOT / "configs" / "general_string.yaml"
LINE = re.compile(r"^(?P<label>[\w -]+): (\d+ %|past its estimate)( \(.+\))?, \d+ s elapsed"
                  r"(, about \d+ s left)?$")


class Clock:
    """A timer that moves only when told to."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(SC, "_clock", c)
    monkeypatch.setattr(SC, "_SPEEDS", {})
    return c


def _plant(path, *over):
    return exact_plant(load_config(path, list(over)))


def _kernel_costing(clock, seconds):
    def run():
        clock.t += seconds
    return run


def test_machine_factor_scales_the_estimate(clock, monkeypatch):
    """A kernel three times slower makes every estimate three times longer; the work
    (the steps) stays what it is."""
    P = _plant(WAVE)
    omega = np.geomspace(0.5, 60.0, 50)
    monkeypatch.setattr(SC, "_kernel_once", _kernel_costing(clock, SC.KERNEL_REFERENCE_SECONDS))
    assert SC.machine_factor(refresh=True) == pytest.approx(1.0)
    e1 = SC.estimate_seconds(P, 60.0, omega)
    monkeypatch.setattr(SC, "_kernel_once",
                        _kernel_costing(clock, 3 * SC.KERNEL_REFERENCE_SECONDS))
    assert SC.machine_factor(refresh=True) == pytest.approx(3.0)
    e3 = SC.estimate_seconds(P, 60.0, omega)
    assert e3["seconds"] == pytest.approx(3 * e1["seconds"], rel=1e-9)
    assert e3["work_steps"] == e1["work_steps"]
    assert e3["calibration"]["machine_factor"] == pytest.approx(3.0)
    assert e1["seconds"] > 0 and set(e1["phases"]) == {"response", "open loop"}


def test_calibration_recovers_the_cost_of_a_propagation(clock, monkeypatch):
    """A kind of plant the table does not know is timed on itself: the four costs of a
    propagation (per call, point, segment of the loop, point-segment) come back from
    its timings, and twice as slow propagations give twice the costs."""
    P = _plant(STRING)
    SC._SPEEDS["factor"] = 1.0
    cost = {"k": 1.0}

    def propagate(s, segments=None):
        k = np.size(s)
        K = float(segments)  # varying coefficients: the calibration sets the segments
        clock.t += cost["k"] * (4e-4 + 2e-6 * k + 3e-5 * K + 5e-7 * k * K)

    monkeypatch.setattr(P, "propagate", propagate)
    sp = SC.calibrate(P, refresh=True)
    assert [sp.call, sp.point, sp.segment, sp.step] == pytest.approx(
        [4e-4, 2e-6, 3e-5, 5e-7], rel=1e-6, abs=1e-12)
    cost["k"] = 2.0
    sp2 = SC.calibrate(P, refresh=True)
    assert sp2.step == pytest.approx(2 * sp.step) and sp2.call == pytest.approx(2 * sp.call)
    # a kind not in the table is calibrated; one in it is not
    monkeypatch.setattr(SC, "SPEED_TABLE", {})
    assert SC.speed_for(P) is SC._SPEEDS[SC._speed_key(P)]


def test_response_steps_are_the_steps_done():
    """Constant coefficients: the frequency response's predicted segment steps are
    exactly those ExactPlant.work counts (the growth segments of every point)."""
    for P in (_plant(WAVE), _plant(WAVE, "plant.parameters.rho={piecewise: {breaks: [0.5], "
                                   "values: [1, 4]}}", "plant.discretization=fem")):
        s = np.geomspace(0.5, 300.0, SC.RESPONSE_SAMPLE) * (1j + 0.05)
        work = SC.Work([])
        SC._response_work(P, work, s, "response")
        w0 = P.work[0]
        P.transfer(s)
        assert work.steps() == pytest.approx(P.work[0] - w0)


@pytest.mark.parametrize("path, w_max", [(ROOT / "configs" / "euler_bernoulli.yaml", 1e7),
                                         (STRING, 400.0)], ids=["constant", "magnus"])
def test_work_is_counted_while_a_call_runs(path, w_max, monkeypatch):
    """The progress lines read ExactPlant.work from their own thread: one long call
    (exact's sign-change scan is one call on every point) must count its segment steps
    as it makes them, not all at its start (the lines then stood at one percentage for
    minutes), and in all as many as before."""
    P = _plant(path)
    seen = []
    real = type(P)._qr_step   # a staticmethod: the function itself

    def spy(Y, logdet):
        seen.append(P.work[0])
        return real(Y, logdet)

    monkeypatch.setattr(P, "_qr_step", spy)
    s = 1j * np.linspace(1.0, w_max, 3000)
    w0 = P.work[0]
    P.char_normalized(s)
    steps = np.diff(np.array([w0, *seen]))
    assert len(seen) > 3 and np.all(steps >= 0)
    assert seen[1] - w0 < 0.5 * (P.work[0] - w0)   # not all counted up front
    if P.constant:  # constant coefficients: one step per growth segment of each point
        Ms = P.M(s, [0.5 * sum(P.pde.domain)])[:, 0]
        assert P.work[0] - w0 == int((P._segment_count(Ms) * P.split).sum())


def test_estimated_magnus_steps_match_the_steps_done():
    """Varying coefficients (the general string, a low band): ``exact``'s estimate
    block, the Magnus steps predicted against those done."""
    from phsdesign.analysis.exact import exact

    res = exact(STRING, band=40.0, omega=np.geomspace(0.3, 40.0, 60), sizes=[40, 80])
    w = res.work
    assert w["magnus_steps"] > 0 and w["estimated_seconds"] > 0
    assert 0.5 <= w["magnus_steps_estimated"] / w["magnus_steps"] <= 2.0, w


def _wait_for(predicate, seconds=10.0):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


def test_progress_lines_when_stderr_is_not_a_terminal(monkeypatch):
    monkeypatch.setattr(C, "PROGRESS_SECONDS", 0.005)
    monkeypatch.setattr(C.ui, "quiet", False)
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    with C.progress("robust") as tick:
        tick(0.4, "16 of 40 samples")
        assert _wait_for(lambda: "\n" in err.getvalue())
    text = err.getvalue()
    time.sleep(0.03)
    assert err.getvalue() == text  # none after the block: the ending stays the last line
    first = text.splitlines()[0]
    assert re.fullmatch(r"robust: 40 % \(16 of 40 samples\), \d+ s elapsed, "
                        r"about \d+ s left", first), first
    # --quiet: nothing
    monkeypatch.setattr(C.ui, "quiet", True)
    err2 = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err2)
    with C.progress("robust") as tick:
        tick(0.5)
        time.sleep(0.03)
    assert err2.getvalue() == ""


def test_a_long_search_reports_its_progress(monkeypatch):
    """The exact spectrum search reports through the ``phsdesign.progress`` logger (the
    CLI prints it on stderr), once its interval has passed."""
    monkeypatch.setattr(S, "PROGRESS_SECONDS", 0.002)
    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    log = logging.getLogger("phsdesign.progress")
    handler = Keep()
    old = log.level
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        S.plant_spectrum(_plant(WAVE), 150.0)
    finally:
        log.removeHandler(handler)
        log.setLevel(old)
    assert records, "no progress line"
    for r in records:
        m = LINE.match(r)
        assert m and m.group("label") == "exact open loop", r
    # without a listener no thread starts and nothing is formatted
    assert S._beat is None


def test_json_gets_one_document_and_progress_goes_to_stderr(runner, tmp_path, monkeypatch):
    monkeypatch.setattr(S, "PROGRESS_SECONDS", 0.002)
    monkeypatch.setattr(C, "PROGRESS_SECONDS", 0.002)
    args = ["exact", str(WAVE), "--band", "150", "--no-plot", "--out", str(tmp_path / "e")]
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == 0, r.stderr
    doc = json.loads(r.stdout)  # exactly one document: json.loads refuses more
    assert doc["command"] == "exact" and doc["exit_status"] == 0
    lines = r.stderr.splitlines()
    assert lines, "no progress line on stderr"
    assert all(LINE.match(ln) for ln in lines), lines
    est = json.loads((tmp_path / "e" / "exact.json").read_text())["estimate"]
    assert est["estimated_seconds"] > 0
    # --quiet: nothing at all
    r = runner.invoke(app, [*args, "--quiet"])
    assert r.exit_code == 0 and r.stdout == "" and r.stderr == "", r.stderr
    # a refused command still ends with its one line: no progress before the work
    r = runner.invoke(app, ["exact", str(WAVE), "--band", "1e13", "--json", "--no-plot",
                            "--out", str(tmp_path / "f")])
    assert r.exit_code == 2
    assert r.stderr.splitlines() == [json.loads(r.stdout)["error"]], r.stderr
