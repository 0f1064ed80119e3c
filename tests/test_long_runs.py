"""Long runs: their memory is estimated before anything is allocated and
refused with a way out when it would not fit; record_every keeps every Nth
sample while the metrics still see every one, on both backends."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mobman_pin.cli import main
from mobman_pin.common.budget import BUDGET_ENV, MemoryBudgetError
from mobman_pin.compiled import bridge as core
from mobman_pin.exceptions import ParameterError, ScenarioError
from mobman_pin.results.metrics import tracking_metrics
from mobman_pin.scenario.experiment import build, run
from mobman_pin.scenario.files import (
    load_scenario,
    scenario_digest,
    scenario_from_table,
    scenario_table,
    shipped_scenario,
    with_values,
)
from mobman_pin.scenario.records import Timing
from mobman_pin.sim import rolling as simulator
from mobman_pin.sim.plant import simulate
from mobman_pin.sim.rolling import run_bytes

needs_core = pytest.mark.skipif(not core.available(), reason=f"the compiled core is not usable: {core.status()}")

#: Metrics that are maxima (exact whatever the chunks) and sums of squares
#: (exact to the summation's rounding).
MAXIMA = ("max_abs_ex", "max_abs_ey", "max_abs_ez", "peak_tau", "peak_tau_all")
SUMS = ("rms_ex", "rms_ey", "rms_norm", "rms_ez")


def impact(*overrides):
    return load_scenario(shipped_scenario("paper_impact"), list(overrides))


@pytest.fixture
def setup():
    return build(impact("duration=0.1"))


# ------------------------------------------------------------ the estimate
@pytest.mark.parametrize("backend", ["python", "auto"])
def test_a_run_too_long_for_the_budget_is_refused_before_it_starts(setup, monkeypatch, backend):
    monkeypatch.setenv(BUDGET_ENV, "50M")
    calls = []

    def policy(t, q, eta):
        calls.append(t)
        return setup.controller(t, q, eta)

    with pytest.raises(MemoryBudgetError) as info:
        simulate(
            setup.plant,
            setup.q0,
            setup.eta0,
            1000.0,
            policy if backend == "python" else setup.controller,
            disturbance=setup.disturbance,
            backend=backend,
        )
    message = str(info.value)
    assert "a run of 1000 s" in message and "1000001 samples" in message and "50.0 MB" in message, message
    assert "record_every" in message and info.value.needed > 50 * 2**20 and not calls
    # the same run fits when it keeps every 100th sample, and so does a shorter one
    assert run_bytes(setup.plant, 1000001, 100, False, 0, 1e-3) < 50 * 2**20
    result = simulate(
        setup.plant, setup.q0, setup.eta0, 0.5, setup.controller, disturbance=setup.disturbance, backend=backend
    )
    assert len(result) == 501


def test_the_estimate_counts_every_series_and_the_sensors_noise(robot):
    plain, measured = run_bytes(robot, 1000, 1, False, 0, 1e-3), run_bytes(robot, 1000, 1, True, 11, 1e-3)
    result = simulate(robot, robot.configuration(0, 0, 0, [0.0] * 4), np.zeros(4), 0.999, lambda t, q, e: np.zeros(4))
    recorded = sum(getattr(result, name).nbytes for name in simulator.SERIES)
    assert plain > recorded  # the record (y, y_des are empty here) and the metrics' arrays
    assert measured - plain == 1000 * 8 * (robot.model.nq + robot.k + 11)


def test_a_hundred_thousand_seconds_fit_in_a_gigabyte_when_every_hundredth_sample_is_kept(robot):
    n = 100_000_001
    assert run_bytes(robot, n, 1, True, 11, 1e-3) > 60 * 2**30
    assert run_bytes(robot, n, 100, True, 11, 1e-3) < 2**30


def test_the_command_line_refuses_it_in_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(BUDGET_ENV, "50M")
    out = tmp_path / "runs"
    status = main(
        ["simulate", str(shipped_scenario("paper_impact")), "--set", "duration=100000", "--out", str(out), "--quiet"]
    )
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and err.startswith("mobman: error: a run of 100000 s"), err
    assert not out.exists() or not any(out.iterdir())


# ----------------------------------------------------------- record_every
@pytest.mark.parametrize("value", [0, -3, 1.5, True, "10"])
def test_record_every_must_be_a_whole_number_of_samples(value):
    with pytest.raises(ParameterError, match="record_every"):
        Timing(record_every=value)
    with pytest.raises(ScenarioError, match="record_every"):
        impact(f"record_every={value!r}" if isinstance(value, str) else f"record_every={str(value).lower()}")


def test_record_every_is_in_the_resolved_scenario_only_when_it_is_not_one():
    assert "record_every" not in scenario_table(impact())
    decimated = impact("record_every=10")
    assert scenario_table(decimated)["record_every"] == 10 and scenario_digest(decimated) != scenario_digest(impact())
    assert scenario_from_table(scenario_table(decimated)).timing == decimated.timing


def assert_same_metrics(full, decimated, noise_tolerance):
    a, b = full.as_dict(), decimated.as_dict()
    for key in MAXIMA:
        assert np.array_equal(a[key], b[key], equal_nan=True), key
    for key in SUMS:
        assert b[key] == pytest.approx(a[key], rel=1e-12, nan_ok=True), key
    assert b["torque_noise"] == pytest.approx(a["torque_noise"], rel=noise_tolerance)


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=needs_core)])
def test_a_decimated_run_keeps_every_nth_sample_and_measures_every_sample(backend, monkeypatch):
    """8 s in windows of 2500 samples (the folds and the kept rows cross
    their boundaries), metrics from 4 s."""
    monkeypatch.setattr(simulator, "WINDOW_SAMPLES", 2500)
    full, decimated = (run(impact("duration=8", f"record_every={n}"), backend=backend) for n in (1, 10))
    assert full.backend == decimated.backend == backend
    assert len(full) == 8001 and len(decimated) == 801 and decimated.samples == full.samples == 8001
    for name in simulator.SERIES:
        assert np.array_equal(getattr(decimated, name), getattr(full, name)[::10], equal_nan=True), name
    assert full.metrics is None and full.metadata["metrics"]["window_start"] == 4.0
    assert_same_metrics(tracking_metrics(full, 4.0), decimated.metrics, noise_tolerance=1e-3)
    assert tracking_metrics(decimated, 4.0) is decimated.metrics  # not the decimated record's
    with pytest.raises(ParameterError, match="window_start = 2.*every Nth sample.*t >= 4 s"):
        tracking_metrics(decimated, 2.0)
    assert decimated.metadata["metrics"]["max_abs_ex"] == full.metadata["metrics"]["max_abs_ex"]
    assert decimated.metadata["simulated_time_s"] == full.metadata["simulated_time_s"] == 8.0


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=needs_core)])
def test_an_interrupted_decimated_run_keeps_what_it_measured(backend, monkeypatch):
    monkeypatch.setattr(simulator, "WINDOW_SAMPLES", 300)
    setup = build(impact("duration=5"))

    def progress(t):
        if t >= 1.0:
            raise KeyboardInterrupt

    result = simulate(
        setup.plant,
        setup.q0,
        setup.eta0,
        5.0,
        setup.controller,
        disturbance=setup.disturbance,
        backend=backend,
        record_every=10,
        progress=progress,
    )
    assert result.partial and 1000 <= result.samples < 5001
    assert len(result) == -(-result.samples // 10) and result.t[-1] == pytest.approx((len(result) - 1) * 1e-2)
    assert result.metrics is not None and np.all(np.isfinite(result.q))
    fresh = build(impact("duration=5"))
    full = simulate(
        fresh.plant,
        fresh.q0,
        fresh.eta0,
        (result.samples - 1) * 1e-3,
        fresh.controller,
        disturbance=fresh.disturbance,
        backend=backend,
    )
    assert full.samples == result.samples
    assert tracking_metrics(full, 0.0).max_abs_ex == result.metrics.max_abs_ex


@needs_core
def test_both_backends_agree_on_a_decimated_run_with_noisy_sensors(monkeypatch):
    """The sensors' noise is drawn window by window for the core, in the
    Python loop's order: the same seed gives the same run."""
    monkeypatch.setattr(simulator, "WINDOW_SAMPLES", 700)
    scenario = impact(
        "duration=3",
        "record_every=7",
        "sensors.enabled=true",
        "sensors.counts=0",
        "sensors.position_noise=1e-4",
        "sensors.velocity_noise=1e-3",
        "sensors.pose=external",
        "sensors.pose_noise=[1e-3, 1e-3, 1e-3]",
        "sensors.delay=2",
    )
    python, compiled = run(scenario, backend="python"), run(scenario, backend="compiled")
    assert len(python) == len(compiled) == 429
    for name in simulator.SERIES:
        x, y = getattr(python, name), getattr(compiled, name)
        if x.size:
            scale = max(np.nanmax(np.abs(x)), 1e-300)
            assert np.nanmax(np.abs(x - y)) / scale < 1e-10, name
    a, b = python.metrics.as_dict(), compiled.metrics.as_dict()
    for key in (*MAXIMA, *SUMS, "torque_noise"):
        assert np.allclose(a[key], b[key], rtol=1e-9, atol=0, equal_nan=True), key


@needs_core
@pytest.mark.parametrize("name", ["paper_impact", "physical_impact"])
def test_the_streaming_torque_noise_stays_near_the_whole_window_value(name):
    """Over 60 s (50 s of window: five segments of 10 s) the segmented
    high-pass is within 1e-3 of the whole-window one (measured: 1.4e-6 on
    paper_impact, 1e-4 on physical_impact, whose encoders make the noise)."""
    scenario = load_scenario(shipped_scenario(name), ["duration=60"])
    full, decimated = (run(with_values(scenario, {"record_every": n}), backend="compiled") for n in (1, 10))
    exact, streamed = full.metadata["metrics"]["torque_noise"], decimated.metrics.torque_noise
    assert exact > 0 and abs(streamed - exact) < 1e-3 * exact, (exact, streamed)


@pytest.mark.slow
@needs_core
def test_a_long_compiled_run_stays_small_in_memory():
    """1000 s at record_every = 50 in a child process: its peak RSS stays
    under 300 MB, where keeping every sample would take 0.4 GB for the
    record alone (measured at 2000 s: 188 MB, and 170 MB for a run of 1 s:
    the imports). The child reports its own peak, VmHWM, as it ends: Linux
    carries ru_maxrss over exec, so getrusage would count this test
    process's own size at the fork."""
    code = (
        "from pathlib import Path; from mobman_pin.scenario.experiment import run;"
        " from mobman_pin.scenario.files import load_scenario;"
        f"r = run(load_scenario({str(shipped_scenario('paper_impact'))!r}, ['duration=1000', 'record_every=50']),"
        " backend='compiled'); assert len(r) == 20001 and r.samples == 1000001, (len(r), r.samples);"
        " peak = [l.split()[1] for l in Path('/proc/self/status').read_text().splitlines() if l.startswith('VmHWM')];"
        " print(r.metrics.max_abs_ex, peak[0])"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert proc.returncode == 0, proc.stderr
    error, peak = proc.stdout.split()
    assert int(peak) < 300 * 1024, peak  # [KB]
    assert 0 < float(error) < 0.1


def test_record_every_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "runs"
    status = main(
        [
            "simulate",
            str(shipped_scenario("paper_impact")),
            "--set",
            "duration=2",
            "--record-every",
            "10",
            "--backend",
            "python",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert status == 0, capsys.readouterr().err
    summary = json.loads((out / "paper_impact.json").read_text())
    assert summary["scenario"]["record_every"] == 10 and summary["samples_simulated"] == 2001
    assert summary["simulated_time_s"] == 2.0
    status = main(["simulate", str(shipped_scenario("paper_impact")), "--record-every", "0", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "record_every = 0" in err, err


# ------------------------------------------------------- the plant step
def test_a_plant_step_so_small_that_a_period_is_absurd_is_refused():
    with pytest.raises(ParameterError, match=r"dt_plant = 1e-09.*1000000 plant steps.*at most 100000"):
        Timing(dt_plant=1e-9)
    Timing(dt_plant=1e-8)  # 10^5 steps per period: allowed
