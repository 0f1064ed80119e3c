"""Each compiled component against its Python twin, one call at a time.

The long closed-loop parity runs (tests/test_parity.py, tests/test_core.py)
compare whole runs; here a Python controller and its compiled twin
(:func:`mobman_pin.sim.compiled_policy.compiled_policy`, the same C++ the
compiled loop steps) are called on the same Hypothesis-drawn sequence of
states, times and applied torques, as crocoddyl tests its action models:
per call, every output (torque, outputs, desired outputs, the disturbance
estimate, the QP's active set and deficit) to 1e-12 relative to its own
magnitude, for every law with either allocation, with and without the
observer, on both robots, the QP at weights across the whole accepted range
(:data:`mobman_pin.control.torque_qp.WEIGHT_RANGE`).

The QP is compared to its usable residual
(:data:`mobman_pin.control.torque_qp.USABLE_RESIDUAL`, 1e-6 relative): both
twins run proxsuite to an absolute tolerance of 1e-9, and a stage that stops
at its iteration limit is used within that residual (tests/test_qp.py), so
its solutions agree to the tolerance it solves to, not to rounding (TIAGo at
its URDF limits under super-twisting: 3.6e-6 N m of 39).
"""

import functools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from twins import require_core

from mobman_pin.control.laws.registry import LAWS
from mobman_pin.control.torque_qp import USABLE_RESIDUAL, WEIGHT_RANGE
from mobman_pin.scenario.experiment import build
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.sim.compiled_policy import compiled_policy

require_core()

#: Per-call agreement of the exact twins, and of the QP's (its usable residual).
TOLERANCE, QP_TOLERANCE = 1e-12, USABLE_RESIDUAL

ROBOTS = {"paper": "physical_impact", "tiago": "tiago_circle"}


def scenario_for(robot: str, law: str, allocation: str, observer: bool, weights=None):
    keys = [f"controller.law={law}", f"controller.allocation={allocation}"]
    if law != "pd" or not observer:
        keys.append("observer.form=off")
    if law == "adrc":
        keys.append("controller.order=2")  # the GPI observer: the larger state
    if allocation == "qp":
        keys.append("actuators.limits=[4.0, 4.0, 4.0, 4.0]" if robot == "paper" else 'actuators.limits="urdf"')
        if weights is not None:
            keys.append(f"controller.weights={list(weights)!r}")
    return load_scenario(shipped_scenario(ROBOTS[robot]), keys)


def close(a, b, tolerance) -> bool:
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and float(np.max(np.abs(a - b), initial=0.0)) <= tolerance * max(
        1.0, float(np.max(np.abs(a), initial=0.0))
    )


@functools.lru_cache(maxsize=None)
def twins(robot: str, law: str, allocation: str, observer: bool, weights=None):
    """(the scenario, its setup, the Python controller, its compiled twin),
    built once per setting (the arm's optimum is searched once) and reset
    before every drawn sequence: the compiled twin (``sync=False``) never
    writes into the Python controller, which it was built from."""
    scenario = scenario_for(robot, law, allocation, observer, weights)
    setup = build(scenario)
    compiled = compiled_policy(setup.controller, sync=False)
    assert compiled is not None, "every shipped component has a twin"
    return scenario, setup, setup.controller, compiled


def assert_per_call(key: tuple, data, calls: int):
    """Both twins from a reset, called on one drawn sequence: each output agrees at every call."""
    scenario, setup, python, compiled = twins(*key)
    python.reset()
    compiled.reset()
    robot, q0, eta0 = setup.nominal, setup.q0, setup.eta0
    qp = scenario.controller.allocation == "qp"
    t = 0.0
    for call in range(calls):
        dq = np.array(data.draw(st.lists(st.floats(-0.02, 0.02), min_size=robot.model.nv, max_size=robot.model.nv)))
        eta = eta0 + np.array(data.draw(st.lists(st.floats(-0.5, 0.5), min_size=robot.k, max_size=robot.k)))
        q = pin.integrate(robot.model, q0, dq)
        a, b = python.compute(t, q, eta), compiled(t, q, eta)
        exact = TOLERANCE if not qp else QP_TOLERANCE
        for name in ("tau", "y", "y_des", "ee_des", "d_hat", "qp_deficit"):
            assert close(getattr(a, name), getattr(b, name), exact), (call, name, getattr(a, name), getattr(b, name))
        if qp:
            # a joint's flag may differ only where its torque sits on the bound within the QP's
            # tolerance in both twins (a degenerate optimum: -39 against -38.999994 N m on TIAGo),
            # never lower against upper, never where either torque is off the other's bound
            differ = a.qp_active != b.qp_active
            assert not (a.qp_active * b.qp_active < 0).any(), (call, a.qp_active, b.qp_active)
            on_bound = np.where(a.qp_active != 0, a.tau, b.tau)  # the flagged twin's torque is the bound
            slack = QP_TOLERANCE * np.maximum(1.0, np.abs(on_bound))
            assert (np.abs(a.tau - on_bound)[differ] <= slack[differ]).all(), (call, a.qp_active, b.qp_active)
            assert (np.abs(b.tau - on_bound)[differ] <= slack[differ]).all(), (call, a.qp_active, b.qp_active)
            assert np.isfinite(b.tau).all()
        applied = np.clip(a.tau, -4.0, 4.0) if qp else a.tau  # what reached the plant, for the observer and TDE
        python.observe_applied(applied)
        compiled.observe_applied(applied)
        t += scenario.timing.dt_control * data.draw(st.integers(1, 3))


PROFILE = settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("robot", list(ROBOTS))
@pytest.mark.parametrize("allocation", ["decoupling", "qp"])
@pytest.mark.parametrize("law", LAWS)
@PROFILE
@given(data=st.data())
def test_every_law_with_either_allocation_agrees_per_call(robot, allocation, law, data):
    observer = law == "pd" and data.draw(st.booleans())
    assert_per_call((robot, law, allocation, observer), data, calls=6)


@PROFILE
@given(data=st.data())
def test_the_qp_agrees_per_call_at_weights_across_the_accepted_range(data):
    low, high = np.log10(WEIGHT_RANGE[0]), np.log10(WEIGHT_RANGE[1])
    weights = tuple(10.0 ** data.draw(st.floats(low, high)) for _ in range(4))
    assert_per_call(("paper", "pd", "qp", data.draw(st.booleans()), weights), data, calls=6)


def test_the_reported_extreme_weights_agree():
    """Weights at both ends of the accepted range, alternating (the range
    was 1e-6 to 1e6, where the compiled QP returned NaN torques or another
    solution than the Python one: it is narrowed to where both agree)."""
    low, high = WEIGHT_RANGE
    scenario = scenario_for("paper", "pd", "qp", True, [high, low, high, low])

    # a fixed sequence: the drawn test above covers the range; this one pins the reported case
    python = build(scenario).controller
    setup = build(scenario)
    compiled = compiled_policy(setup.controller, sync=False)
    rng = np.random.default_rng(7)
    t = 0.0
    for _ in range(40):
        q = pin.integrate(setup.nominal.model, setup.q0, rng.uniform(-0.05, 0.05, setup.nominal.model.nv))
        eta = setup.eta0 + rng.uniform(-1.0, 1.0, setup.nominal.k)
        a, b = python.compute(t, q, eta), compiled(t, q, eta)
        assert np.isfinite(a.tau).all() and np.isfinite(b.tau).all()
        assert close(a.tau, b.tau, QP_TOLERANCE), (t, a.tau, b.tau)
        python.observe_applied(a.tau)
        compiled.observe_applied(a.tau)
        t += scenario.timing.dt_control


def test_weights_beyond_the_range_where_the_twins_agree_are_refused():
    from mobman_pin.exceptions import ScenarioError

    with pytest.raises(ScenarioError, match=r"controller.weights"):
        scenario_for("paper", "pd", "qp", True, [1e6, 1e-6, 1e6, 1e-6])
