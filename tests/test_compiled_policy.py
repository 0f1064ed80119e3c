"""A Python policy on the compiled plant: the core calls it back once per
control sample (backend="auto"), and the run is the Python loop's to 1e-10,
its recorded series included, with or without the physical robot's sensors,
actuators and friction; its errors and Ctrl-C end the run as there."""

import os

import numpy as np
import pytest

from mobman_pin.compiled import bridge as core
from mobman_pin.control.controller import DecouplingController
from mobman_pin.control.policy import ControlStep
from mobman_pin.exceptions import SimulationError
from mobman_pin.results.result import SERIES
from mobman_pin.scenario.experiment import build
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.sim.plant import simulate

pytestmark = pytest.mark.skipif(
    not core.available() and os.environ.get("MOBMAN_PIN_REQUIRE_CORE") != "1",
    reason=f"the compiled core is not usable: {core.status()}",
)


class Clipped(DecouplingController):
    """The decoupling controller with its torque clipped to +-2 N m."""

    def compute(self, t, q, eta):
        step = super().compute(t, q, eta)
        step.tau = np.clip(step.tau, -2.0, 2.0)
        return step

    __call__ = compute


class PD:
    """A joint-space PD on the arm, a damper on the wheels: torques (k,)."""

    def __init__(self, robot, kp=20.0, kd=4.0):
        self.robot, self.kp, self.kd = robot, kp, kd

    def __call__(self, t, q, eta):
        angles = self.robot.joint_positions(q)[2:]
        tau = -self.kd * eta
        tau[2:] += self.kp * (0.3 * np.sin(t) - angles)
        return tau


class WithOutputs(PD):
    """A PD returning a ControlStep with outputs, a planar ee_des and an estimate."""

    def __call__(self, t, q, eta):
        tau = super().__call__(t, q, eta)
        angles = self.robot.joint_positions(q)[2:]
        return ControlStep(
            tau=tau,
            y=angles.copy(),
            y_des=np.full(len(angles), 0.3 * np.sin(t)),
            ee_des=np.array([np.cos(t), np.sin(t)]),
            d_hat=0.01 * eta,
        )


class Applied(PD):
    """A PD that feeds back the torque the plant got (observe_applied) and resets."""

    def reset(self):
        self.last = None
        self.seen = 0

    def observe_applied(self, tau):
        self.last = np.array(tau)
        self.seen += 1

    def __call__(self, t, q, eta):
        tau = super().__call__(t, q, eta)
        return tau if self.last is None else tau + 0.1 * self.last


def setup_of(name="paper_impact", duration="0.3"):
    scenario = load_scenario(shipped_scenario(name), [f"duration={duration}", "metrics_start=0.0"])
    return scenario, build(scenario)


def run(scenario, setup, policy, backend, **options):
    return simulate(
        setup.plant,
        setup.q0,
        setup.eta0,
        scenario.timing.duration,
        policy,
        dt_control=scenario.timing.dt_control,
        dt_plant=scenario.timing.dt_plant,
        disturbance=setup.disturbance,
        sensors=scenario.sensors,
        actuators=scenario.actuators,
        friction=scenario.friction,
        backend=backend,
        **options,
    )


def policies(setup):
    c = setup.controller
    return {
        "pd": PD(setup.plant),
        "clipped": Clipped(c.robot, c.reference, outputs=c.outputs, observer=c.observer),
        "outputs": WithOutputs(setup.plant),
        "applied": Applied(setup.plant),
    }


def assert_close(a, b, tol=1e-10):
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.array_equal(np.isnan(x), np.isnan(y)), name
        scale = max(1.0, float(np.nanmax(np.abs(x)))) if x.size and not np.isnan(x).all() else 1.0
        assert np.allclose(x, y, rtol=0, atol=tol * scale, equal_nan=True), name


@pytest.mark.parametrize("which", ["pd", "clipped", "outputs", "applied"])
@pytest.mark.parametrize("name", ["paper_impact", "physical_combined"])
def test_a_python_policy_on_the_compiled_plant_is_the_python_loop(which, name):
    scenario, setup = setup_of(name)
    python = run(scenario, setup, policies(setup)[which], "python")
    compiled = run(scenario, setup, policies(setup)[which], "auto")
    assert python.backend == "python"
    assert compiled.backend == "compiled", compiled.backend_reason
    assert compiled.backend_reason.startswith("compiled plant, Python policy: the policy ")
    assert not compiled.partial and compiled.samples == python.samples
    assert_close(compiled, python)
    if name == "physical_combined":  # the sensors' readings are what the policy saw
        assert compiled.q_measured.shape[1] and not np.array_equal(compiled.q_measured, compiled.q)


def test_the_control_step_series_are_recorded_as_given():
    scenario, setup = setup_of("physical_combined")
    result = run(scenario, setup, WithOutputs(setup.plant), "auto")
    assert result.backend == "compiled"
    assert result.y.shape == (result.t.size, setup.plant.k - 2)
    assert np.allclose(result.y_des, 0.3 * np.sin(result.t)[:, None], rtol=0, atol=1e-15)
    assert np.allclose(result.ee_des[:, 0], np.cos(result.t)) and np.isnan(result.ee_des[:, 2]).all()
    assert np.allclose(result.d_hat, 0.01 * result.eta_measured, rtol=0, atol=1e-15)
    assert not np.array_equal(result.tau, result.tau_commanded)  # the actuators' lag is between them
    plain = run(scenario, setup, PD(setup.plant), "auto")
    assert plain.y.shape == (plain.t.size, 0) and not plain.d_hat.any() and np.isnan(plain.ee_des).all()


def test_observe_applied_is_called_once_per_sample_after_a_reset():
    scenario, setup = setup_of()
    policy = Applied(setup.plant)
    first = run(scenario, setup, policy, "auto")
    assert policy.seen == first.samples
    assert np.array_equal(policy.last, first.tau[-1])
    second = run(scenario, setup, policy, "auto")  # reset: the same run again
    assert np.array_equal(first.tau, second.tau)


def test_decimated_runs_and_a_window_boundary_agree(monkeypatch):
    from mobman_pin.sim import rolling as simulator

    monkeypatch.setattr(simulator, "WINDOW_SAMPLES", 64)
    scenario, setup = setup_of("physical_combined")
    python = run(scenario, setup, WithOutputs(setup.plant), "python", record_every=7)
    compiled = run(scenario, setup, WithOutputs(setup.plant), "auto", record_every=7)
    assert compiled.backend == "compiled"
    assert_close(compiled, python)
    for name in ("rms_norm", "max_abs_ex", "peak_tau_all", "torque_noise"):
        assert np.allclose(getattr(compiled.metrics, name), getattr(python.metrics, name), rtol=1e-10, atol=1e-14), name


class Failing(PD):
    def __init__(self, robot, at, error):
        super().__init__(robot)
        self.at, self.error = at, error

    def __call__(self, t, q, eta):
        if t >= self.at:
            raise self.error
        return super().__call__(t, q, eta)


def test_an_exception_of_the_policy_propagates_as_in_the_python_loop():
    scenario, setup = setup_of()
    for backend in ("python", "auto"):
        with pytest.raises(ZeroDivisionError, match="boom"):
            run(scenario, setup, Failing(setup.plant, 0.1, ZeroDivisionError("boom")), backend)
    errors = {}
    for backend in ("python", "auto"):
        with pytest.raises(SimulationError, match="policy gave up") as caught:
            run(scenario, setup, Failing(setup.plant, 0.1, SimulationError("policy gave up", 0.1, "tau")), backend)
        errors[backend] = caught.value.result
    assert errors["auto"].backend == "compiled" and errors["auto"].partial
    assert errors["auto"].samples == errors["python"].samples == 100
    assert_close(errors["auto"], errors["python"])


def test_bad_torques_fail_as_in_the_python_loop():
    scenario, setup = setup_of()
    k = setup.plant.k

    def nan_at(t, q, eta):
        return np.full(k, np.nan) if t > 0.05 else np.zeros(k)

    def misshaped(t, q, eta):
        return [0.0] * (k + 1) if t > 0.05 else [0] * k  # a list of ints first: converted

    for policy in (nan_at, misshaped):
        messages = {}
        for backend in ("python", "auto"):
            with pytest.raises(SimulationError, match="non-finite or misshaped") as caught:
                run(scenario, setup, policy, backend)
            messages[backend] = (str(caught.value), caught.value.result.samples)
        assert messages["auto"] == messages["python"]


def test_ctrl_c_inside_the_policy_stops_the_run_as_a_partial_result():
    scenario, setup = setup_of()
    results = {
        backend: run(scenario, setup, Failing(setup.plant, 0.2, KeyboardInterrupt()), backend)
        for backend in ("python", "auto")
    }
    assert results["auto"].backend == "compiled"
    for result in results.values():
        assert result.partial and result.message == "interrupted at t = 0.2000 s" and result.samples == 200
    assert_close(results["auto"], results["python"])


def test_python_is_still_python_and_compiled_still_refuses_a_user_policy():
    from mobman_pin.exceptions import ParameterError

    scenario, setup = setup_of()
    assert run(scenario, setup, PD(setup.plant), "python").backend == "python"
    with pytest.raises(ParameterError, match="backend.*PD"):
        run(scenario, setup, PD(setup.plant), "compiled")
    # a component of the plant without a twin: the Python loop, which says so
    result = simulate(setup.plant, setup.q0, setup.eta0, 0.05, PD(setup.plant), disturbance=lambda t: 0.0)
    assert result.backend == "python" and "disturbance" in result.backend_reason


class Signalling(PD):
    """A PD that sends its own process a signal at t = 0.2 s (Ctrl-C or SIGTERM from outside)."""

    def __init__(self, robot, signum):
        super().__init__(robot)
        self.signum = signum

    def __call__(self, t, q, eta):
        if abs(t - 0.2) < 1e-9:
            os.kill(os.getpid(), self.signum)
        return super().__call__(t, q, eta)


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_a_signal_stops_a_called_back_run_as_a_partial_result(signame):
    import signal

    from mobman_pin.common.interrupts import handle_signals

    scenario, setup = setup_of(duration="2.0")
    with handle_signals():
        result = run(scenario, setup, Signalling(setup.plant, getattr(signal, signame)), "auto")
    assert result.backend == "compiled" and result.partial
    assert result.message.startswith("interrupted at t = ")
    assert 200 <= result.samples < 2001  # stopped at the signal, not at the end
