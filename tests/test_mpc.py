"""Model-predictive control (mobman_pin.control.mpc, docs/design.md section 22).

The settings and the scenario keys are checked without the solvers; the
rest needs crocoddyl and mim-solvers (``pip install 'mobman_pin[mpc]'``) and
skips without them, unless MOBMAN_PIN_REQUIRE_MPC=1, when it fails (the CI
installs the test extra, which brings them):

- the action model's calcDiff (the analytical Euler-step Jacobians, the
  costs' gradients, the constraints' Jacobians) against central differences
  of its own calc, on the paper robot and TIAGo, running and terminal nodes;
- the ground rows' loads and friction against mobman_pin.model.supports;
- a short horizon (4 nodes) solved by CSQP and by scipy's SLSQP on the same
  transcribed problem (single shooting through the nodes' calc) gives the
  same first torque to 1e-4, with the traction cones active;
- the receding-horizon loop records each solution's KKT residual and
  constraint violation; on the rolling plant its run stays within the
  traction and tip limits where PD-DOB's is degraded.
"""

import importlib.util
import os
import sys

import numpy as np
import pytest

import mobman_pin as mp
from mobman_pin.control.controller import ControllerSettings
from mobman_pin.control.mpc.settings import MPCSettings, require_solvers
from mobman_pin.exceptions import MobmanError, ParameterError, ScenarioError
from mobman_pin.scenario.files import load_scenario, scenario_from_table, scenario_table, shipped_scenario, with_values

HAVE_SOLVERS = all(importlib.util.find_spec(name) is not None for name in ("crocoddyl", "mim_solvers"))

#: Skips a test without crocoddyl and mim-solvers, or fails it where MOBMAN_PIN_REQUIRE_MPC=1.
needs_solvers = pytest.mark.skipif(
    not HAVE_SOLVERS and os.environ.get("MOBMAN_PIN_REQUIRE_MPC") != "1",
    reason="crocoddyl / mim-solvers are not installed (pip install 'mobman_pin[mpc]'); "
    "MOBMAN_PIN_REQUIRE_MPC=1 fails instead",
)

#: The paper's scenario on its nominal model (the controller's model is the plant's).
NOMINAL = {"uncertainty.payload": 0.0, "uncertainty.arm_mass_scale": 1.0, "uncertainty.base_mass_scale": 1.0}


# ------------------------------------------------------------------ settings, without the solvers
@pytest.mark.parametrize(
    "key, value",
    [
        ("horizon", 0.0),
        ("horizon", 30.0),
        ("node_dt", 2.0),
        ("update_rate", -1.0),
        ("tracking", -1.0),
        ("friction_share", 1.5),
        ("iterations", 0),
        ("iterations", 2.5),
        ("guard", "yes"),
        ("between_updates", "pid"),
        ("tip_margin", float("nan")),
    ],
)
def test_a_bad_setting_is_refused_naming_its_key_and_value(key, value):
    with pytest.raises(ParameterError) as error:
        MPCSettings(**{key: value})
    assert f"controller.mpc.{key}" in str(error.value)


def test_too_many_nodes_and_an_update_slower_than_the_horizon_are_refused():
    with pytest.raises(ParameterError, match="nodes"):
        MPCSettings(horizon=10.0, node_dt=0.001)
    with pytest.raises(ParameterError, match="update_rate"):
        MPCSettings(horizon=0.5, node_dt=0.05, update_rate=1.0).update_period(1e-3)
    assert MPCSettings().update_period(1e-3) == 50
    assert MPCSettings().nodes == 20


@pytest.mark.parametrize("rate, ratio", [(1e12, "1e-09"), (2000.0, "0.5"), (300.0, "3.33333")])
def test_an_update_rate_the_loop_cannot_run_is_refused(rate, ratio):
    """Faster than the control rate, or not dividing it: the rate that ran
    would not be the one recorded (1e12 ran at 1 kHz, saying 1e12)."""
    with pytest.raises(ParameterError, match=rf"must divide the control rate 1000 Hz .* = {ratio} of them"):
        MPCSettings(update_rate=rate).update_period(1e-3)
    assert MPCSettings(update_rate=1000.0).update_period(1e-3) == 1


def test_the_scenario_keys_select_mpc_and_validate_its_table():
    base = load_scenario(shipped_scenario("paper_impact"))
    scenario = with_values(base, {"controller.allocation": "mpc", "controller.mpc.horizon": 1.5})
    assert scenario.controller.mpc == MPCSettings(horizon=1.5)
    table = scenario_table(scenario)
    assert table["controller"]["mpc"]["horizon"] == 1.5
    assert scenario_from_table(table).controller.mpc == scenario.controller.mpc  # the round trip
    with pytest.raises(ScenarioError, match="controller.mpc.horizn"):
        with_values(base, {"controller.allocation": "mpc", "controller.mpc.horizn": 1.0})
    with pytest.raises(ScenarioError, match="controller.mpc"):  # a table without the allocation
        with_values(base, {"controller.mpc.horizon": 1.0})
    with pytest.raises(ParameterError, match="law"):
        ControllerSettings(law="pid", allocation="mpc")
    # the plan's feedback has no observer; tracking the plan by the decoupling law keeps the scenario's
    assert not scenario.observer_on
    tracked = with_values(scenario, {"controller.mpc.between_updates": "decoupling"})
    assert tracked.observer_on


def test_without_crocoddyl_a_scenario_asking_for_mpc_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "crocoddyl", None)  # import crocoddyl raises ImportError
    with pytest.raises(MobmanError, match=r"pip install 'mobman_pin\[mpc\]'"):
        require_solvers()
    from mobman_pin.scenario.experiment import build

    scenario = with_values(load_scenario(shipped_scenario("paper_impact")), {"controller.allocation": "mpc"})
    with pytest.raises(MobmanError, match=r"pip install 'mobman_pin\[mpc\]'"):
        build(scenario)


# ------------------------------------------------------------------ with the solvers
def _setup(name, values=None, **settings):
    from mobman_pin.scenario.experiment import build

    scenario = with_values(load_scenario(shipped_scenario(name)), {"controller.allocation": "mpc", **(values or {})})
    if settings:
        scenario = with_values(scenario, {f"controller.mpc.{k}": v for k, v in settings.items()})
    return scenario, build(scenario)


def _derivative_check(model, state, x, u, rng, h=1e-6, hu=1e-4):
    """Relative errors of (Fx, Fu, Lx, Lu, Gx, Gu) against central differences of calc.

    A perturbed state's next state is measured from a base point half a
    radian away (pin.difference snaps tiny rotations to zero, design section 20).
    """
    import crocoddyl

    data = model.createData()
    terminal = u is None
    model.calc(data, x) if terminal else model.calc(data, x, u)
    model.calcDiff(data, x) if terminal else model.calcDiff(data, x, u)
    Fx, Fu, Lx, Lu, Gx, Gu = (np.array(a, dtype=float) for a in (data.Fx, data.Fu, data.Lx, data.Lu, data.Gx, data.Gu))
    x_next = np.array(data.xnext)
    away = np.zeros(state.ndx)
    away[: state.nv_] = 0.5
    base = state.integrate(x_next, -away)
    chart = state.Jdiff(base, x_next, crocoddyl.Jcomponent.second)

    def evaluate(x_, u_):
        d = model.createData()
        model.calc(d, x_) if terminal else model.calc(d, x_, u_)
        return state.diff(base, np.array(d.xnext)), d.cost, np.array(d.g)

    columns = []
    for i in range(state.ndx):
        e = np.zeros(state.ndx)
        e[i] = h
        plus, minus = evaluate(state.integrate(x, e), u), evaluate(state.integrate(x, -e), u)
        columns.append([(a - b) / (2 * h) for a, b in zip(plus, minus)])
    nFx, nLx, nGx = (np.array([c[j] for c in columns]).T for j in range(3))

    def rel(a, b):
        return float(np.abs(a - b).max() / max(1.0, np.abs(b).max())) if b.size else 0.0

    errors = {"Lx": rel(Lx, nLx[0] if nLx.ndim > 1 else nLx), "Gx": rel(Gx, nGx)}
    if not terminal:
        errors["Fx"] = rel(chart @ Fx, nFx)
        ucols = []
        for i in range(len(u)):
            e = np.zeros(len(u))
            e[i] = hu
            plus, minus = evaluate(x, u + e), evaluate(x, u - e)
            ucols.append([(a - b) / (2 * hu) for a, b in zip(plus, minus)])
        nFu, nLu, nGu = (np.array([c[j] for c in ucols]).T for j in range(3))
        errors.update(Fu=rel(chart @ Fu, nFu), Lu=rel(Lu, nLu), Gu=rel(Gu, nGu))
    return errors


@needs_solvers
@pytest.mark.parametrize("name", ["paper_impact", "tiago_circle"])
def test_calc_diff_is_the_derivative_of_calc(name):
    """Fx, Fu (the analytical Euler step), Lx, Lu (the costs) and Gx, Gu (the
    torque box, velocity limits, traction cones and tip margin, through the
    free-flyer twin's RNEA derivatives) against central differences of calc,
    at random states, torques and references."""
    _, setup = _setup(name)
    controller = setup.controller
    problem = controller.problem
    robot, state = setup.nominal, problem.state
    rng = np.random.default_rng(7)
    worst: dict = {}
    for trial in range(3):
        theta = controller.outputs.theta_star + rng.uniform(-0.3, 0.3, len(robot.arm_joints))
        q = robot.configuration(*rng.uniform([-3, -3, -np.pi], [3, 3, np.pi]), np.r_[rng.uniform(-1, 1, 2), theta])
        x = np.concatenate([q, 0.5 * rng.standard_normal(robot.k)])
        for model in (problem.running[trial], problem.terminal):
            model.y_des = controller.outputs.evaluate(q, x[robot.model.nq :], check=False).y + rng.normal(
                0, 0.1, controller.outputs.p
            )
            model.tau_g, model.tau_prev = rng.standard_normal(robot.k), rng.standard_normal(robot.k)
            u = None if model.terminal else 2.0 * rng.standard_normal(robot.k)
            for key, value in _derivative_check(model, state, x, u, rng).items():
                worst[key] = max(worst.get(key, 0.0), value)
    assert set(worst) == {"Fx", "Fu", "Lx", "Lu", "Gx", "Gu"}
    assert max(worst.values()) < 1e-6, worst


@needs_solvers
@pytest.mark.parametrize("name", ["paper_impact", "tiago_circle"])
def test_the_ground_rows_are_the_support_models_loads_and_friction(name):
    from mobman_pin.control.mpc.ground import GroundConstraints
    from mobman_pin.model.supports import support_forces

    _, setup = _setup(name)
    robot = setup.nominal
    ground = GroundConstraints(robot, 0.8, 3.0)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = robot.configuration(*rng.uniform([-3, -3, -np.pi], [3, 3, np.pi]), rng.uniform(-1, 1, robot.k))
        eta, etadot = rng.standard_normal(robot.k), rng.standard_normal(robot.k)
        reference = support_forces(robot, q, eta, etadot, friction=0.8)
        w = ground.wrench(q, eta, etadot)
        np.testing.assert_allclose(w, reference.wrench_base, atol=1e-9 * max(1.0, np.abs(w).max()))
        np.testing.assert_allclose(ground.loads(w)[0], reference.normal, atol=1e-7)
        np.testing.assert_allclose(ground.required_friction(w), reference.required_friction, rtol=1e-9)
        g, _ = ground.evaluate(w)
        np.testing.assert_allclose(g[2:], reference.normal[ground.tipping] - 3.0, atol=1e-7)
    assert list(ground.tipping) == ([0, 1, 2] if name == "paper_impact" else [0, 1])


@needs_solvers
def test_a_short_horizon_gives_slsqps_first_torque():
    """4 nodes of 50 ms from the paper's start (the platform 1 m off the
    reference; torque weights of 0.1, which CSQP's ADMM converges on in
    about 90 iterations): CSQP and scipy's SLSQP on the single-shooting transcription
    of the same costs and constraints agree on the first torque to 1e-4, and
    both wheels' traction cones are active at the first node."""
    from scipy.optimize import minimize

    from mobman_pin.control.mpc.problem import HorizonProblem
    from mobman_pin.scenario.experiment import mpc_limits

    scenario, setup = _setup("paper_impact", NOMINAL)
    robot, outputs = setup.nominal, setup.controller.outputs
    settings = MPCSettings(horizon=0.2, node_dt=0.05, torque=0.1, torque_difference=0.1)
    bounds, velocity = mpc_limits(scenario, robot)
    problem = HorizonProblem(
        robot,
        outputs,
        settings,
        lambda t: setup.controller.task.desired(t)[0],
        bounds,
        velocity,
        1.0,
        outputs.theta_star,
    )
    solver = problem.solver
    solver.eps_abs, solver.eps_rel, solver.max_qp_iters = 1e-10, 0.0, 20000
    x0 = np.concatenate([setup.q0, setup.eta0])
    solution = problem.solve(0.0, x0, np.zeros(robot.k), iterations=100)
    assert solution.violation < 1e-8 and solution.gaps < 1e-8

    N, k = problem.N, robot.k
    datas = [m.createData() for m in problem.running]
    terminal = problem.terminal.createData()

    def rollout(U):
        x, cost, rows = x0, 0.0, []
        for i, (model, data) in enumerate(zip(problem.running, datas)):
            model.calc(data, x, U[i * k : (i + 1) * k])
            cost += data.cost
            if i:  # node 0's velocity rows are constants of x0
                rows.append((np.array(data.g), model.g_lb, model.g_ub))
            else:
                keep = np.r_[0:k, model.n_tau + model.n_vel : model.ng]
                rows.append((np.array(data.g)[keep], model.g_lb[keep], model.g_ub[keep]))
            x = np.array(data.xnext)
        problem.terminal.calc(terminal, x)
        rows.append((np.array(terminal.g), problem.terminal.g_lb, problem.terminal.g_ub))
        return cost + terminal.cost, rows

    def inequalities(U):
        out = []
        for g, lo, hi in rollout(U)[1]:
            out += [g[np.isfinite(lo)] - lo[np.isfinite(lo)], hi[np.isfinite(hi)] - g[np.isfinite(hi)]]
        return np.concatenate(out)

    start = np.tile(problem.gravity_torque(setup.q0), N)
    result = minimize(
        lambda U: rollout(U)[0],
        start,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": inequalities}],
        options={"maxiter": 1000, "ftol": 1e-14},
    )
    assert inequalities(result.x).min() > -1e-8
    np.testing.assert_allclose(solution.us[0], result.x[:k], atol=1e-4)
    # the traction cones bind at the first node (the test is not of an unconstrained optimum)
    model = problem.running[0]
    data = model.createData()
    model.calc(data, x0, solution.us[0])
    traction = np.array(data.g)[model.n_tau + model.n_vel :][:2]
    assert np.all(np.abs(traction) < 1e-4)


@needs_solvers
def test_the_loop_records_each_solution_and_keeps_the_rolling_plant_within_its_limits():
    """0.6 s of the paper's scenario on its nominal model: MPC solves at 20
    Hz (13 solutions), records CSQP's KKT residual and the constraints'
    violation of each, and the rolling plant's run is within every physical
    limit (traction at mu = 1, no support lifting, velocity limits); PD-DOB
    from the same start is degraded (the left wheel would need a pull)."""
    from mobman_pin.scenario.experiment import run

    scenario, _ = _setup("paper_impact", {**NOMINAL, "duration": 0.6, "metrics_start": 0.0})
    result = run(scenario)
    summary = result.metadata["mpc"]
    assert summary["solutions"] == 13
    assert np.isfinite(summary["max_kkt"]) and np.isfinite(summary["max_violation"])
    assert result.backend_reason.startswith("compiled plant, Python policy")
    # within every physical limit; its solver's iteration budget ends every plan short of
    # convergence, and its guard finds no torque within every limit at some samples: both said
    reason = result.status_reason
    assert result.status == "degraded" and reason.startswith("the MPC's solver ended 13 of 13 plans short"), reason
    assert "the MPC's guard found no torque within every limit at" in reason, reason
    assert result.health.unconverged_share == 1.0 and 0.0 < result.health.unsolved_share < 0.2
    health = result.health
    assert health.traction_share == 0.0 and health.lift_share == 0.0
    assert result.wheel_friction.max() <= 1.0 and result.support_normal.min() > 0.0
    base = with_values(
        load_scenario(shipped_scenario("paper_impact")), {**NOMINAL, "duration": 0.6, "metrics_start": 0.0}
    )
    pd_dob = run(base)
    assert pd_dob.status == "degraded" and pd_dob.health.traction_share > 0.0


@needs_solvers
def test_the_log_holds_every_solution_and_reset_starts_over():
    _, setup = _setup("paper_impact", NOMINAL, between_updates="decoupling")
    controller = setup.controller
    first = mp.simulate(setup.plant, setup.q0, setup.eta0, 0.1, controller, dt_control=1e-3)
    log = controller.log
    assert log.t == [0.0, 0.05, 0.1]  # the samples t = 0, 1 ms, ..., 0.1 s
    assert all(np.isfinite(log.kkt)) and all(v >= 0.0 for v in log.violation)
    again = mp.simulate(setup.plant, setup.q0, setup.eta0, 0.1, controller, dt_control=1e-3)
    np.testing.assert_array_equal(first.tau, again.tau)
    assert len(controller.log.t) == 3


def test_the_studys_table_writes_each_run_and_each_failure():
    from mobman_pin.studies.reproduce_mpc import first_reason, mpc_table

    rows = [
        {"experiment": "e", "controller": "PD-DOB, clipped", "ended": "diverged at t = 0.003 s", "max_abs_e_m": None},
        {
            "experiment": "e",
            "controller": "MPC",
            "ended": "completed",
            "status": "degraded",
            "reason": first_reason("the left wheel loses contact at t = 0.005 s (and 2 more; see health); a slip"),
            "max_abs_e_m": [0.0123, 0.5, float("nan")],
            "velocity_share": 0.1126,
            "peak_mu": 0.77,
            "min_normal": 0.0,
            "max_slip": None,
            "mpc": {"solutions": 3, "median_wall_s": 1.665, "max_kkt": 46.0},
            "wall_s": 136.0,
        },
    ]
    lines = mpc_table(rows)
    assert lines[2].startswith("| experiment | controller | status |")
    assert "| e | PD-DOB, clipped | diverged at t = 0.003 s |" in lines[4]
    assert (
        "| e | MPC | degraded: the left wheel loses contact at t = 0.005 s (and 2 more; see health) | "
        "12.3, 500.0, - | 11.26 | 0.77 | 0.0 | - | 1665 ms, 46 | 136 |"
    ) == lines[5]
