"""The compiled core against the Python loop: the same runs, the same errors.

Every shipped scenario runs on both backends and the trajectories must agree
to 1e-10 relative (each series against its own largest magnitude). Encoders
are the exception that proves the rule: a reading rounds to a whole count, so
two implementations that differ by 1e-15 in an angle read different counts
once in a while, and from then on their runs differ by a count's effect. The
quantized scenarios are therefore compared to 1e-10 with the quantization
off. With it on, until the first reading that differs by a count, both
controllers see the same readings to the bit, so nothing corrects a
difference smaller than a count: the plants' 1e-15 differences grow as in
open loop (to 5e-10 in 5 s on physical_impact); they are compared to 1e-8
there, and their tracking metrics must still agree closely.

Without the core (no compiler, or MOBMAN_PIN_CORE=off) these tests skip;
with MOBMAN_PIN_REQUIRE_CORE=1 (set by .ci/run) they fail instead.
"""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from twins import require_core

from mobman_pin.common.interrupts import handle_signals
from mobman_pin.compiled import bridge as core
from mobman_pin.exceptions import ParameterError, SimulationError
from mobman_pin.results import result as results
from mobman_pin.results.metrics import tracking_metrics
from mobman_pin.scenario.experiment import build, run
from mobman_pin.scenario.files import load_scenario, shipped_scenario, shipped_scenarios
from mobman_pin.sim.plant import simulate

require_core()

TOLERANCE = 1e-10
QUANTIZED_TOLERANCE = 1e-8
#: The friction torque series: its smooth sign has a slope F / w_s = 30 N m s/rad
#: at rest, which turns eta's 2e-12 differences into 1e-10 of its own scale.
FRICTION_TOLERANCE = 1e-9
#: Every series but time (results.SERIES, which the core writes).
SERIES = tuple(name for name in results.SERIES if name != "t")


def both(name_or_scenario, overrides=()):
    scenario = (
        load_scenario(shipped_scenario(name_or_scenario), list(overrides))
        if isinstance(name_or_scenario, str)
        else name_or_scenario
    )
    return run(scenario, backend="python"), run(scenario, backend="compiled")


def relative_differences(a, b, upto=None):
    out = {}
    for name in SERIES:
        x, y = getattr(a, name)[:upto], getattr(b, name)[:upto]
        if x.size == 0:
            continue
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = max(np.nanmax(np.abs(x)), 1e-300)
        out[name] = float(np.nanmax(np.abs(x - y)) / scale)
    return out


def assert_same(a, b, upto=None, tolerance=TOLERANCE):
    assert (a.backend, b.backend) == ("python", "compiled")
    assert len(a) == len(b) and a.message == b.message
    worst = relative_differences(a, b, upto)
    friction = worst.pop("friction", 0.0)
    assert max(worst.values()) < tolerance, worst
    assert friction < max(tolerance, FRICTION_TOLERANCE), friction


def printed(result, window):
    """The digits `mobman reproduce` prints for a run (errors in mm, torques in N m)."""
    m = tracking_metrics(result, window)
    return (
        [f"{1e3 * v:.3f}" for v in (m.max_abs_ex, m.max_abs_ey, m.rms_ex, m.rms_ey, m.max_abs_ez, m.rms_ez)]
        + [f"{v:.2f}" for v in m.peak_tau]
        + [f"{v:.1f}" for v in m.peak_tau_all]
        + [f"{m.torque_noise:.3f}"]
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "name, form",
    [
        ("paper_vibratory", "off"),
        ("paper_vibratory", "momentum"),
        ("paper_vibratory", "literal"),
        ("paper_impact", "momentum"),
        ("paper_impact", "literal"),
    ],
)  # PD once: the same path on both
def test_the_paper_runs_agree_and_print_the_same_table(name, form):
    """The reproduction's PD-DOB runs (momentum form) over their whole 30 s;
    the other forms through 13 s (the first impact is at 12 s)."""
    python, compiled = both(name, [f"observer.form={form}"] + ([] if form == "momentum" else ["duration=13.0"]))
    assert_same(python, compiled)
    window = load_scenario(shipped_scenario(name)).timing.window_start
    assert printed(python, window) == printed(compiled, window)


@pytest.mark.slow
def test_tiago_agrees_and_prints_the_same_table():
    python, compiled = both("tiago_circle")
    assert_same(python, compiled)
    window = load_scenario(shipped_scenario("tiago_circle")).timing.window_start
    assert printed(python, window) == printed(compiled, window)


@pytest.mark.parametrize("name", ["physical_impact", "physical_combined"])
def test_the_physical_robot_agrees_without_quantization(name):
    """Every part of the physical robot, quantization aside, over the first 13 s
    (the start and the first impact, at 12 s; the whole run is the next test's, up to a count)."""
    python, compiled = both(name, ["sensors.counts=0", "duration=13.0"])
    assert_same(python, compiled)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["physical_impact", "physical_combined"])
def test_the_physical_robot_agrees_until_a_reading_differs_by_a_count(name):
    python, compiled = both(name)
    step = 2 * np.pi / 2**17
    differs = np.abs(python.q_measured - compiled.q_measured).max(axis=1) > step / 2
    first = int(np.argmax(differs)) if differs.any() else len(python)
    assert first > 1000, f"a count differs already at t = {python.t[first]} s"
    assert_same(python, compiled, upto=first, tolerance=QUANTIZED_TOLERANCE)
    window = load_scenario(shipped_scenario(name)).timing.window_start
    a, b = tracking_metrics(python, window).as_dict(), tracking_metrics(compiled, window).as_dict()
    for key in ("rms_norm", "max_abs_ex", "max_abs_ey"):
        assert b[key] == pytest.approx(a[key], rel=0.05), (key, a[key], b[key])


@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_the_rebuilt_cpp_model_is_pinocchios(which, request):
    """The core's model, rebuilt from the Python model's joints, placements
    and inertias (mobman_pin/compiled/bridge.py), gives Pinocchio's M, C v + g and end
    effector at random states; so does a perturbed plant's."""
    import pinocchio as pin
    from conftest import random_state

    from mobman_pin.model.uncertainty import ModelUncertainty

    robot = request.getfixturevalue(which)
    rng = np.random.default_rng(3)
    for model_robot in (robot, ModelUncertainty(1.3, 0.7, 0.5).apply(robot)):
        compiled, data = core.robot(model_robot), model_robot.create_data()
        for _ in range(10):
            q, _ = random_state(model_robot, rng)
            v = rng.standard_normal(model_robot.model.nv)
            M, b = compiled.mass_and_bias(q, v)
            np.testing.assert_allclose(M, pin.crba(model_robot.model, data, q), rtol=0, atol=1e-12)
            np.testing.assert_allclose(b, pin.nonLinearEffects(model_robot.model, data, q, v), rtol=0, atol=1e-10)
            np.testing.assert_allclose(
                compiled.end_effector_position(q), model_robot.end_effector_position(q), rtol=0, atol=1e-14
            )


@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_the_observers_drift_without_the_coriolis_matrix_is_pinocchios(which, request):
    """The core computes C(q, v)^T v - g(q) in O(n) from the outputs'
    kinematics (cpp/robot.cpp); Pinocchio's Coriolis matrix is the reference,
    at random states and velocities that need not satisfy the constraints."""
    import pinocchio as pin
    from conftest import random_state

    robot = request.getfixturevalue(which)
    compiled, data = core.robot(robot), robot.create_data()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, _ = random_state(robot, rng)
        v = 2.0 * rng.standard_normal(robot.model.nv)
        expected = pin.computeCoriolisMatrix(robot.model, data, q, v).T @ v - pin.computeGeneralizedGravity(
            robot.model, data, q
        )
        assert np.allclose(compiled.momentum_drift(q, v), expected, rtol=0, atol=1e-12 * np.abs(expected).max())


def test_every_shipped_scenario_is_covered_above():
    assert set(shipped_scenarios()) == {
        "paper_vibratory",
        "paper_impact",
        "physical_impact",
        "physical_combined",
        "tiago_circle",
    }


@pytest.mark.parametrize(
    "overrides",
    [
        ["reference.kind=figure_eight", "duration=4"],
        ["reference.kind=line", "duration=4", "disturbance.kind=none"],
        [
            "sensors.enabled=true",
            "sensors.counts=0",
            "sensors.position_noise=1e-4",
            "sensors.velocity_noise=1e-3",
            "sensors.pose=external",
            "sensors.pose_noise=[1e-3, 1e-3, 1e-3]",
            "sensors.delay=2",
            "duration=3",
            "observer.order=2",
        ],
        ["actuators.limits=[3.0, 3.0, 2.0, 2.0]", "actuators.lag=0.01", "friction.coulomb=0.2", "duration=4"],
        ["dt_plant=0.00025", "duration=2"],
    ],
)
def test_the_other_parts_agree(overrides):
    assert_same(*both("paper_impact", overrides))


def test_a_pose_output_on_tiago_agrees():
    assert_same(*both("tiago_circle", ["task.output=pose", "duration=3"]))


def test_a_divergence_stops_both_at_the_same_sample_with_the_same_error():
    scenario = load_scenario(shipped_scenario("paper_impact"), ["disturbance.amplitude=1e7", "duration=20"])
    errors = {}
    for backend in ("python", "compiled"):
        with pytest.raises(SimulationError) as info:
            run(scenario, backend=backend)
        errors[backend] = info.value
    python, compiled = errors["python"], errors["compiled"]
    assert str(python) == str(compiled) and "diverged" in str(python)
    assert python.result.partial and compiled.result.partial
    assert len(python.result) == len(compiled.result) > 0
    assert compiled.result.backend == "compiled"


@pytest.mark.parametrize(
    "bad",
    [
        {"q0": "wrong length"},
        {"q0": "unnormalized"},
        {"eta0": [np.nan, 0.0, 0.0, 0.0]},
        {"duration": -1.0},
        {"duration": float("inf")},
        {"dt_control": 1e-3, "dt_plant": 3e-4},
        {"dt_control": 0.0},
        {"disturbance": lambda t: [1.0, 2.0]},
    ],
)
def test_bad_input_is_refused_the_same_way_before_the_core_runs(bad):
    bad = dict(bad)
    setup = build(load_scenario(shipped_scenario("paper_impact"), ["duration=0.1"]))
    q0 = {"wrong length": setup.q0[:-1], "unnormalized": 1.1 * setup.q0}.get(bad.pop("q0", None), setup.q0)
    eta0 = bad.pop("eta0", setup.eta0)
    duration = bad.pop("duration", 0.1)
    options = {"disturbance": setup.disturbance, **bad}
    messages = {}
    for backend in ("python", "compiled"):
        with pytest.raises(Exception) as info:
            simulate(setup.plant, q0, eta0, duration, setup.controller, backend=backend, **options)
        messages[backend] = (type(info.value), str(info.value))
    assert messages["python"] == messages["compiled"]
    assert messages["python"][0].__module__ == "mobman_pin.exceptions"


def test_compiled_refuses_what_it_does_not_implement(robot):
    setup = build(load_scenario(shipped_scenario("paper_impact"), ["duration=0.1"]))

    def policy(t, q, eta):  # a user-written policy
        return setup.controller(t, q, eta)

    with pytest.raises(ParameterError, match="backend.*user-written policy"):
        simulate(setup.plant, setup.q0, setup.eta0, 0.1, policy, backend="compiled")
    with pytest.raises(ParameterError, match="backend.*disturbance"):
        simulate(
            setup.plant, setup.q0, setup.eta0, 0.1, setup.controller, disturbance=lambda t: 0.1, backend="compiled"
        )
    with pytest.raises(ParameterError, match="backend"):
        simulate(setup.plant, setup.q0, setup.eta0, 0.1, setup.controller, backend="fortran")
    auto = simulate(setup.plant, setup.q0, setup.eta0, 0.1, policy)  # auto: the compiled plant calls it back
    assert auto.backend == "compiled" and auto.backend_reason.startswith("compiled plant, Python policy")
    assert not auto.partial


def test_auto_uses_the_core_and_the_json_says_so():
    result = run(load_scenario(shipped_scenario("paper_impact"), ["duration=0.5"]))
    assert result.backend == "compiled" and result.metadata["backend"] == "compiled"


def test_without_the_core_auto_runs_python_and_compiled_is_refused(python_only):
    scenario = load_scenario(shipped_scenario("paper_impact"), ["duration=0.2"])
    assert run(scenario).backend == "python"
    with pytest.raises(ParameterError, match="turned off"):
        run(scenario, backend="compiled")


def interrupted_run(overrides, signum):
    """A compiled run of paper_impact with overrides, sent signum by another
    process 0.5 s after the core started: (the partial result, the seconds
    from the signal to the loop's stop). The sender prints when it sent
    (the same clock here); the loop has stopped when it hands the
    controller's state back (``bridge.write_back``, the first thing after
    the slices end): what simulate() does with the partial result afterwards
    (its record, health and ground series) is not part of stopping."""
    scenario = load_scenario(shipped_scenario("paper_impact"), overrides)
    setup = build(scenario)
    sender = {}

    def progress(t):  # the core is running: the signal comes 0.5 s later
        if not sender:
            code = (
                f"import os, time; time.sleep(0.5); t = time.time(); os.kill({os.getpid()}, {int(signum)}); "
                "print(repr(t))"
            )
            sender["proc"] = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)

    stopped = []
    write_back = core.write_back

    def noting_the_stop(*args):
        stopped.append(time.time())
        write_back(*args)

    with handle_signals(), pytest.MonkeyPatch.context() as patch:
        patch.setattr(core, "write_back", noting_the_stop)
        result = simulate(
            setup.plant,
            setup.q0,
            setup.eta0,
            scenario.timing.duration,
            setup.controller,
            disturbance=setup.disturbance,
            dt_plant=scenario.timing.dt_plant,
            backend="compiled",
            progress=progress,
        )
    out, _ = sender["proc"].communicate(timeout=30)
    assert sender["proc"].returncode == 0
    assert result.partial and result.message.startswith("interrupted at t = ") and result.backend == "compiled"
    assert len(stopped) == 1
    return result, stopped[0] - float(out)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_compiled_run_within_a_tenth_of_a_second(signum):
    result, latency = interrupted_run(["duration=2000"], signum)  # about 15 s compiled
    assert 0 < len(result) < 2_000_001
    assert np.all(np.isfinite(result.q)) and result.t[-1] == pytest.approx((len(result) - 1) * 1e-3)
    assert latency < 0.1, latency


def test_sigterm_stops_a_compiled_run_inside_a_long_control_period():
    """dt_plant = 1e-8 s: 10^5 plant steps (about 0.4 s) per control period,
    the most allowed; the core reads the clock after every plant step."""
    result, latency = interrupted_run(["duration=10", "dt_plant=1e-8"], signal.SIGTERM)
    assert 0 < len(result) < 10
    assert latency < 0.1, latency


@pytest.mark.slow
def test_sigterm_on_the_command_line_keeps_the_partial_compiled_run(tmp_path):
    from processes import signal_when_busy

    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "simulate",
            str(shipped_scenario("paper_impact")),
            "--set",
            "duration=2000",
            "--backend",
            "compiled",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    signal_when_busy(proc, signal.SIGTERM, cpu=3.0)  # the imports take about 2 s: a second into the run
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    from mobman_pin.results.result import SimulationResult

    saved = SimulationResult.load(tmp_path / "paper_impact_partial.npz")
    assert saved.partial and saved.backend == "compiled" and len(saved) > 100
