"""The control laws in place of the PD outer loop (docs/design.md, section 18):
PID (mobman_pin/pid.py), the boundary-layer sliding mode and super-twisting
(mobman_pin/sliding_mode.py).

- Parity: the Python loop and the compiled core run each law to 1e-10 on the
  paper robot (impact scenario, an impact moved into the first seconds) and
  on TIAGo, and leave the law in the same state; so does the compiled
  controller as a policy of the Python loop.
- A law of one's own runs in Python and the run says why.
- Physics: on the exact model without disturbance, each law's output error
  follows its design equation, integrated here independently of the package.
- Keys: every bad gain is one ParameterError naming it; a law refuses the
  observer; a scenario without the new keys keeps its digest.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from twins import relative_differences, require_core

from mobman_pin import paper
from mobman_pin.compiled_controller import compile_controller, compiled_policy
from mobman_pin.controller import PDGains
from mobman_pin.exceptions import MobmanError, ParameterError
from mobman_pin.experiment import build, run
from mobman_pin.outer_loop import OuterLoop, PDLaw
from mobman_pin.pid import KI, PIDLaw, critical_ki
from mobman_pin.scenario import load_scenario, scenario_digest, shipped_scenario, with_values
from mobman_pin.simulator import simulate
from mobman_pin.sliding_mode import BOUNDARY_LAYER, SURFACE_SLOPE, SWITCHING_GAIN, SlidingModeLaw, SuperTwistingLaw

require_core()

TOLERANCE = 1e-10
LAWS = ("pid", "smc", "super_twisting")

#: Short runs of each shipped robot with an impact inside them.
SHORT = {
    "paper_impact": ["duration=2.5", "metrics_start=0", "disturbance.instants=[1.0]"],
    "tiago_circle": ["duration=1.2", "metrics_start=0", "disturbance.instants=[0.5]"],
}


def short(name: str, kind: str, extra=()):
    return load_scenario(shipped_scenario(name), [*SHORT[name], f"controller.kind={kind}", *extra])


def run_setup(scenario, robot, backend: str, policy_of=None):
    """(result, the controller afterwards) of a scenario's run on ``backend``."""
    setup = build(scenario, robot)
    policy = setup.controller if policy_of is None else policy_of(setup.controller)
    t = scenario.timing
    result = simulate(
        setup.plant,
        setup.q0,
        setup.eta0,
        t.duration,
        policy,
        disturbance=setup.disturbance,
        dt_control=t.dt_control,
        dt_plant=t.dt_plant,
        backend=backend,
    )
    return result, setup.controller


def assert_close(python, compiled):
    assert (python.backend, compiled.backend) == ("python", "compiled") or compiled.backend == python.backend
    assert len(python) == len(compiled) and python.message == compiled.message
    worst = relative_differences(python, compiled)
    assert max(worst.values()) < TOLERANCE, {k: f"{v:.2e}" for k, v in worst.items()}


def assert_same_law_state(a, b):
    x, y = a.law.state(), b.law.state()
    assert x.shape == y.shape
    assert np.max(np.abs(x - y), initial=0.0) <= TOLERANCE * max(1.0, float(np.max(np.abs(x), initial=0.0)))


# ------------------------------------------------------------------ parity
@pytest.mark.parametrize("name", list(SHORT))
@pytest.mark.parametrize("kind", LAWS)
def test_each_law_runs_the_same_in_python_and_on_the_core(kind, name, robots):
    scenario = short(name, kind)
    robot = robots[scenario.robot.urdf]
    python, python_controller = run_setup(scenario, robot, "python")
    compiled, compiled_controller = run_setup(scenario, robot, "compiled")
    assert compiled.backend == "compiled"
    assert_close(python, compiled)
    assert type(compiled_controller.law).__name__ == type(python_controller.law).__name__
    assert_same_law_state(python_controller, compiled_controller)
    if kind != "smc":  # the law has memory, and the run changed it
        assert np.any(python_controller.law.state() != 0.0)


@pytest.mark.parametrize("kind", ["pid", "super_twisting"])
def test_the_compiled_controller_runs_each_law_as_a_policy_of_the_python_loop(kind, robot):
    scenario = short("paper_impact", kind, ["duration=1.5"])
    python, python_controller = run_setup(scenario, robot, "python")
    twin, twin_controller = run_setup(scenario, robot, "python", policy_of=lambda c: compiled_policy(c))
    assert twin.backend == "python"
    worst = relative_differences(python, twin)
    assert max(worst.values()) < TOLERANCE, worst
    assert_same_law_state(python_controller, twin_controller)


class HalfPD(OuterLoop):
    """A law of one's own: half the paper's PD."""

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous):
        return yd_ddot - 35.0 * (ydot - yd_dot) - 50.0 * (y - yd)


def test_a_law_of_ones_own_runs_in_python_and_says_why(robot):
    scenario = short("paper_impact", "decoupling", ["duration=0.2", "observer.form=off"])
    setup = build(scenario, robot)
    setup.controller.law = HalfPD(setup.controller.outputs.p)
    twin, why = compile_controller(setup.controller)
    assert twin is None and "control law HalfPD has no twin" in why
    result = simulate(setup.plant, setup.q0, setup.eta0, 0.2, setup.controller, backend="auto")
    assert result.backend == "compiled"  # the compiled plant, the policy called back
    assert "control law HalfPD" in result.backend_reason and "Python policy" in result.backend_reason
    with pytest.raises(ParameterError, match="control law HalfPD"):
        simulate(setup.plant, setup.q0, setup.eta0, 0.2, setup.controller, backend="compiled")
    python = simulate(setup.plant, setup.q0, setup.eta0, 0.2, setup.controller, backend="python")
    assert_close(python, result)
    pd = simulate(setup.plant, setup.q0, setup.eta0, 0.2, build(scenario, robot).controller, backend="python")
    assert np.max(np.abs(pd.tau - python.tau)) > 1.0  # the law ran, not the PD


def test_the_paper_pd_is_a_law_with_the_controllers_gains(robot):
    setup = build(load_scenario(shipped_scenario("paper_impact")), robot)
    law = setup.controller.law
    assert type(law) is PDLaw and law.kp is setup.controller.kp and law.core_settings() is None
