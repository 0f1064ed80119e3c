"""A run's health (mobman_pin.results.health) and the rolling plant's ground
series (mobman_pin.sim.ground): what they measure, the status and the one
line they give, in the result, its files, the JSON, sweep rows and reports."""

import dataclasses
import json
import os

import numpy as np
import pytest

import mobman_pin as mp
from mobman_pin.compiled import bridge
from mobman_pin.exceptions import MobmanError
from mobman_pin.model.supports import rolling_support_forces
from mobman_pin.results.health import HealthLimits, assess
from mobman_pin.results.metrics import tracking_metrics
from mobman_pin.scenario.experiment import build, run, save_run
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_values
from mobman_pin.sim.ground import ground_series


def short(name, **values):
    return with_values(load_scenario(shipped_scenario(name)), {"duration": 0.1, "metrics_start": 0.05, **values})


@pytest.fixture(scope="module")
def paper_run():
    scenario = short("paper_impact")
    return scenario, run(scenario)


def test_the_paper_start_asks_more_friction_than_the_ground_has(paper_run):
    """The decoupling law's first torques on the paper robot ask for traction and a wheel load the
    ground cannot give: the rolling plant's own forces say so in its status."""
    _, result = paper_run
    health = result.health
    assert result.status == "degraded"
    assert health.first_traction is not None and health.first_traction[0] == 0.0
    assert health.peak_required_friction > 1.0 and health.traction_share > 0.0
    assert "ground mu = 1" in result.status_reason and "at t = 0.000 s" in result.status_reason
    assert health.min_normal_load < 0.0 and "lifts off" in result.status_reason
    # its numbers are the series': the largest friction any wheel needs, the smallest load
    assert health.peak_required_friction == np.max(result.wheel_friction)
    assert health.min_normal_load == np.min(result.support_normal)


def test_limits_set_in_the_scenario_decide_the_verdict():
    lenient = {"health.traction_share": 1.0, "health.lift_share": 1.0, "health.velocity_share": 1.0}
    result = run(short("paper_impact", **lenient))
    assert result.status == "completed" and result.status_reason == ""
    grippy = run(short("paper_impact", **{**lenient, "health.traction_share": 0.0, "plant.ground_friction": 10.0}))
    need = grippy.health.peak_required_friction
    assert grippy.status == ("degraded" if need > 10.0 else "completed")


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("health.saturated_share", 1.5, "at most 1"),
        ("health.lift_share", -0.1, ">= 0"),
        ("health.slip_speed", float("nan"), "finite"),
    ],
)
def test_bad_limits_are_refused_by_key(key, value, message):
    with pytest.raises(MobmanError, match=key.replace(".", r"\.") + ".*" + message):
        short("paper_impact", **{key: value})


def test_the_ground_series_are_the_supports_at_every_sample(paper_run, tiago):
    """The batch path over a run equals the one-sample support forces (tested against a free flyer,
    hand statics and MuJoCo in tests/test_support_loads.py), on the tripod and on TIAGo's springs."""
    scenario, result = paper_run
    plant = build(scenario).plant
    torque = result.tau + result.d + result.friction
    for i in (0, 1, len(result) // 2, len(result) - 1):
        one = rolling_support_forces(plant, result.q[i], result.eta[i], torque[i])
        np.testing.assert_allclose(result.support_normal[i], one.normal, atol=1e-8)
        np.testing.assert_allclose(result.wheel_friction[i], one.required_friction, rtol=1e-9)
        assert result.zmp_margin[i] == pytest.approx(one.zmp_margin, abs=1e-12)
    rng = np.random.default_rng(3)
    q = np.array([tiago.configuration(0.0, 0.0, 0.0, rng.uniform(-0.3, 0.3, tiago.k)) for _ in range(4)])
    eta = rng.normal(scale=0.3, size=(4, tiago.k))
    torque = rng.normal(scale=2.0, size=(4, tiago.k))
    series = ground_series(tiago, q, eta, torque)
    for i in range(4):
        one = rolling_support_forces(tiago, q[i], eta[i], torque[i])
        np.testing.assert_allclose(series.normal[i], one.normal, atol=1e-8)
        assert series.zmp_margin[i] == pytest.approx(one.zmp_margin, abs=1e-12)


def compiled_core():
    """Skip without the compiled core, or fail where MOBMAN_PIN_REQUIRE_CORE=1 (CI)."""
    if bridge.available():
        return
    if os.environ.get("MOBMAN_PIN_REQUIRE_CORE") == "1":
        raise RuntimeError(f"MOBMAN_PIN_REQUIRE_CORE=1 but the compiled core is not usable: {bridge.status()}")
    pytest.skip(f"the compiled core is not usable: {bridge.status()}")


def test_both_backends_give_the_same_ground_series():
    compiled_core()
    scenario = short("paper_impact")
    python, compiled = run(scenario, backend="python"), run(scenario, backend="compiled")
    assert compiled.backend == "compiled"
    np.testing.assert_allclose(python.support_normal, compiled.support_normal, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(python.wheel_friction, compiled.wheel_friction, rtol=1e-8, atol=1e-10)
    assert python.status == compiled.status and python.status_reason == compiled.status_reason


def test_commanded_beyond_the_limits_is_degraded():
    """Limits below every torque the law asks: nearly every sample is clipped."""
    result = run(short("physical_impact", **{"actuators.limits": [0.01, 0.01, 0.01, 0.01]}))
    assert result.health.saturated_share > 0.9
    assert result.status == "degraded" and "beyond the actuators' limits" in result.status_reason
    roomy = run(short("physical_impact", **{"actuators.limits": [1e6, 1e6, 1e6, 1e6]}))
    assert roomy.health.saturated_share == 0.0 and "actuators" not in roomy.status_reason


def synthetic(n=100, k=4, **series):
    t = np.arange(n) * 1e-3
    zeros = np.zeros((n, k))
    base = dict(
        t=t, q=np.zeros((n, 7)), eta=zeros, tau=zeros, d=zeros, d_hat=zeros,
        y=np.zeros((n, 4)), y_des=np.zeros((n, 4)), ee=np.zeros((n, 3)), ee_des=np.zeros((n, 3)),
        joint_names=("right_wheel_joint", "left_wheel_joint", "arm_joint_1", "arm_joint_2"),
    )  # fmt: skip
    return mp.SimulationResult(**{**base, **series})


def measure(result, **options):
    defaults = dict(torque_limits=None, velocity_limits=None, ground_friction=None, unsolved_samples=None)
    return assess(result, window_start=0.0, **{**defaults, **options})


def test_joint_speeds_beyond_the_urdf_limits():
    eta = np.zeros((100, 4))
    eta[10:20, 2] = 12.0  # arm_joint_1 at 1.2 x its 10 rad/s
    health = measure(synthetic(eta=eta), velocity_limits=np.array([40.0, 40.0, 10.0, 10.0]))
    assert health.velocity_share == pytest.approx(0.1) and health.peak_velocity_joint == "arm_joint_1"
    assert health.peak_velocity_ratio == pytest.approx(1.2)
    assert "arm_joint_1 turns at 1.2x its URDF velocity limit (12 of 10) at t = 0.010 s" in health.reasons[0]
    assert measure(synthetic(eta=eta), velocity_limits=np.full(4, 20.0)).reasons == ()
    lenient = HealthLimits(velocity_share=0.2)
    assert measure(synthetic(eta=eta), velocity_limits=np.full(4, 10.0), limits=lenient).reasons == ()


def test_mujoco_slip_and_a_wheel_off_the_ground():
    slip = np.zeros((100, 4))
    slip[50:, 0] = 0.03  # the right wheel slides 3 cm/s from t = 0.05 s
    contact = np.full((100, 3), 50.0)
    contact[70, 1] = 0.0
    result = synthetic(
        base_pose=np.zeros((100, 6)), contact_force=contact, wheel_slip=slip, contact_names=("r", "l", "c")
    )
    health = measure(result)
    assert health.max_slip_speed == pytest.approx(0.03)
    assert any("right wheel slips at 3 cm/s (limit 1 cm/s), from t = 0.050 s" in r for r in health.reasons)
    assert any("the left wheel loses contact at t = 0.070 s" in r for r in health.reasons)
    assert measure(result, limits=HealthLimits(slip_speed=0.05, lift_share=0.5)).reasons == ()


def test_unsolved_qp_samples_count():
    health = measure(synthetic(), unsolved_samples=3)
    assert health.unsolved_share == pytest.approx(0.03)
    assert health.reasons == ("the torque QP left 3 of 100 samples unsolved",)
    assert measure(synthetic(), unsolved_samples=0).reasons == ()


def test_a_window_the_run_never_reached_is_counted():
    health = assess(
        synthetic(), torque_limits=None, velocity_limits=None, ground_friction=None, unsolved_samples=None,
        window_start=5.0,
    )  # fmt: skip
    assert health.window_samples == 0


def test_the_status_is_in_the_files_and_survives_loading(paper_run, tmp_path):
    _, result = paper_run
    paths = save_run(result, tmp_path, "run")
    summary = json.loads(paths["json"].read_text())
    assert summary["status"] == "degraded" and summary["status_reason"] == result.status_reason
    assert summary["health"]["peak_required_friction"] in ("inf", result.health.peak_required_friction)
    loaded = mp.SimulationResult.load(paths["npz"])
    assert loaded.status == "degraded" and loaded.status_reason == result.status_reason
    np.testing.assert_array_equal(loaded.support_normal, result.support_normal)
    assert loaded.support_names == result.support_names
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert {"mu_needed_right", "mu_needed_left", "zmp_margin"} <= set(header)
    assert [h for h in header if h.startswith("normal_")] == [f"normal_{n}" for n in result.support_names]


def test_a_result_file_with_bad_ground_series_is_refused(paper_run, tmp_path):
    _, result = paper_run
    for bad in (
        {"support_normal": result.support_normal[:, :2]},
        {"zmp_margin": np.full(len(result), np.nan)},
        {"wheel_friction": None},
    ):
        with pytest.raises(MobmanError, match="support_normal|zmp_margin|wheel_friction"):
            dataclasses.replace(result, **bad)


def test_every_axis_the_task_has_counts():
    """TIAGo's end effector has a height: max abs e is over x, y and z; the paper robot's z never moves."""
    metrics = tracking_metrics(run(short("tiago_circle", duration=0.3, metrics_start=0.0)), 0.0)
    assert np.isfinite(metrics.max_abs_ez)
    assert metrics.max_abs_e == max(metrics.max_abs_ex, metrics.max_abs_ey, metrics.max_abs_ez)
    planar = tracking_metrics(run(short("paper_impact")), 0.05)
    assert planar.max_abs_ez == 0.0 and planar.max_abs_e == max(planar.max_abs_ex, planar.max_abs_ey)


@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_the_compiled_ground_wrenches_are_the_pythons_per_call(which, request):
    """The twins of the ground's wrench (_core.Robot.ground_wrenches, sim.ground._ground_wrenches) agree
    call by call on random states and torques."""
    from mobman_pin.sim.ground import _ground_wrenches

    compiled_core()
    robot = request.getfixturevalue(which)
    rng = np.random.default_rng(11)
    n = 20
    q = np.array([robot.configuration(*rng.uniform(-2, 2, 3), rng.uniform(-1, 1, robot.k)) for _ in range(n)])
    eta = rng.normal(scale=1.0, size=(n, robot.k))
    torque = rng.normal(scale=5.0, size=(n, robot.k))
    python = _ground_wrenches(robot, q, eta, torque)
    compiled = bridge.robot(robot).ground_wrenches(q, eta, torque, robot.S)
    np.testing.assert_allclose(compiled, python, rtol=1e-10, atol=1e-9 * np.abs(python).max())
    with pytest.raises(ValueError, match="ground_wrenches"):
        bridge.robot(robot).ground_wrenches(q[:, :-1], eta, torque, robot.S)


def test_the_divergence_line_reports_the_norm_it_tested():
    """The blow-up test is on |eta| (the norm): a state whose every joint is
    below the bound but whose norm is above it says so with the norm, not a
    per-joint maximum below the bound it claims to exceed."""
    from mobman_pin.results.failures import BLOW_UP_SPEED, diverged, first_bad

    eta = np.full(4, 0.6 * BLOW_UP_SPEED)  # each joint below the bound, the norm 1.2 times it
    bad = first_bad(np.zeros(7), eta)
    assert bad == f"|eta| exceeds {BLOW_UP_SPEED:g} rad/s (|eta| = 1.2e+04, the norm the test takes)"
    error = diverged(1.0, bad)
    assert error.quantity == "eta" and "diverged at t = 1.0000 s: |eta| exceeds" in str(error)
    assert first_bad(np.zeros(7), np.full(4, 0.4 * BLOW_UP_SPEED)) == ""
