"""The control laws in place of the PD outer loop (docs/design.md, section 18):
PID (mobman_pin/control/laws/pid.py), the boundary-layer sliding mode and super-twisting
(mobman_pin/control/laws/sliding_mode.py), time-delay estimation (mobman_pin/control/laws/tde.py) and
ADRC with the extended state or GPI observer (mobman_pin/control/laws/adrc.py).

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

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from twins import relative_differences, require_core

from mobman_pin.cli import main
from mobman_pin.control.controller import PDGains
from mobman_pin.control.laws.adrc import OMEGA_C, OMEGA_O, ADRCLaw, chain, observer_gain
from mobman_pin.control.laws.base import OuterLoop, PDLaw
from mobman_pin.control.laws.pid import KI, PIDLaw, critical_ki
from mobman_pin.control.laws.sliding_mode import (
    BOUNDARY_LAYER,
    SURFACE_SLOPE,
    SWITCHING_GAIN,
    SlidingModeLaw,
    SuperTwistingLaw,
)
from mobman_pin.control.laws.tde import M_BAR_SCALE, TimeDelayLaw, rule
from mobman_pin.control.references import StraightLine
from mobman_pin.exceptions import MobmanError, ParameterError
from mobman_pin.model import paper
from mobman_pin.scenario.experiment import build, run
from mobman_pin.scenario.files import load_scenario, scenario_digest, shipped_scenario, with_values
from mobman_pin.sim.compiled_policy import compile_controller, compiled_policy
from mobman_pin.sim.plant import simulate

require_core()

TOLERANCE = 1e-10
LAWS = ("pid", "smc", "super_twisting", "tde", "adrc")

#: Short runs of each shipped robot with an impact inside them.
SHORT = {
    "paper_impact": ["duration=2.5", "metrics_start=0", "disturbance.instants=[1.0]"],
    "tiago_circle": ["duration=1.2", "metrics_start=0", "disturbance.instants=[0.5]"],
}


def short(name: str, kind: str, extra=()):
    return load_scenario(shipped_scenario(name), [*SHORT[name], f"controller.law={kind}", *extra])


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


def comparable_state(law) -> np.ndarray:
    """The law's state; ADRC's observer states z_j (m/s^j) times T^j, each in
    metres over one period (its derivative estimates carry the rounding of y
    times gains up to omega_o^n T)."""
    state = law.state()
    if isinstance(law, ADRCLaw):
        z = state[1 : 1 + law.p * law.n].reshape(law.p, law.n) * law.dt ** np.arange(law.n)
        state = np.concatenate([state[:1], z.reshape(-1), state[1 + law.p * law.n :]])
    return state


def assert_same_law_state(a, b):
    x, y = comparable_state(a.law), comparable_state(b.law)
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


@pytest.mark.parametrize("kind", ["pid", "tde"])
def test_a_law_with_the_torque_qp_runs_the_same_in_python_and_on_the_core(kind):
    """The law and the allocation are two choices: a law's zeta through the
    QP on the physical robot's actuator limits, on both backends to the QP's
    own parity (tests/test_qp.py: proxsuite's iterations, 1e-8), and the QP
    does bind (the run differs from the same law clipped)."""
    keys = ["duration=2.5", f"controller.law={kind}", "observer.form=off"]
    scenario = load_scenario(shipped_scenario("physical_impact"), [*keys, 'controller.allocation="qp"'])
    python, compiled = (run(scenario, backend=b) for b in ("python", "compiled"))
    assert compiled.backend == "compiled" and python.qp_active.any()
    for name in ("tau", "tau_commanded", "ee", "qp_deficit"):
        a, b = getattr(python, name), getattr(compiled, name)
        assert np.abs(a - b).max() < 1e-8 * (1 + np.abs(a).max()), name
    assert np.array_equal(python.qp_active, compiled.qp_active)
    clipped = run(load_scenario(shipped_scenario("physical_impact"), keys), backend="compiled")
    assert np.max(np.abs(clipped.tau_commanded - python.tau_commanded)) > 1e-3


@pytest.mark.parametrize(
    "kind, law, allocation",
    [
        ("decoupling", "pd", "decoupling"),
        ("qp", "pd", "qp"),
        ("pid", "pid", "decoupling"),
        ("adrc", "adrc", "decoupling"),
    ],
)
def test_the_old_kind_key_reads_as_law_and_allocation_with_one_warning(kind, law, allocation, tmp_path, capsys):
    with pytest.warns(
        FutureWarning,
        match=rf"controller.kind = '{kind}' is deprecated .* write controller.law = "
        rf"'{law}' and controller.allocation = '{allocation}'",
    ):
        old = PDGains(kind=kind)
    assert (old.law, old.allocation, old.kind) == (law, allocation, None)
    assert old == PDGains(law=law, allocation=allocation)
    file = tmp_path / "old.toml"
    file.write_text(f'name = "old"\nduration = 0.05\n[controller]\nkind = "{kind}"\n')
    assert main(["simulate", str(file), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("mobman: warning: controller.kind") == 1, err
    with pytest.raises(
        ParameterError, match=r"controller.kind = 'pid': is the old key .* controller.allocation = 'qp'"
    ):
        PDGains(kind="pid", allocation="qp")


@pytest.mark.parametrize("name", list(SHORT))
def test_the_gpi_observer_runs_the_same_in_python_and_on_the_core(name, robots):
    scenario = short(name, "adrc", ["controller.order=2"])
    robot = robots[scenario.robot.urdf]
    python, python_controller = run_setup(scenario, robot, "python")
    compiled, compiled_controller = run_setup(scenario, robot, "compiled")
    assert compiled.backend == "compiled"
    assert_close(python, compiled)
    assert python_controller.law.n == 4
    assert_same_law_state(python_controller, compiled_controller)


@pytest.mark.parametrize(
    ("kind", "extra"),
    [
        ("pid", ["controller.integral_limit=0.02"]),
        ("super_twisting", []),
        ("tde", ["controller.m_bar=[0.004, 0.003, 0.06, 0.007]"]),
        ("adrc", ["controller.order=2"]),
    ],
    ids=["pid-clamped", "super_twisting", "tde-m_bar", "adrc-gpi"],
)
def test_the_compiled_controller_runs_each_law_as_a_policy_of_the_python_loop(kind, extra, robot):
    scenario = short("paper_impact", kind, ["duration=1.5", *extra])
    python, python_controller = run_setup(scenario, robot, "python")
    twin, twin_controller = run_setup(scenario, robot, "python", policy_of=lambda c: compiled_policy(c))
    assert twin.backend == "python"
    worst = relative_differences(python, twin)
    assert max(worst.values()) < TOLERANCE, worst
    assert_same_law_state(python_controller, twin_controller)
    if kind == "pid":  # the clamp held the integral in both
        assert np.max(np.abs(twin_controller.law.state())) == 0.02
    if kind == "tde":  # M_bar as given, in the state
        assert np.array_equal(twin_controller.law.state()[-4:], [0.004, 0.003, 0.06, 0.007])


class HalfPD(OuterLoop):
    """A law of one's own: half the paper's PD."""

    def zeta(self, t, y, ydot, yd, yd_dot, yd_ddot, tau_previous):
        return yd_ddot - 35.0 * (ydot - yd_dot) - 50.0 * (y - yd)


def test_a_law_of_ones_own_runs_in_python_and_says_why(robot):
    scenario = short("paper_impact", "pd", ["duration=0.2", "observer.form=off"])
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


# ------------------------------------------------------------------ physics
#: The paper robot on its exact model, no disturbance, the platform point
#: held at a fixed point: a step offset of y1 (y2 starts and stays at 0).
EXACT = ["uncertainty.base_mass_scale=1.0", "uncertainty.arm_mass_scale=1.0", "uncertainty.payload=0.0"]
OFFSET = np.array([0.05, -0.03])  # e(0) of y1 [m]


def step_offset(robot, kind: str, duration: float, offset=OFFSET, extra=()):
    """(t, e (n, p)) of a run of ``kind`` from rest with e(0) = (offset, y2(0)) and e'(0) = 0."""
    base = load_scenario(
        shipped_scenario("paper_impact"),
        [*EXACT, "disturbance.kind=none", f"duration={duration}", "metrics_start=0", f"controller.law={kind}"],
    )
    setup = build(base, robot)
    y0 = setup.controller.outputs.evaluate(setup.q0, setup.eta0).y
    target = (y0[:2] - offset).tolist()
    scenario = with_values(base.replace(reference=StraightLine(tuple(target), (0.0, 0.0))), dict(extra))
    result = run(scenario, robot=robot)
    e = result.y - result.y_des
    assert np.allclose(e[0, :2], offset) and np.all(e[0, 2:] != 0.0)  # y2 starts off th* too
    return result.t, e


def test_pid_error_follows_its_third_order_equation(robot):
    t, e = step_offset(robot, "pid", 3.0)
    kp, kd, ki = paper.KP, paper.KD, KI

    def rhs(_, x):  # x = (I, e, e') per row: e''' + Kd e'' + Kp e' + Ki e = 0
        i, err, rate = x.reshape(3, -1)
        return np.concatenate([err, rate, -kd * rate - kp * err - ki * i])

    p = e.shape[1]
    x0 = np.concatenate([np.zeros(p), e[0], np.zeros(p)])
    predicted = solve_ivp(rhs, (0.0, t[-1]), x0, t_eval=t, rtol=1e-10, atol=1e-12).y[p : 2 * p].T
    miss = np.max(np.abs(e - predicted) / np.abs(e[0]))
    assert miss < 0.01, miss
    # the same run is far from the PD's own prediction: the check sees the integral
    pd = (
        solve_ivp(
            lambda _, x: np.concatenate([x[p:], -kd * x[p:] - kp * x[:p]]),
            (0.0, t[-1]),
            np.concatenate([e[0], np.zeros(p)]),
            t_eval=t,
            rtol=1e-10,
        )
        .y[:p]
        .T
    )
    assert np.max(np.abs(e - pd) / np.abs(e[0])) > 10 * miss


def test_the_default_ki_keeps_every_pole_real_and_is_the_largest_that_does():
    poles = np.roots([1.0, paper.KD, paper.KP, KI])
    assert np.max(np.abs(poles.imag)) < 1e-3 and np.all(poles.real < 0)
    assert np.max(np.abs(np.roots([1.0, paper.KD, paper.KP, 1.01 * KI]).imag)) > 0.05
    assert critical_ki(paper.KP, paper.KD) == KI


#: Sliding-mode gains of the physics tests: Lambda [1/s], K [m/s^2], phi [m/s].
SLOPE, K, PHI = 5.0, 2.0, 0.05
BIG_OFFSET = np.array([0.1, -0.06])


def test_sliding_mode_reaches_its_layer_in_the_predicted_time_then_decays_at_lambda(robot):
    keys = {"controller.surface_slope": SLOPE, "controller.switching_gain": K, "controller.boundary_layer": PHI}
    t, e = step_offset(robot, "smc", 1.5, BIG_OFFSET, keys.items())
    e_dot = np.gradient(e, t, axis=0)
    s = e_dot + SLOPE * e
    p = e.shape[1]
    s0 = SLOPE * np.abs(e[0])
    for row in range(p):
        inside = np.flatnonzero(np.abs(s[:, row]) <= PHI)
        reached = t[inside[0]]
        # outside the layer s' = -K sign(s) exactly (no disturbance): (|s0| - phi) / K, within |s0| / (K - 0)
        assert abs(reached - (s0[row] - PHI) / K) < 3e-3 and reached <= s0[row] / K
        assert np.all(np.abs(s[inside[0] :, row]) <= PHI * 1.01)  # it stays in

    # independent prediction of the whole error: e'' = -Lambda e' - K sat((e' + Lambda e) / phi)
    def rhs(_, x):
        err, rate = x[:p], x[p:]
        return np.concatenate([rate, -SLOPE * rate - K * np.clip((rate + SLOPE * err) / PHI, -1, 1)])

    predicted = solve_ivp(rhs, (0, t[-1]), np.concatenate([e[0], np.zeros(p)]), t_eval=t, rtol=1e-10, max_step=1e-3)
    assert np.max(np.abs(e - predicted.y[:p].T) / np.abs(e[0])) < 0.01
    late = t > 1.0  # s has settled: e' = -Lambda e
    rate = np.polyfit(t[late], np.log(np.abs(e[late, 0])), 1)[0]
    assert rate == pytest.approx(-SLOPE, rel=0.03)


def test_super_twisting_converges_in_finite_time_then_decays_at_lambda(robot):
    k1, k2 = 2.0, 3.0
    keys = {"controller.surface_slope": SLOPE, "controller.k1": k1, "controller.k2": k2}
    t, e = step_offset(robot, "super_twisting", 2.0, BIG_OFFSET, keys.items())
    s = np.gradient(e, t, axis=0) + SLOPE * e

    p = e.shape[1]
    # s' = -k1 |s|^1/2 sign(s) + w, w' = -k2 sign(s) per row, by Euler steps of 10 us (a discontinuous
    # right-hand side: an adaptive solver only shrinks its step at every crossing)
    h, s0 = 1e-5, SLOPE * e[0]
    s_, w = s0.copy(), np.zeros(p)
    last_above = np.zeros(p)
    small = 1e-2 * np.abs(s0)
    for step in range(1, int(t[-1] / h) + 1):
        sign = np.sign(s_)
        s_, w = s_ + h * (-k1 * np.sqrt(np.abs(s_)) * sign + w), w - h * k2 * sign
        last_above[np.abs(s_) > small] = step * h
    for row in range(p):
        expected = last_above[row]  # the last time |s| is above 1 % of |s0|
        measured = t[np.flatnonzero(np.abs(s[:, row]) > small[row])[-1]]
        assert expected < 1.6 and measured == pytest.approx(expected, abs=0.005)
    late = t > 1.0  # s = 0 on row 0: e' = -Lambda e
    rate = np.polyfit(t[late], np.log(np.abs(e[late, 0])), 1)[0]
    assert rate == pytest.approx(-SLOPE, rel=0.03)


def exact_run(robot, kind: str, dt: float, duration: float, extra=(), patch=None):
    """(the torques (n, k) of ``kind``, the paper PD's torques at the same
    samples) on the exact model from the paper's start, no disturbance, at
    control period dt [s]; ``patch(controller)`` before the run (Python loop)."""
    scenario = load_scenario(
        shipped_scenario("paper_impact"),
        [*EXACT, "disturbance.kind=none", f"duration={duration}", "metrics_start=0", f"dt_control={dt}"]
        + [f"dt_plant={dt}", f"controller.law={kind}", *extra],
    )
    setup = build(scenario, robot)
    pd = build(with_values(scenario, {"controller.law": "pd", "observer.form": "off"}), robot).controller
    assert pd.observer is None
    if patch is not None:
        patch(setup.controller)
    law_torques, pd_torques = [], []
    compute = setup.controller.compute

    def both(t, q, eta):
        step = compute(t, q, eta)
        law_torques.append(step.tau.copy())
        pd_torques.append(pd.compute(t, q, eta).tau)
        return step

    setup.controller.compute = both
    simulate(
        setup.plant, setup.q0, setup.eta0, duration, setup.controller, dt_control=dt, dt_plant=dt, backend="python"
    )
    return np.array(law_torques), np.array(pd_torques)


def exact_inertia(controller):
    """M_bar = the exact M~(q) at each sample (test only: a full matrix)."""
    controller.law.inertia = lambda M: M


def test_tde_with_the_exact_inertia_is_the_decoupling_law_up_to_order_t(robot):
    misses = []
    for dt in (1e-3, 5e-4):
        tde, pd = exact_run(robot, "tde", dt, 0.3, patch=exact_inertia)
        assert np.array_equal(tde[0], pd[0])  # H_hat = C~ at the first sample
        misses.append(np.max(np.abs(tde - pd)) / np.max(np.abs(pd)))
    assert misses[0] < 0.02 and misses[1] / misses[0] == pytest.approx(0.5, abs=0.1), misses
    default, pd = exact_run(robot, "tde", 1e-3, 0.3)  # the default M_bar: far from M~, a torque of its own
    assert np.max(np.abs(default - pd)) / np.max(np.abs(pd)) > 10 * misses[0]


def pd_prediction(t, e, kp, kd):
    """The PD's error e'' + kd e' + kp e = 0 from e(0) = e[0], e'(0) = 0, at t."""
    p = e.shape[1]
    x0 = np.concatenate([e[0], np.zeros(p)])
    rhs = lambda _, x: np.concatenate([x[p:], -kd * x[p:] - kp * x[:p]])  # noqa: E731
    return solve_ivp(rhs, (0.0, t[-1]), x0, t_eval=t, rtol=1e-10, atol=1e-12).y[:p].T


def test_tde_error_follows_the_pds_equation_up_to_the_estimations_lag(robot):
    misses = {}
    for scale in (M_BAR_SCALE, 1.0):  # the compiled loop
        t, e = step_offset(robot, "tde", 2.0, extra=[("controller.m_bar_scale", scale)])
        misses[scale] = np.max(np.abs(e - pd_prediction(t, e, paper.KP, paper.KD)) / np.abs(e[0]))
    # H_hat lags H by about T M / M_bar: the miss falls as 1 / s (PID's integral misses it by 0.16)
    assert misses[1.0] < 0.012 and misses[M_BAR_SCALE] < 0.07, misses
    assert 4.0 < misses[M_BAR_SCALE] / misses[1.0] < 1.0 / M_BAR_SCALE, misses


def test_adrc_error_follows_its_design_equation(robot):
    t, e = step_offset(robot, "adrc", 2.0)  # zeta = yd'' + 2 w e' + w^2 e - f_hat: e'' + 2 w e' + w^2 e = 0
    miss = np.max(np.abs(e - pd_prediction(t, e, OMEGA_C**2, 2.0 * OMEGA_C)) / np.abs(e[0]))
    assert miss < 0.02, miss
    assert np.max(np.abs(e - pd_prediction(t, e, paper.KP, paper.KD)) / np.abs(e[0])) > 10 * miss


class Channel:
    """One output of y'' = v + f with v = the torque (G = 1, g = 0): what the
    law's record hook keeps of a sample."""

    Phi = np.eye(1)
    phidot_eta = np.zeros(1)


def channel_run(order: int, slope: float, dt: float, duration: float, omega_o: float = 40.0, offset: float = 2.0):
    """(t, f - f_hat, y) of ADRC on y'' = v + f, f = offset + slope t, from
    rest at y = yd = 0: each period integrated in closed form (v held)."""
    law = ADRCLaw(1, 1, omega_c=5.0, omega_o=omega_o, order=order, dt=dt)
    x, tau, zero = np.zeros(2), np.zeros(1), np.zeros(1)
    times, misses, ys = [], [], []
    for k in range(round(duration / dt) + 1):
        t = k * dt
        tau = law.zeta(t, x[:1], x[1:], zero, zero, zero, tau)
        times.append(t), misses.append(offset + slope * t - law.disturbance()[0]), ys.append(x[0])
        law.record(Channel, np.eye(1), np.zeros(1))
        a = tau[0] + offset + slope * t  # y'' over the period: a + slope s
        x = np.array([x[0] + dt * x[1] + dt * dt / 2 * a + slope * dt**3 / 6, x[1] + dt * a + slope * dt * dt / 2])
    return np.array(times), np.array(misses), np.array(ys)


def error_dynamics(order: int, slope: float, t: np.ndarray, omega_o: float = 40.0, offset: float = 2.0):
    """f - f_hat of the continuous observer with the gains of (s + omega_o)^n,
    e' = (A - l e_1^T) e + e_n f^(m), from the first sample's error (0, 0, f, f', ...)."""
    n = order + 2
    gains = np.array([math.comb(n, i) * omega_o**i for i in range(1, n + 1)])
    A = np.diag(np.ones(n - 1), 1) - np.outer(gains, np.eye(n)[0])
    forcing = np.zeros(n)
    e0 = np.zeros(n)
    e0[2] = offset
    if order == 1:
        forcing[-1] = slope  # f' drives the last state
    else:
        e0[3] = slope  # f'' = 0: modelled exactly
    return solve_ivp(lambda _, x: A @ x + forcing, (0, t[-1]), e0, t_eval=t, rtol=1e-11, atol=1e-13).y[2]


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("slope", [0.0, 3.0], ids=["constant", "ramp"])
def test_the_observers_error_decays_as_its_design_polynomial_predicts(order, slope):
    misses = []
    for dt in (1e-3, 5e-4):
        t, miss, _ = channel_run(order, slope, dt, 0.8)
        predicted = error_dynamics(order, slope, t)
        misses.append(np.max(np.abs(miss - predicted)) / np.max(np.abs(predicted)))
    assert misses[0] < 0.02 and misses[1] / misses[0] == pytest.approx(0.5, abs=0.1), misses  # O(omega_o T)
    if slope and order == 1:  # the classic observer lags a ramp by 3 slope / omega_o
        assert miss[-1] == pytest.approx(3.0 * slope / 40.0, rel=0.01)  # to O(omega_o T)
    else:
        assert abs(miss[-1]) < 1e-3 * abs(miss).max()


def test_the_gpi_observer_tracks_a_ramp_with_no_steady_error_where_the_eso_does_not():
    _, _, classic = channel_run(1, 3.0, 1e-3, 8.0)
    _, _, gpi = channel_run(2, 3.0, 1e-3, 8.0)
    # order 1: the f lag 3 slope / omega_o leaves y = f_lag / omega_c^2 + the lag of z_1, z_2
    assert classic[-1] == pytest.approx(classic[-500], rel=1e-3) and abs(classic[-1]) > 1e-3
    # order 2: f and f' exact, only the hold remains: zeta is held while f ramps, slope T / 2 on average
    assert gpi[-1] == pytest.approx(gpi[-500], rel=1e-6) and abs(gpi[-1]) < 0.01 * abs(classic[-1])
    assert gpi[-1] == pytest.approx(3.0 * 1e-3 / 2.0 / 5.0**2, rel=5e-3)


def test_the_observer_gains_place_every_pole_at_the_image_of_minus_omega_o():
    for n in (3, 4, 5):
        Phi, Gamma = chain(n, 1e-3)
        L = observer_gain(n, 1e-3, 40.0)
        closed = Phi - np.outer(Phi @ L, np.eye(n)[0])
        # the characteristic polynomial (exact, unlike a multiple root's eigenvalues) is (z - beta)^n
        expected = np.poly(np.full(n, math.exp(-0.04)))
        assert np.allclose(np.poly(closed), expected, rtol=0, atol=1e-12)
        assert Gamma[0] == pytest.approx(0.5e-6) and Gamma[1] == 1e-3
    assert OMEGA_C == 0.5 * math.sqrt(paper.KP) and OMEGA_O == 50.0 * OMEGA_C


def test_the_m_bar_rule_meets_the_stability_condition_at_the_start(robots):
    for name in SHORT:
        scenario = load_scenario(shipped_scenario(name))
        setup = build(scenario, robots[scenario.robot.urdf])
        M, _ = setup.controller.robot.mass_and_bias(setup.q0, setup.eta0, setup.controller.robot.create_data())
        for scale, inside in ((M_BAR_SCALE, True), (1.0, True), (1.99, True), (2.01, False)):
            rho = np.max(np.abs(np.linalg.eigvals(np.eye(len(M)) - np.linalg.solve(M, np.diag(rule(M, scale))))))
            assert (rho < 1.0) == inside, (name, scale, rho)
        diagonal = np.max(np.abs(np.linalg.eigvals(np.eye(len(M)) - np.linalg.solve(M, np.diag(np.diag(M))))))
        assert diagonal > 5.0  # diag M~ itself breaks it: the wheels couple through the base
    law = TimeDelayLaw(np.full(4, paper.KP), np.full(4, paper.KD), 4)
    assert not np.any(law.state()) and law.state().size == 9
    with pytest.raises(ParameterError, match="keeps 9 numbers"):
        law.set_state(np.zeros(4))
    with pytest.raises(ParameterError, match="needs the number of joints"):
        PDGains(law="tde").control_law(4, 1e-3)


# --------------------------------------------------------------------- keys
BAD_KEYS = [
    ({"law": "pid", "ki": -1.0}, "controller.ki", "must be >= 0"),
    ({"law": "pid", "ki": float("nan")}, "controller.ki", "must be finite"),
    ({"law": "pid", "ki": [1.0, 2.0, 3.0]}, "controller.ki", "expected one number or 4"),
    ({"law": "pid", "ki": True}, "controller.ki", "expected a number"),
    ({"law": "pid", "integral_limit": 0.0}, "controller.integral_limit", "must be > 0"),
    ({"law": "smc", "boundary_layer": 0.0}, "controller.boundary_layer", "must be > 0"),
    ({"law": "smc", "boundary_layer": -0.1}, "controller.boundary_layer", "must be > 0"),
    ({"law": "smc", "switching_gain": float("inf")}, "controller.switching_gain", "must be finite"),
    ({"law": "smc", "surface_slope": [1.0, 2.0]}, "controller.surface_slope", "expected one number or 4"),
    ({"law": "smc", "k1": 1.0}, "controller.k1", "is a setting of law = 'super_twisting', not of 'smc'"),
    ({"law": "smc", "kp": 50.0}, "controller.kp", "is not read by law = 'smc'"),
    ({"law": "super_twisting", "k2": 10.0}, "controller.k2", "is given without controller.k1"),
    ({"law": "super_twisting", "k1": 10.0}, "controller.k1", "is given without controller.k2"),
    ({"law": "super_twisting", "k1": 1.0, "k2": 0.0}, "controller.k2", "must be > 0"),
    ({"law": "pd", "ki": 1.0}, "controller.ki", "is a setting of law = 'pid', not of 'pd'"),
    ({"allocation": "qp", "boundary_layer": 1.0}, "controller.boundary_layer", "is a setting of law = 'smc'"),
    ({"law": "pid", "weights": 2.0}, "controller.allocation", "settings of allocation = 'qp'"),
    ({"law": "decoupling"}, "controller.law", "allowed: pd, pid, smc, super_twisting, tde, adrc"),
    ({"allocation": "pid"}, "controller.allocation", "allowed: decoupling, qp"),
    ({"law": "tde", "m_bar": 0.0}, "controller.m_bar", "must be > 0"),
    ({"law": "tde", "m_bar": -0.1}, "controller.m_bar", "must be > 0"),
    ({"law": "tde", "m_bar": float("nan")}, "controller.m_bar", "must be finite"),
    ({"law": "tde", "m_bar": [0.1, 0.2, 0.3]}, "controller.m_bar", "expected one number or 4, one per joint"),
    ({"law": "tde", "m_bar_scale": 0.0}, "controller.m_bar_scale", "must be a number > 0"),
    ({"law": "tde", "m_bar_scale": float("inf")}, "controller.m_bar_scale", "must be a number > 0"),
    ({"law": "tde", "omega_o": 10.0}, "controller.omega_o", "is a setting of law = 'adrc', not of 'tde'"),
    ({"law": "adrc", "omega_o": 0.0}, "controller.omega_o", "must be > 0"),
    ({"law": "adrc", "omega_c": -1.0}, "controller.omega_c", "must be > 0"),
    ({"law": "adrc", "omega_c": float("nan")}, "controller.omega_c", "must be finite"),
    ({"law": "adrc", "omega_o": [1.0, 2.0]}, "controller.omega_o", "expected one number or 4"),
    ({"law": "adrc", "order": 0}, "controller.order", "expected an integer from 1 to 4"),
    ({"law": "adrc", "order": 5}, "controller.order", "expected an integer from 1 to 4"),
    ({"law": "adrc", "order": 1.5}, "controller.order", "expected an integer from 1 to 4"),
    ({"law": "adrc", "order": True}, "controller.order", "expected an integer from 1 to 4"),
    ({"law": "adrc", "order": "2"}, "controller.order", "expected an integer from 1 to 4"),
    (
        {"law": "adrc", "kd": 20.0},
        "controller.kd",
        "is not read by law = 'adrc'; its gains are omega_c, omega_o, order",
    ),
    ({"law": "adrc", "m_bar": 0.1}, "controller.m_bar", "is a setting of law = 'tde', not of 'adrc'"),
]


@pytest.mark.parametrize(("values", "key", "why"), BAD_KEYS, ids=[f"{k}-{v}" for v, k, _ in BAD_KEYS])
def test_a_bad_gain_is_one_error_naming_it(values, key, why):
    table = {f"controller.{name}": value for name, value in values.items()}
    with pytest.raises(MobmanError) as info:
        with_values(load_scenario(shipped_scenario("paper_impact")), table)
    message = str(info.value)
    assert key in message and why in message and "\n" not in message, message


@pytest.mark.parametrize("kind", ["tde", "adrc"])
def test_the_joint_space_laws_refuse_the_observer_too(kind, tmp_path):
    file = tmp_path / f"{kind}.toml"
    file.write_text(f'name = "{kind}"\n[controller]\nlaw = "{kind}"\n[observer]\nform = "literal"\n')
    with pytest.raises(MobmanError, match=rf"controller.law = '{kind}': runs without the disturbance observer"):
        load_scenario(file)
    assert not load_scenario(shipped_scenario("paper_impact"), [f"controller.law={kind}"]).observer_on


def test_a_law_refuses_the_observer_and_runs_without_the_default_one(tmp_path):
    file = tmp_path / "pid.toml"
    file.write_text('name = "pid"\n[controller]\nlaw = "pid"\n[observer]\nform = "literal"\n')
    with pytest.raises(
        MobmanError,
        match=r"controller.law = 'pid': runs without the disturbance observer .* \(form 'literal'\): leave "
        r"\[observer\] out or add --set observer.form=off",
    ):
        load_scenario(file)
    file.write_text('name = "pid"\n[controller]\nlaw = "pid"\n')
    scenario = load_scenario(file)
    assert build(scenario).controller.observer is None and not scenario.observer_on
    switched = load_scenario(shipped_scenario("paper_impact"), ["controller.law=smc"])  # a PD-DOB file, switched
    assert not switched.observer_on
    again = with_values(switched, {"controller.law": "pid"})  # the resolved table of a law, switched again
    assert again.controller.law == "pid" and not again.observer_on


def test_a_scenario_without_the_new_keys_keeps_its_digest_and_a_law_changes_it():
    paper_impact = load_scenario(shipped_scenario("paper_impact"))
    assert scenario_digest(paper_impact) == "91016e683bf27619"  # before the laws
    digests = {scenario_digest(with_values(paper_impact, {"controller.law": kind})) for kind in LAWS}
    assert len(digests) == len(LAWS) and scenario_digest(paper_impact) not in digests
    pid = with_values(paper_impact, {"controller.law": "pid"})
    assert scenario_digest(with_values(pid, {"controller.ki": KI})) != scenario_digest(pid)  # a key given is recorded


def test_the_integral_clamp_holds_the_integral_and_the_laws_default_gains(robot):
    law = PIDLaw(np.full(4, paper.KP), np.full(4, paper.KD), KI, 0.01, 1e-3)
    zero = np.zeros(4)
    for _ in range(100):
        law.zeta(0.0, np.full(4, 1.0), zero, zero, zero, zero, zero)
    assert np.array_equal(law.state(), np.full(4, 0.01))
    law.reset()
    assert not np.any(law.state())
    smc = SlidingModeLaw(4)
    assert smc.layer[0] == pytest.approx(smc.gain[0] / (paper.KD - SURFACE_SLOPE))
    assert SURFACE_SLOPE * (paper.KD - SURFACE_SLOPE) == pytest.approx(paper.KP)  # the PD's poles inside the layer
    assert (SWITCHING_GAIN, BOUNDARY_LAYER) == (smc.gain[0], smc.layer[0])
    st = SuperTwistingLaw(4)
    assert (st.k1[0], st.k2[0]) == pytest.approx((30.0, 440.0))
    with pytest.raises(ParameterError, match="keeps 4 numbers"):
        st.set_state(np.zeros(3))
    with pytest.raises(ParameterError, match="dt_control"):
        PDGains(law="pid").control_law(4, None)


def test_gpi_is_named_as_adrc_of_order_two():
    """'gpi' labels the GPI observer in the comparison's tables; as a law it
    points to what it is."""
    with pytest.raises(
        ParameterError, match=r"controller.law = 'gpi': the GPI observer is law = 'adrc' with order = 2"
    ):
        PDGains(law="gpi")
