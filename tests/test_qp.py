"""The torque-limited decoupling QP (mobman_pin/control/torque_qp.py, docs/design.md section 17)."""

import os
import sys

import numpy as np
import pytest

from mobman_pin.compiled import bridge as core
from mobman_pin.control.controller import DecouplingController, PDGains
from mobman_pin.control.outputs import DecouplingOutputs
from mobman_pin.control.references import Circle
from mobman_pin.control.torque_qp import TorqueQP
from mobman_pin.exceptions import MobmanError, ParameterError, ScenarioError
from mobman_pin.results.result import SimulationResult
from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import load_scenario, scenario_digest, scenario_from_table, shipped_scenario, with_values
from mobman_pin.sim.engine import COVERED

pytest.importorskip("proxsuite")

needs_core = pytest.mark.skipif(
    not core.available() and os.environ.get("MOBMAN_PIN_REQUIRE_CORE") != "1",
    reason=f"the compiled core is not usable ({core.unavailable_reason()})",
)

PAPER_ARM = (-np.pi / 4, np.pi / 4)
TIAGO_START = (1.0, 0.0, -1.0, 1.5, 0.0, 0.5, 0.0)


def law_and_qp(robot, theta0, rng, bounds=1e4, samples=12, spread=0.3):
    """(the law's torque, the QP's solution) at random states near theta0,
    the QP solved directly (not the controller's shortcut)."""
    outputs = DecouplingOutputs(robot, np.array(theta0))
    qp = TorqueQP(np.full(robot.k, -bounds), np.full(robot.k, bounds), outputs.p, redundant=not outputs.square)
    law = DecouplingController(robot, Circle(), outputs=outputs)
    data = robot.create_data()
    for i in range(samples):  # within 10 cm of the reference, arm angles and rates spread around
        t = 0.37 * i
        joints = np.concatenate([[0.0, 0.0], np.array(theta0) + spread * rng.standard_normal(len(theta0))])
        phi = rng.uniform(-np.pi, np.pi)
        offset = outputs.evaluate(robot.configuration(0.0, 0.0, phi, joints), np.zeros(robot.k), check=False).y[:2]
        base = law.reference(t)[0] - offset + 0.1 * rng.standard_normal(2)
        q = robot.configuration(*base, phi, joints)
        eta = 0.3 * rng.standard_normal(robot.k)
        tau = law.compute(t, q, eta).tau
        out = outputs.evaluate(q, eta, check=False)
        yd, yd_dot, yd_ddot = law.desired(t)
        zeta = yd_ddot - law.kd * (out.ydot - yd_dot) - law.kp * (out.y - yd)
        M, C = robot.mass_and_bias(q, eta, data)
        posture = None if outputs.square else law.posture_acceleration(q, eta)
        yield tau, qp.solve(M, C, np.zeros(robot.k), out.Phi, out.phidot_eta, zeta, posture), (M, C, out, zeta)


@pytest.mark.parametrize("which", ["paper", "tiago"])
def test_qp_equals_the_decoupling_law_when_no_bound_is_active(which, robot, tiago):
    model, theta0 = (robot, PAPER_ARM) if which == "paper" else (tiago, TIAGO_START)
    for tau, solution, (_, _, _, zeta) in law_and_qp(model, theta0, np.random.default_rng(3)):
        assert solution.solved and not solution.active.any()
        assert np.abs(solution.tau - tau).max() <= 1e-9 * (1.0 + np.abs(tau).max())
        assert solution.deficit.max() < 1e-9 * (1.0 + np.abs(zeta).max())


@pytest.mark.parametrize("which", ["paper", "tiago"])
def test_bounds_are_never_violated_and_the_model_holds(which, robot, tiago):
    model, theta0 = (robot, PAPER_ARM) if which == "paper" else (tiago, TIAGO_START)
    saturated = 0
    for bound in (0.5, 2.0, 8.0):
        for tau, solution, (M, C, _, _) in law_and_qp(model, theta0, np.random.default_rng(7), bound, samples=6):
            assert np.all(np.abs(solution.tau) <= bound)
            assert np.abs(M @ solution.etadot + C - solution.tau).max() < 1e-9 * (1 + np.abs(C).max())
            saturated += np.abs(tau).max() > bound
            assert solution.active.any() == (np.abs(tau).max() > bound)
    assert saturated >= 6  # the grid does saturate


def toy(tau_max, zeta):
    """The hand-worked case of docs/design.md section 17: k = 3, Phi = I,
    C = 0, M = [[1, 0, 1], [0, 1, 0], [1, 0, 2]]; y1 = rows 0, 1, y2 = row 2."""
    M = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 2.0]])
    qp = TorqueQP(-np.array(tau_max), np.array(tau_max), 3)
    return M, qp.solve(M, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), np.array(zeta, dtype=float))


def test_y1_keeps_its_priority_in_a_case_worked_by_hand():
    # the law asks tau = M zeta = (3, 0, 5); tau_1 <= 2 leaves y1 whole (a3 <= 1) and cuts y2 to a3 = 1
    M, s = toy((2.0, 10.0, 10.0), (1.0, 0.0, 2.0))
    assert np.allclose(s.tau, [2.0, 0.0, 3.0], atol=1e-8) and np.allclose(s.etadot, [1.0, 0.0, 1.0], atol=1e-8)
    assert s.deficit[0] < 1e-8 and abs(s.deficit[1] - 1.0) < 1e-8
    assert s.active.tolist() == [1.0, 0.0, 0.0]
    limits = np.array([2.0, 10.0, 10.0])
    clipped = np.linalg.solve(M, np.clip(M @ [1.0, 0.0, 2.0], -limits, limits))  # what clipping gives y1: -1, not 1
    assert np.allclose(clipped, [-1.0, 0.0, 3.0])
    # y1 unreachable: tau_1 and tau_3 within 0.5 give a1 = 2 tau_1 - tau_3 <= 1.5, so y1 gets 1.5 of its 2
    # (deficit 0.5, the least any torque within the bounds leaves) at the one torque (0.5, 0, -0.5)
    _, s = toy((0.5, 10.0, 0.5), (2.0, 0.0, 2.0))
    assert np.allclose(s.etadot, [1.5, 0.0, -1.0], atol=1e-7) and np.allclose(s.tau, [0.5, 0.0, -0.5], atol=1e-8)
    assert abs(s.deficit[0] - 0.5) < 1e-7 and abs(s.deficit[1] - 3.0) < 1e-7
    assert s.active.tolist() == [1.0, 0.0, -1.0]


def test_warm_start_changes_only_the_iterations(robot):
    rng = np.random.default_rng(11)
    outputs = DecouplingOutputs(robot, np.array(PAPER_ARM))
    bounds = np.array([3.0, 3.0, 5.0, 2.0])
    warm, cold = (TorqueQP(-bounds, bounds, 4, warm_start=w) for w in (True, False))
    data = robot.create_data()
    law = DecouplingController(robot, Circle(), outputs=outputs)
    q = robot.configuration(6.0, 4.0, np.pi / 2, [0, 0, *PAPER_ARM])
    eta = np.zeros(4)
    iterations = {True: 0, False: 0}
    for i in range(30):  # a slowly changing state, as in a run
        q = robot.integrate(q, eta, 1e-3) if hasattr(robot, "integrate") else q
        eta = eta + 1e-2 * rng.standard_normal(4)
        out = outputs.evaluate(q, eta)
        yd, v, a = law.desired(1e-3 * i)
        zeta = a - law.kd * (out.ydot - v) - law.kp * (out.y - yd)
        M, C = robot.mass_and_bias(q, eta, data)
        a_, b_ = (qp.solve(M, C, np.zeros(4), out.Phi, out.phidot_eta, zeta) for qp in (warm, cold))
        assert a_.active.any()
        # the same optimum to the solver's tolerance (1e-9 on the KKT residual, ~1e-7 N m on tau here)
        assert np.abs(a_.tau - b_.tau).max() < 1e-6 and np.abs(a_.deficit - b_.deficit).max() < 1e-4
        iterations[True] += a_.iterations
        iterations[False] += b_.iterations
    assert iterations[True] < iterations[False]


def test_bad_settings_are_one_clear_error(monkeypatch):
    with pytest.raises(ParameterError, match=r"controller.tau_min.*joint 1: 2 > 1"):
        PDGains(allocation="qp", tau_min=(0, 2, 0, 0), tau_max=(1, 1, 1, 1))
    with pytest.raises(ParameterError, match=r"controller.weights.*must be > 0"):
        PDGains(allocation="qp", weights=-1.0)
    with pytest.raises(ParameterError, match=r"controller.weights\[1\].*must be > 0"):
        PDGains(allocation="qp", weights=(1.0, -2.0, 1.0, 1.0))
    with pytest.raises(ParameterError, match=r"controller.allocation.*settings of allocation = 'qp'"):
        PDGains(tau_max=(1, 1, 1, 1))
    with pytest.raises(ParameterError, match=r"controller.allocation.*'pq'"):
        PDGains(allocation="pq")
    with pytest.raises(ScenarioError, match=r"controller.weights.*expected 1 or 4 numbers"):
        scenario_from_table({"controller": {"allocation": "qp", "weights": [1.0, 2.0]}})
    with pytest.raises(ScenarioError, match=r"controller.tau_max.*expected 4 numbers"):
        scenario_from_table({"controller": {"allocation": "qp", "tau_max": [1.0, 2.0]}})
    monkeypatch.setitem(sys.modules, "proxsuite", None)
    with pytest.raises(MobmanError, match=r"needs proxsuite.*pip install 'mobman_pin\[qp\]'"):
        TorqueQP(-np.ones(4), np.ones(4), 4)


def test_a_qp_run_holds_its_bounds_records_its_series_and_saves_them(tmp_path):
    scenario = load_scenario(shipped_scenario("physical_impact"), ["duration=2.5", 'controller.allocation="qp"'])
    result = run(scenario)
    limits = scenario.actuators.limit_vector(scenario.robot.load())
    assert np.all(np.abs(result.tau_commanded) <= limits)  # the actuators never clip
    assert result.qp_active is not None and result.qp_deficit is not None
    held = np.abs(result.qp_active).sum(axis=1) > 0
    assert held.any() and np.all(np.isclose(np.abs(result.tau_commanded[held]), limits).any(axis=1))
    assert result.metadata["metrics"]["qp_saturated_share"] == pytest.approx(held.mean())
    loaded = SimulationResult.load(result.save(tmp_path / "qp.npz"))
    assert np.array_equal(loaded.qp_active, result.qp_active) and np.array_equal(loaded.qp_deficit, result.qp_deficit)


def test_the_decoupling_law_keeps_its_digest():
    scenario = load_scenario(shipped_scenario("paper_impact"))
    assert scenario_digest(scenario) == scenario_digest(scenario.replace(controller=PDGains()))
    assert scenario_digest(scenario) != scenario_digest(scenario.replace(controller=PDGains(allocation="qp")))


def test_the_observer_does_not_wind_up_while_the_qp_holds_a_bound(robot):
    """No disturbance, an exact model: what d_hat estimates is zero. With
    tight limits the QP holds bounds for a long stretch; fed the applied
    torque (which is the QP's: it is within the limits), d_hat stays at the
    model's rounding. Clipping with the observer fed the commanded torque
    instead takes the clipped part for a disturbance and winds up."""
    table = {
        "duration": 1.5,
        "actuators": {"limits": [6.0, 6.0, 10.0, 4.0]},
        "disturbance": {"kind": "none"},
        "uncertainty": {"base_mass_scale": 1.0, "arm_mass_scale": 1.0, "payload": 0.0},
    }
    qp = run(scenario_from_table({**table, "controller": {"allocation": "qp"}}), robot)
    held = np.abs(qp.qp_active).sum(axis=1) > 0
    assert held.mean() > 0.1  # 17 % of the samples, the first 0.25 s at a stretch
    assert np.abs(qp.d_hat).max() < 1e-3  # the momentum form's sampling error at these accelerations
    scenario = scenario_from_table(table)
    from mobman_pin.scenario.experiment import build
    from mobman_pin.sim.plant import simulate

    setup = build(scenario, robot)
    setup.controller.observer_torque = "commanded"
    clipped = simulate(
        setup.plant, setup.q0, setup.eta0, 1.5, setup.controller, actuators=scenario.actuators, backend="python"
    )
    assert np.abs(clipped.d_hat).max() > 1.0


class PatchedQP(TorqueQP):
    """A QP of the user's: no twin (a subclass may compute otherwise)."""


def test_a_qp_without_twin_runs_in_python_and_says_why(robot):
    from mobman_pin.scenario.experiment import build
    from mobman_pin.sim.plant import simulate

    scenario = scenario_from_table({"duration": 0.05, "controller": {"allocation": "qp"}})
    setup = build(scenario, robot)
    qp = setup.controller.qp
    setup.controller.qp = PatchedQP(qp.tau_min, qp.tau_max, qp.p)
    result = simulate(setup.plant, setup.q0, setup.eta0, 0.05, setup.controller)
    assert result.backend == "python" and "torque QP PatchedQP has no twin" in result.backend_reason
    assert result.qp_active is not None


def tiago_past_its_start(duration):
    """(TIAGo at its URDF limits from its clipped run's state at t = 10 s on,
    for ``duration`` [s] with the impacts, kind = "qp"; theta* of the
    original start): past the start's transient, whose accelerations the QP
    cannot follow (docs/design.md, section 17)."""
    from mobman_pin.scenario.experiment import warm_start

    base = load_scenario(shipped_scenario("tiago_circle"), ['actuators.limits="urdf"', f"duration={10.0 + duration}"])
    scenario, theta_star = warm_start(base, base.robot.load(), 10.0)
    return with_values(scenario, {"controller.allocation": "qp"}), theta_star


def qp_inputs(scenario, theta_star=None):
    """Every QP solve's inputs along the Python loop's run of a scenario with kind = "qp"."""
    calls = []
    solve = TorqueQP.solve

    def spy(qp, *args):
        solution = solve(qp, *args)
        calls.append((qp, args, solution))
        return solution

    try:
        TorqueQP.solve = spy
        run(scenario, backend="python", theta_star=theta_star)
    finally:
        TorqueQP.solve = solve
    return calls


@needs_core
@pytest.mark.parametrize("which", ["paper", "tiago"])
def test_the_compiled_qp_solves_as_the_python_one(which):
    """Every solve of a run, in the run's order (the same warm starts), to
    1e-8 relative (measured 6e-12 N m on the paper robot, 5e-15 relative on
    TIAGo)."""
    if which == "paper":
        scenario = load_scenario(shipped_scenario("physical_impact"), ["duration=2.0", 'controller.allocation="qp"'])
        calls = qp_inputs(scenario)
    else:
        calls = qp_inputs(*tiago_past_its_start(3.0))
    tolerance = 1e-8
    assert len(calls) > 5
    qp = calls[0][0]
    twin = core.torque_qp(qp.core_settings())
    for _, (M, C, d, Phi, h, zeta, posture, previous), solution in calls:
        tau, etadot, active, deficit, _, solved = twin.solve(
            M, C, d, Phi, h, zeta, np.zeros(qp.k) if posture is None else posture, previous
        )
        assert solved and solution.solved
        # a joint within the tolerance of its bound may count as held by one twin and not the other
        scale = tolerance * (1 + np.abs(tau).max())
        at_bound = (np.abs(tau - qp.tau_max) < scale) | (np.abs(tau - qp.tau_min) < scale)
        assert np.array_equal(active[~at_bound], solution.active[~at_bound])
        assert np.abs(tau - solution.tau).max() < scale
        assert np.abs(deficit - solution.deficit).max() < tolerance * (1 + deficit.max())


@needs_core
def test_a_compiled_qp_run_is_the_python_run():
    scenario = load_scenario(shipped_scenario("physical_impact"), ["duration=2.5", 'controller.allocation="qp"'])
    python, compiled = (run(scenario, backend=b) for b in ("python", "compiled"))
    assert compiled.backend == "compiled" and compiled.backend_reason == COVERED
    for name in ("tau", "tau_commanded", "ee", "d_hat", "qp_deficit"):
        a, b = getattr(python, name), getattr(compiled, name)
        assert np.abs(a - b).max() < 1e-8 * (1 + np.abs(a).max()), name
    assert np.array_equal(python.qp_active, compiled.qp_active)
    assert compiled.metadata["metrics"]["qp_saturated_share"] == python.metadata["metrics"]["qp_saturated_share"]


@needs_core
def test_the_compiled_controller_policy_carries_the_qp():
    from mobman_pin.scenario.experiment import build
    from mobman_pin.sim.compiled_policy import compiled_policy
    from mobman_pin.sim.plant import simulate

    scenario = load_scenario(shipped_scenario("physical_impact"), ["duration=1.5", 'controller.allocation="qp"'])
    setup = build(scenario)
    twin = compiled_policy(setup.controller)
    assert twin is not None
    common = dict(disturbance=setup.disturbance, actuators=scenario.actuators, backend="python")
    python = simulate(setup.plant, setup.q0, setup.eta0, 1.5, setup.controller, **common)
    compiled = simulate(setup.plant, setup.q0, setup.eta0, 1.5, twin, **common)
    assert python.qp_active.any() and np.array_equal(python.qp_active, compiled.qp_active)
    assert (
        np.abs(python.tau - compiled.tau).max() < 1e-8 and np.abs(python.qp_deficit - compiled.qp_deficit).max() < 1e-6
    )


def test_the_qp_settings_go_through_the_scenario_table():
    from mobman_pin.scenario.files import scenario_table

    overrides = ['controller.allocation="qp"', "controller.tau_max=[5,5,5,5]", "controller.weights=[1,1,2,2]"]
    scenario = load_scenario(shipped_scenario("physical_impact"), overrides)
    table = scenario_table(scenario)
    assert table["controller"] == {
        "kp": 100.0,
        "kd": 70.0,
        "law": "pd",
        "allocation": "qp",
        "tau_max": [5.0] * 4,
        "weights": [1, 1, 2, 2],
    }
    assert scenario_from_table(table).controller == scenario.controller


def test_reproduce_compares_clipping_and_the_qp_on_the_same_limits():
    """reproduce's torque-limits table: both controllers on one scenario
    with limits tight enough to saturate; the law's torque is clipped, the
    QP holds its bounds and records its deficits, and the table says so."""
    from mobman_pin.studies.reproduce_qp import qp_comparison, qp_table

    tight = (("physical_impact, 4 N m", "physical_impact", {"actuators.limits": [4.0, 4.0, 4.0, 4.0]}, 0.0),)
    rows = qp_comparison(["duration=1.0", "metrics_start=0.5"], None, tight)
    clipped, qp = rows
    assert (clipped["controller"], qp["controller"]) == ("PD-DOB, clipped", "PD-DOB-QP")
    assert clipped["clipped_share"] > 0.05 and clipped["at_bound_share"] is None
    assert qp["clipped_share"] == 0.0 and qp["at_bound_share"] > 0.05 and max(qp["max_deficit"]) > 0
    lines = qp_table(rows)
    assert (
        lines[0].startswith("Torque limits:")
        and sum(line.startswith("| physical_impact, 4 N m |") for line in lines) == 2
    )


def test_weights_outside_the_solvers_range_are_refused():
    """Weights of 1e-50 ran with tau = 0 throughout, 1e200 gave NaN torques."""
    from mobman_pin.control.torque_qp import WEIGHT_RANGE, check_weights

    for weights in (1e-50, 1e200, (1.0, 1.0, 1.0, 1e7)):
        with pytest.raises(ParameterError, match=r"controller.weights.*must lie in \[1e-06, 1e\+06\]"):
            check_weights(weights, 4)
    np.testing.assert_array_equal(check_weights(WEIGHT_RANGE[0], 4), np.full(4, WEIGHT_RANGE[0]))


def test_a_rate_bound_keeps_every_change_of_torque_within_its_step():
    """controller.tau_rate = 500 N m/s at T = 1 ms: no torque moves more than
    0.5 N m from one sample to the next (from 0 at the start), in both
    twins; without a lag the actuators pass the QP's torque unchanged."""
    overrides = [
        "duration=1.0",
        'controller.allocation="qp"',
        "controller.tau_rate=500",
        "actuators.lag=0",
        "record_every=1",
    ]
    scenario = load_scenario(shipped_scenario("physical_impact"), overrides)
    step = 500.0 * scenario.timing.dt_control
    runs = [run(scenario, backend="python")]
    if core.available():
        runs.append(run(scenario, backend="compiled"))
    for result in runs:
        tau = np.vstack([np.zeros(4), result.tau_commanded])
        assert np.abs(np.diff(tau, axis=0)).max() <= step * (1 + 1e-9)
        assert np.isclose(np.abs(np.diff(tau, axis=0)), step).any()  # the bound does bind
    if len(runs) == 2:
        python, compiled = runs
        assert np.abs(python.tau - compiled.tau).max() < 1e-8 * (1 + np.abs(python.tau).max())
        assert np.array_equal(python.qp_active, compiled.qp_active)


def test_with_a_lag_the_rate_bound_is_around_the_torque_the_drive_delivers():
    """With the actuators' 2 ms lag the box of a sample is within rate * T
    of the torque applied over the last period (the lagged one, the
    observer's input), so a command never leads its drive by more; the twins
    agree (the encoders' quantization off: a count read differently would
    split any two runs, tests/test_core.py), and a stage stays unsolved at
    under 1 % of the samples (a warm start on the moving box that stalls at
    the tolerance is solved again from a fresh start: it stalled at 376 of
    1001 before)."""
    overrides = [
        "duration=1.0",
        'controller.allocation="qp"',
        "controller.tau_rate=500",
        "record_every=1",
        "sensors.counts=0",
    ]
    scenario = load_scenario(shipped_scenario("physical_impact"), overrides)
    assert scenario.actuators.lag > 0
    step = 500.0 * scenario.timing.dt_control
    runs = [run(scenario, backend="python")] + ([run(scenario, backend="compiled")] if core.available() else [])
    for result in runs:
        applied_before = np.vstack([np.zeros(4), result.tau[:-1]])
        assert np.abs(result.tau_commanded - applied_before).max() <= step * (1 + 1e-9)
        assert result.metadata["metrics"]["qp_unsolved_samples"] < 0.01 * result.samples
    if len(runs) == 2:
        python, compiled = runs
        # to 1e-6: a stage that stops at its iteration limit is used within USABLE_RESIDUAL, where the
        # twins' last iterates differ (measured 3.7e-7 N m)
        assert np.abs(python.tau_commanded - compiled.tau_commanded).max() < 1e-6


def test_the_rate_bound_from_the_lag_is_each_joints_span_over_the_time_constant():
    gains = PDGains(allocation="qp", tau_rate="lag")
    np.testing.assert_allclose(gains.rates(-np.array([12.0, 20.0]), np.array([12.0, 20.0]), 0.002), [12e3, 20e3])
    with pytest.raises(ParameterError, match=r"controller.tau_rate = 'lag': needs actuators.lag > 0"):
        gains.rates(-np.ones(2), np.ones(2), 0.0)
    with pytest.raises(ParameterError, match=r"controller.tau_rate = 'lag': needs finite bounds"):
        gains.rates(-np.ones(2), np.array([1.0, np.inf]), 0.002)
    with pytest.raises(ParameterError, match=r"controller.tau_rate.*'slow'"):
        PDGains(allocation="qp", tau_rate="slow")
    with pytest.raises(ParameterError, match=r"controller.tau_rate.*must be > 0"):
        PDGains(allocation="qp", tau_rate=-1.0)
    with pytest.raises(ParameterError, match=r"controller.allocation.*tau_rate are settings of allocation = 'qp'"):
        PDGains(tau_rate=100.0)
    with pytest.raises(ParameterError, match=r"controller.tau_rate.*expected 1 or 4 numbers"):
        TorqueQP(-np.ones(4), np.ones(4), 4, rate=[1.0, 2.0], dt=1e-3)
    with pytest.raises(ParameterError, match=r"dt = None: a torque-rate bound needs the control period"):
        TorqueQP(-np.ones(4), np.ones(4), 4, rate=10.0)
    # the whole run: a lagged robot's QP takes the rate its lag implies
    scenario = load_scenario(
        shipped_scenario("physical_impact"), ['controller.allocation="qp"', 'controller.tau_rate="lag"']
    )
    from mobman_pin.scenario.experiment import build

    qp = build(scenario).controller.qp
    np.testing.assert_allclose(qp.rate_step, 2 * np.array([12.0, 12.0, 20.0, 10.0]) / 0.002 * 1e-3)


@needs_core
def test_the_benchmarks_timer_solves_what_solve_solves(robot):
    """TorqueQP.time_solves (benchmarks/core.py) runs the same solves, in
    order, as calling solve on each: the same iterations from a reset."""
    scenario = load_scenario(shipped_scenario("physical_impact"), ["duration=2.0", 'controller.allocation="qp"'])
    calls = qp_inputs(scenario)
    qp = calls[0][0]
    inputs = [(*args[:6], np.zeros(qp.k) if args[6] is None else args[6], args[7]) for _, args, _ in calls]
    one_by_one = core.torque_qp(qp.core_settings())
    iterations = sum(one_by_one.solve(*args)[4] for args in inputs)
    seconds, timed_iterations = core.torque_qp(qp.core_settings()).time_solves(inputs)
    assert seconds > 0 and timed_iterations == iterations
    with pytest.raises(ValueError, match="time_solves"):
        core.torque_qp(qp.core_settings()).time_solves([inputs[0][:6] + (np.zeros(2), inputs[0][7])])


@needs_core
def test_the_twin_refuses_settings_python_would_and_is_not_poisoned_by_nan(robot):
    """A QPSettings made by hand is checked as TorqueQP checks its own; a
    sample whose inputs are not finite gives NaN torques in both twins
    (the run stops there) and leaves the next sample's solve as it was."""
    bounds = np.array([3.0, 3.0, 5.0, 2.0])
    qp = TorqueQP(-bounds, bounds, 4)
    for key, value in (
        ("tau_min", np.array([4.0, -3, -5, -2])),
        ("weights", np.zeros(4)),
        ("rate_step", -np.ones(4)),
        ("tolerance", 0.0),
        ("max_iterations", 0),
    ):
        with pytest.raises(ValueError, match="TorqueQP"):
            core.torque_qp({**qp.core_settings(), key: value})
    scenario = load_scenario(shipped_scenario("physical_impact"), ["duration=1.0", 'controller.allocation="qp"'])
    calls = qp_inputs(scenario)
    python = calls[0][0]
    python.reset()
    twin = core.torque_qp(python.core_settings())
    inputs = [(*args[:6], np.zeros(4) if args[6] is None else args[6], args[7]) for _, args, _ in calls]
    for args in inputs[:3]:
        python.solve(*args), twin.solve(*args)
    poisoned = list(inputs[3])
    poisoned[7] = np.full(4, np.nan)
    assert np.isnan(python.solve(*poisoned).tau).all() and np.isnan(twin.solve(*poisoned)[0]).all()
    reference = TorqueQP(python.tau_min, python.tau_max, 4)  # the same, never given the NaN
    for args in inputs[:3]:
        reference.solve(*args)
    after = python.solve(*inputs[3])
    assert after.solved and np.allclose(after.tau, reference.solve(*inputs[3]).tau, atol=1e-9)
    tau, *_, solved = twin.solve(*inputs[3])
    assert solved and np.allclose(tau, after.tau, atol=1e-9)
