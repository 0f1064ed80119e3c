"""Which loop runs: the registry of the compiled core's twins, by exact type.

A subclass of a shipped component may compute something else than the core
would: a policy's is called back in Python from the compiled plant under
backend="auto" (the result says why), another component's runs the Python
loop, and both are refused under backend="compiled"; both backends reset the policy first
and leave it in the state its run ended in, so one controller run twice
gives the same run on either.
"""

import copy
import json
import os

import numpy as np
import pytest

from mobman_pin.cli import main
from mobman_pin.compiled import bridge as core
from mobman_pin.control.controller import DecouplingController
from mobman_pin.control.references import Circle
from mobman_pin.exceptions import MobmanError, ParameterError
from mobman_pin.results.result import SERIES
from mobman_pin.scenario.experiment import build, run, save_run
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.sim import engine as backend
from mobman_pin.sim.disturbances import Combined, Impact, Vibratory
from mobman_pin.sim.plant import simulate

needs_core = pytest.mark.skipif(
    not core.available() and os.environ.get("MOBMAN_PIN_REQUIRE_CORE") != "1",
    reason=f"the compiled core is not usable: {core.status()}",
)


class ClippedController(DecouplingController):
    """The decoupling controller with its torque clipped to +-1 N m."""

    def compute(self, t, q, eta):
        step = super().compute(t, q, eta)
        step.tau = np.clip(step.tau, -1.0, 1.0)
        return step

    __call__ = compute


class Spiral(Circle):
    """A reference with settings for the core but no C++ branch."""

    def core_settings(self):
        return {**super().core_settings(), "kind": "spiral"}


def setup_of(overrides=("duration=0.3",), name="paper_impact"):
    return build(load_scenario(shipped_scenario(name), list(overrides)))


def clipped(setup):
    c = setup.controller
    return ClippedController(c.robot, c.reference, outputs=c.outputs, observer=c.observer)


def run_with(setup, policy, which, **options):
    return simulate(
        setup.plant, setup.q0, setup.eta0, 0.3, policy, disturbance=setup.disturbance, backend=which, **options
    )


def test_every_twin_is_a_type_and_a_subclass_of_each_has_none():
    setup = setup_of()
    assert backend.missing_twin(setup.controller, setup.disturbance) == ""
    for shipped in backend.TWINS:
        assert isinstance(shipped, type)
        sub = type(f"My{shipped.__name__}", (shipped,), {})
        assert type(sub) is type and sub not in backend.TWINS
    sub_disturbance = type("MyImpact", (Impact,), {})()
    why = backend.missing_twin(setup.controller, Combined((Vibratory(), sub_disturbance)))
    assert why.startswith("the disturbance MyImpact has no twin"), why
    why = backend.missing_twin(clipped(setup))
    assert "ClippedController" in why and "subclass" in why


@needs_core
def test_a_subclass_runs_on_the_compiled_plant_under_auto_and_says_why():
    setup = setup_of()
    result = run_with(setup, clipped(setup), "auto")
    assert result.backend == "compiled"
    assert result.backend_reason.startswith("compiled plant, Python policy: the policy ClippedController")
    assert "\n" not in result.backend_reason
    assert np.max(np.abs(result.tau)) <= 1.0  # the override ran (the core gives 60.8 N m)


def test_compiled_refuses_a_subclass_naming_it():
    setup = setup_of()
    with pytest.raises(ParameterError, match="backend.*ClippedController"):
        run_with(setup, clipped(setup), "compiled")


def test_a_reference_subclass_is_not_its_parent():
    setup = setup_of()
    c = setup.controller
    policy = DecouplingController(c.robot, Spiral(), outputs=c.outputs, observer=c.observer)
    with pytest.raises(ParameterError, match="the reference Spiral has no twin"):
        run_with(setup, policy, "compiled")


@needs_core
@pytest.mark.parametrize("which", ["auto", "compiled"])
def test_settings_the_core_has_no_branch_for_are_a_clear_error(which, monkeypatch):
    monkeypatch.setitem(backend.TWINS, Spiral, "PlanarReference (none)")  # registered, no C++ branch
    setup = setup_of()
    c = setup.controller
    policy = DecouplingController(c.robot, Spiral(), outputs=c.outputs, observer=c.observer)
    with pytest.raises(MobmanError, match=f"backend = '{which}'.*refused.*no reference spiral"):
        run_with(setup, policy, which)


def assert_identical(a, b):
    for name in SERIES:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


@pytest.mark.parametrize("which", ["python", pytest.param("compiled", marks=needs_core)])
def test_one_controller_run_twice_gives_the_same_run(which):
    setup = setup_of()
    first = run_with(setup, setup.controller, which)
    second = run_with(setup, setup.controller, which)
    assert first.backend == second.backend == which
    assert_identical(first, second)
    assert not np.any(second.d_hat[0]) and np.any(second.d_hat[1])  # the observer starts from zero again


@needs_core
def test_the_core_leaves_the_controller_and_observer_where_python_does():
    setup = setup_of(("duration=0.3",))
    run_with(setup, setup.controller, "python")
    c, o = setup.controller, setup.controller.observer
    python_state = (c._tau.copy(), o.estimate.copy(), o._previous_momentum_term.copy())
    compiled = run_with(setup, setup.controller, "compiled")
    assert compiled.backend == "compiled" and compiled.backend_reason == backend.COVERED
    for got, want in zip((c._tau, o.estimate, o._previous_momentum_term), python_state):
        assert np.allclose(got, want, rtol=1e-9, atol=1e-9 * np.max(np.abs(want))), (got, want)
    assert c.damped_samples == 0
    after = run_with(setup, setup.controller, "python")  # a Python run after a compiled one starts afresh
    assert after.backend == "python"
    assert np.allclose(after.tau, compiled.tau, rtol=0, atol=1e-9 * np.max(np.abs(compiled.tau)))


def test_without_the_core_the_reason_says_so(python_only):
    setup = setup_of()
    result = run_with(setup, setup.controller, "auto")
    assert result.backend == "python" and "not usable (turned off by the test)" in result.backend_reason
    assert run_with(setup, setup.controller, "python").backend_reason == backend.ASKED_FOR_PYTHON


def test_the_runs_json_records_the_reason(tmp_path):
    result = run(load_scenario(shipped_scenario("paper_impact"), ["duration=0.1"]), backend="python")
    paths = save_run(result, tmp_path, "r")
    assert json.loads(paths["json"].read_text())["backend_reason"] == backend.ASKED_FOR_PYTHON


def test_the_command_line_says_which_loop_runs(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text('name = "short"\nduration = 0.1\nmetrics_start = 0.0\n')
    assert main(["simulate", str(scenario), "--out", str(tmp_path), "--quiet", "--backend", "python", "--verbose"]) == 0
    assert f"short: {backend.ASKED_FOR_PYTHON}\n" in capsys.readouterr().out
    assert main(["compare", str(scenario), "--quiet", "--backend", "python"]) == 0
    assert "asked for" not in capsys.readouterr().out  # only with --verbose
    assert main(["info"]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("loop: "))
    assert (
        "components all have a C++ twin, and calls a user-written policy or subclass back in Python on the "
        "compiled plant)" in line
        if core.available()
        else "the Python loop runs every run)" in line
    ), line


# ------------------------------------------- what an exact type does not see
def _simulate(setup, backend_name="auto"):
    return simulate(
        setup.plant, setup.q0, setup.eta0, 0.3, setup.controller, disturbance=setup.disturbance, backend=backend_name
    )


@needs_core
def test_a_subclass_overriding_only_compute_is_honoured_on_both_backends():
    """The policy's call is its class's compute: a subclass that overrides
    compute alone (not __call__) clips the torque on either loop."""
    setup = setup_of()
    setup.controller.__class__ = type("OnlyCompute", (DecouplingController,), {"compute": clipped_compute})
    for name in ("auto", "python"):
        assert np.abs(_simulate(setup, name).tau).max() <= 1.0


def clipped_compute(self, t, q, eta):
    step = DecouplingController.compute(self, t, q, eta)
    step.tau = np.clip(step.tau, -1.0, 1.0)
    return step


@needs_core
def test_a_plant_or_nominal_model_of_another_type_runs_in_python():
    setup = setup_of()
    setup.plant.__class__ = type("OwnPlant", (type(setup.plant),), {})
    result = _simulate(setup)
    assert result.backend == "python" and "the plant OwnPlant has no twin" in result.backend_reason
    with pytest.raises(ParameterError, match="the plant OwnPlant has no twin"):
        _simulate(setup, "compiled")
    setup = setup_of()
    own = copy.copy(setup.controller.robot)
    own.__class__ = type("OwnModel", (type(own),), {})
    setup.controller.robot = own
    assert "the nominal model OwnModel has no twin" in backend.missing_twin(setup.controller)


@needs_core
def test_a_method_replaced_on_an_instance_is_not_run_as_its_type():
    """A controller whose method is replaced on the instance is called back
    in Python under auto (its own function runs) and refused by compiled."""
    setup = setup_of()
    python = _simulate(setup_of(), "python")
    original = setup.controller.desired
    setup.controller.desired = lambda t: original(t + 0.5)  # another reference timing
    result = _simulate(setup)
    assert result.backend == "compiled" and "with a method replaced on the instance" in result.backend_reason
    assert np.abs(result.y_des - python.y_des)[1:].max() > 1e-3  # its own function ran
    with pytest.raises(ParameterError, match="with a method replaced on the instance"):
        _simulate(setup, "compiled")


@needs_core
def test_an_observer_on_another_model_than_its_controller_runs_in_python():
    from mobman_pin.control.observer import DisturbanceObserver

    setup = setup_of()
    observer = setup.controller.observer
    heavy = copy.copy(setup.controller.robot)  # another model object, as a heavier one would be
    setup.controller.observer = DisturbanceObserver(heavy, observer.gains, observer.dt, observer.form, observer.order)
    reason = backend.missing_twin(setup.controller)
    assert "observer's model (not the controller's)" in reason
    assert _simulate(setup).backend_reason.startswith("compiled plant, Python policy: the observer's model")


@needs_core
@pytest.mark.parametrize("length", [1, 3, 8])
def test_a_controller_changed_after_it_was_built_is_checked_before_the_core_indexes_it(length):
    """A gain vector of the wrong length set after construction is refused
    by the compiled run with the compiled controller's own size check (it
    was truncated or read past its end without a word)."""
    setup = setup_of()
    setup.controller.kd = np.full(length, 70.0)
    with pytest.raises(ParameterError, match=f"the controller's kd has {length} entries, not 4"):
        _simulate(setup, "compiled")


@needs_core
def test_sines_of_unequal_lengths_never_reach_the_core():
    """A vibration whose phases were emptied past its own checks (a frozen
    record changed with object.__setattr__) crashed the compiled run; the
    boundary refuses it."""
    setup = setup_of()
    vibration = Vibratory(amplitudes=(0.3,), frequencies=(1.5,))
    object.__setattr__(vibration, "phases", ())
    setup.disturbance = vibration
    with pytest.raises(ParameterError, match="the disturbance's sines have"):
        _simulate(setup, "compiled")
