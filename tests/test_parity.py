"""The compiled core against the Python loop, feature by feature.

tests/test_core.py compares the two backends on every shipped scenario;
here scenarios are drawn (tests/strategies.py) across everything the core
implements, and each feature is also compared in an explicit case of its
own, so that it is compared even when the draws miss it: half-sine impacts,
the square 3-joint spatial arm (the core's LU branch), the damped inverse of
TIAGo's redundant arm, the arm circle in the xy, xz and yz planes, the
order-2 literal observer, an external pose with a delay, lag + limits +
Coulomb friction, dt_plant = dt_control / 4, a divergence.

Every run is short (under 0.5 s simulated) and runs on both backends; every
series must agree to 1e-10 relative, each against its own largest magnitude,
with the same message and length, and the compiled run must have run
compiled (a feature the core does not implement would fall back to Python
under "auto" and be refused under "compiled"). A run that fails must fail on
both, with the same error, and its partial results must agree as well.

MOBMAN_PIN_PARITY_EXAMPLES sets the number of drawn scenarios (25); the
draws are derandomized, so CI sees the same cases every time.
"""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import HALF_SINE, TIAGO_NEAR_SINGULAR_ARM, scenario_of, scenario_tables, scenarios
from twins import relative_differences, require_core

from mobman_pin.control.references import ArmCircle, Circle, FigureEight, StraightLine
from mobman_pin.exceptions import MobmanError
from mobman_pin.scenario.experiment import run
from mobman_pin.scenario.files import scenario_from_table
from mobman_pin.scenario.records import Scenario
from mobman_pin.sim.disturbances import Combined, Impact, Vibratory

require_core()

TOLERANCE = 1e-10
EXAMPLES = int(os.environ.get("MOBMAN_PIN_PARITY_EXAMPLES", "25"))


def assert_same_results(python, compiled, tolerance=TOLERANCE):
    assert (python.backend, compiled.backend) == ("python", "compiled")
    assert python.message == compiled.message
    assert len(python) == len(compiled)
    assert python.partial == compiled.partial
    worst = relative_differences(python, compiled)
    assert all(np.isfinite(v) for v in worst.values()), worst
    assert max(worst.values(), default=0.0) < tolerance, {k: f"{v:.2e}" for k, v in worst.items()}
    return worst


def run_both(scenario: Scenario, robots: dict):
    """Both backends' (result or error) for a scenario, the robot loaded once."""
    robot = robots[scenario.robot.urdf]
    assert tuple(robot.arm_joints) == scenario.robot.arm and tuple(robot.wheel_joints) == scenario.robot.wheels
    outcomes = {}
    for backend in ("python", "compiled"):
        try:
            outcomes[backend] = run(scenario, robot=robot, backend=backend)
        except MobmanError as exc:
            outcomes[backend] = exc
    return outcomes["python"], outcomes["compiled"]


def assert_parity(scenario: Scenario, robots: dict):
    """Both backends run the scenario the same way; returns (python,
    compiled) results (None when both failed the same way)."""
    python, compiled = run_both(scenario, robots)
    failed = [isinstance(o, Exception) for o in (python, compiled)]
    if any(failed):
        assert all(failed), f"only one backend failed: python {python!r}, compiled {compiled!r}"
        assert (type(python), str(python)) == (type(compiled), str(compiled))
        partial_python, partial_compiled = getattr(python, "result", None), getattr(compiled, "result", None)
        assert (partial_python is None) == (partial_compiled is None)
        if partial_python is not None:
            assert partial_python.partial and partial_compiled.partial
            assert_same_results(partial_python, partial_compiled)
        return None
    assert compiled.metadata["backend"] == "compiled"
    assert_same_results(python, compiled)
    assert python.metadata["redundancy"] == compiled.metadata["redundancy"]  # damped_samples included
    return python, compiled


@pytest.mark.slow
# ------------------------------------------------------------ drawn scenarios
@settings(
    max_examples=EXAMPLES,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(data=st.data())
def test_drawn_scenarios_agree(data, robots, spatial_arm_file):
    scenario = data.draw(scenarios(str(spatial_arm_file)), label="scenario")
    assert_parity(scenario, robots)


# --------------------------------------------------------- one per feature
FEATURES = {
    "half-sine impacts": ("paper", HALF_SINE),
    "half-sine impacts, literal observer": ("paper", {**HALF_SINE, "observer.form": "literal"}),
    "rectangular impacts": ("paper", {**HALF_SINE, "disturbance.shape": "rectangle"}),
    "vibratory": (
        "paper",
        {
            "disturbance.kind": "vibratory",
            "disturbance.amplitudes": [0.5, 0.25],
            "disturbance.frequencies": [3.0, 7.5],
            "disturbance.phases": [0.3, -1.0],
        },
    ),
    "combined": (
        "paper",
        {
            "disturbance.kind": "combined",
            "disturbance.vibratory": {"amplitudes": [0.5], "frequencies": [4.0]},
            "disturbance.impact": {"instants": [0.1], "amplitude": -3.0, "duration": 0.08, "shape": "half_sine"},
        },
    ),
    "figure eight": (
        "paper",
        {"reference": {"kind": "figure_eight", "center": [5.5, 3.5], "size": 1.5, "angular_rate": 0.5}},
    ),
    "line": ("paper", {"reference": {"kind": "line", "start": [5.5, 3.5], "velocity": [0.3, -0.2]}}),
    "planar arm circle (xy)": (
        "paper",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xy", "angular_rate": 2.0}},
    ),
    "square 3-joint arm": ("spatial", HALF_SINE),
    "square 3-joint arm, circle in xy": (
        "spatial",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xy", "angular_rate": 2.0}},
    ),
    "square 3-joint arm, circle in xz": (
        "spatial",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xz", "angular_rate": 2.0}},
    ),
    "square 3-joint arm, circle in yz": (
        "spatial",
        {"arm_reference": {"kind": "circle", "radius": 0.05, "plane": "yz", "angular_rate": 2.0}},
    ),
    "TIAGo position, circle in xz": (
        "tiago",
        {
            "arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xz"},
            "disturbance": {
                "kind": "impact",
                "instants": [0.1],
                "amplitude": 2.0,
                "shape": "half_sine",
                "duration": 0.1,
            },
        },
    ),
    "TIAGo pose, circle in xy": (
        "tiago",
        {"task.output": "pose", "arm_reference": {"kind": "circle", "radius": 0.05, "plane": "xy"}},
    ),
    "TIAGo, damping on at every sample": ("tiago", {"redundancy.singular_condition": 1.5, "redundancy.damping": 0.1}),
    "literal observer of order 2": (
        "paper",
        {"observer.form": "literal", "observer.order": 2, "disturbance.kind": "vibratory"},
    ),
    "momentum observer of order 2": ("paper", {"observer.order": 2, **HALF_SINE}),
    "no observer": ("paper", {"observer.form": "off", **HALF_SINE}),
    "external pose with a delay": (
        "paper",
        {
            "sensors": {
                "enabled": True,
                "counts": 0,
                "pose": "external",
                "pose_noise": [1e-3, 1e-3, 1e-3],
                "delay": 3,
                "position_noise": 1e-4,
                "velocity_noise": 1e-3,
                "seed": 7,
            },
            "observer.order": 2,
            **HALF_SINE,
        },
    ),
    "odometry with filtered rates": (
        "paper",
        {
            "sensors": {
                "enabled": True,
                "counts": 0,
                "velocity_cutoff": 100.0,
                "delay": 1,
                "position_noise": 1e-5,
                "seed": 3,
            },
            **HALF_SINE,
        },
    ),
    "lag + limits + Coulomb friction": (
        "paper",
        {
            "actuators": {"limits": [3.0, 3.0, 2.0, 2.0], "lag": 0.01},
            "friction": {"viscous": 0.05, "coulomb": 0.2},
            **HALF_SINE,
        },
    ),
    "URDF limits, per-joint friction": (
        "paper",
        {
            "actuators": {"limits": "urdf", "lag": 0.002},
            "friction": {"viscous": [0.02, 0.02, 0.05, 0.05], "coulomb": [0.2, 0.2, 0.3, 0.3]},
            **HALF_SINE,
        },
    ),
    "dt_plant = dt_control / 4": ("paper", {"dt_plant": 0.00025, **HALF_SINE}),
    "dt_plant = dt_control / 3 at 2 ms": ("paper", {"dt_control": 0.002, "dt_plant": 0.002 / 3, **HALF_SINE}),
    "the physical robot's parts on TIAGo": (
        "tiago",
        {
            "sensors": {"enabled": True, "counts": 0, "velocity_cutoff": 100.0, "delay": 1, "seed": 1},
            "actuators": {"limits": "urdf", "lag": 0.002},
            "friction": {"viscous": 0.02, "coulomb": 0.1},
            "observer.order": 2,
            "dt_plant": 0.0005,
        },
    ),
}


@pytest.mark.parametrize("feature", list(FEATURES))
def test_each_feature_agrees(feature, robots, spatial_arm_file):
    kind, values = FEATURES[feature]
    results = assert_parity(scenario_of(kind, spatial_arm_file, **values), robots)
    assert results is not None, "the case is meant to complete"
    python, _ = results
    assert python.message == "completed"


def test_the_damped_inverse_switches_on_near_a_singularity_and_agrees(robots, spatial_arm_file):
    """TIAGo's pose output from arm_6_joint = 0 (arm_5 and arm_7 aligned):
    cond(Phi_r) starts above the singular condition, so the damped inverse
    runs on the first samples, on both backends for the same samples."""
    from mobman_pin.control.outputs import condition_number
    from mobman_pin.scenario.experiment import build

    scenario = scenario_of(
        "tiago", spatial_arm_file, **{"task.output": "pose", "initial.arm": list(TIAGO_NEAR_SINGULAR_ARM)}
    )
    setup = build(scenario, robots["tiago"])
    start = setup.controller.outputs.evaluate(setup.q0, setup.eta0, check=False)
    assert condition_number(start.blocks[1]) > scenario.redundancy.singular_condition
    python, compiled = assert_parity(scenario, robots)
    damped = python.metadata["redundancy"]["damped_samples"]
    assert 0 < damped < len(python), damped
    assert compiled.metadata["redundancy"]["damped_samples"] == damped


def test_a_divergence_stops_both_at_the_same_sample_with_the_same_error(robots, spatial_arm_file):
    for kind in ("paper", "spatial"):
        scenario = scenario_of(kind, spatial_arm_file, **{**HALF_SINE, "disturbance.amplitude": 1e7})
        python, compiled = run_both(scenario, robots)
        assert isinstance(python, MobmanError) and "diverged" in str(python), python
        assert assert_parity(scenario, robots) is None
        assert 0 < len(python.result) == len(compiled.result) < round(scenario.timing.duration * 1e3) + 1
        assert compiled.result.backend == "compiled"


#: A draw the strategy once produced (shrunk by Hypothesis): 5 N m limits on
#: every joint against a 1 m initial error, raw backward-difference rates at
#: 2 ms. The saturated loop lets the arm swing; at t = 0.07 s it comes out of
#: saturation ringing (the arm's commanded torque 4.6, 7.0, 12.7, 27, 61 N m
#: on successive samples) and every difference grows tenfold per sample for
#: four samples. The backends differ by 4e-13 in eta before that and by
#: 5.0e-10 of tau's scale (1.7e-10 of tau_commanded's) after it; the Python
#: loop against itself with x0 moved by one ulp differs by 1.3e-9 and 4.5e-10:
#: the scenario amplifies rounding, neither backend is wrong.
ILL_CONDITIONED = {
    "duration": 0.1,
    "dt_control": 0.002,
    "dt_plant": 0.002,
    "reference": {"kind": "circle", "center": [0.0, 0.0], "radius": 1.0, "angular_rate": 1.0, "phase": 0.0},
    "initial": {"base": [1.0, 0.0, 0.0], "wheels": [0.0, 0.0], "arm": [1.0, -0.5]},
    "arm_reference": {"kind": "circle", "radius": 0.0625, "angular_rate": 0.0, "plane": "xy"},
    "controller": {"kp": [50.0, 51.0, 76.0, 50.0], "kd": [33.0, 33.0, 30.0, 30.0]},
    "observer": {"form": "off"},
    "disturbance": {"kind": "none"},
    "uncertainty": {"base_mass_scale": 1.0, "arm_mass_scale": 1.0, "payload": 0.0},
    "sensors": {"enabled": True, "counts": 0},
    "actuators": {"limits": [5.0, 5.0, 5.0, 5.0]},
}


@pytest.mark.xfail(
    strict=True,
    reason="ill-conditioned, not a backend difference: the saturated loop rings at "
    "t = 0.07 s and amplifies the backends' 4e-13 to 5.0e-10 of tau's scale; one ulp in x0 "
    "moves the Python loop against itself by 1.3e-9 (see ILL_CONDITIONED)",
)
def test_a_ringing_saturated_loop_amplifies_rounding_past_the_tolerance(robots):
    assert_parity(scenario_from_table(ILL_CONDITIONED), robots)


def test_the_ringing_saturated_loop_amplifies_a_one_ulp_change_in_python_alone(robots):
    """The cause of the xfail above, measured on the Python loop alone."""
    table = {
        **ILL_CONDITIONED,
        "initial": {**ILL_CONDITIONED["initial"], "base": [float(np.nextafter(1.0, 2.0)), 0.0, 0.0]},
    }
    a = run(scenario_from_table(ILL_CONDITIONED), robot=robots[""], backend="python")
    b = run(scenario_from_table(table), robot=robots[""], backend="python")
    assert np.abs(a.tau - b.tau).max() / np.abs(a.tau).max() > TOLERANCE


# ------------------------------------------------ the strategy's coverage
COVERED = {
    "paper robot": lambda s: s.robot.urdf == "",
    "square 3-joint arm": lambda s: len(s.robot.arm) == 3,
    "TIAGo position": lambda s: s.robot.urdf == "tiago" and s.task.output == "position",
    "TIAGo pose": lambda s: s.task.output == "pose",
    "no disturbance": lambda s: type(s.disturbance).__name__ == "NoDisturbance",
    "vibratory": lambda s: isinstance(s.disturbance, Vibratory),
    "rectangular impacts": lambda s: isinstance(s.disturbance, Impact) and s.disturbance.shape == "rectangle",
    "half-sine impacts": lambda s: isinstance(s.disturbance, Impact) and s.disturbance.shape == "half_sine",
    "combined": lambda s: isinstance(s.disturbance, Combined),
    "circle": lambda s: isinstance(s.reference, Circle),
    "figure eight": lambda s: isinstance(s.reference, FigureEight),
    "line": lambda s: isinstance(s.reference, StraightLine),
    "arm circle in xy": lambda s: isinstance(s.arm_reference, ArmCircle) and s.arm_reference.plane == "xy",
    "arm circle in xz": lambda s: isinstance(s.arm_reference, ArmCircle) and s.arm_reference.plane == "xz",
    "arm circle in yz": lambda s: isinstance(s.arm_reference, ArmCircle) and s.arm_reference.plane == "yz",
    "observer off": lambda s: s.observer.form == "off",
    "momentum of order 2": lambda s: s.observer.form == "momentum" and s.observer.order == 2,
    "literal of order 2": lambda s: s.observer.form == "literal" and s.observer.order == 2,
    "noisy sensors": lambda s: (
        s.sensors.enabled and np.any(s.sensors.position_noise) and np.any(s.sensors.velocity_noise)
    ),
    "external pose with a delay": lambda s: s.sensors.enabled and s.sensors.pose == "external" and s.sensors.delay,
    "odometry with filtered rates": lambda s: (
        s.sensors.enabled and s.sensors.pose == "odometry" and s.sensors.velocity_cutoff > 0
    ),
    "lag and limits": lambda s: s.actuators.lag > 0 and s.actuators.limits != "none",
    "viscous and Coulomb friction": lambda s: np.any(s.friction.viscous) and np.any(s.friction.coulomb),
    "dt_plant = dt_control / 4": lambda s: round(s.timing.dt_control / s.timing.dt_plant) == 4,
    "dt_plant = dt_control / 3": lambda s: round(s.timing.dt_control / s.timing.dt_plant) == 3,
    "damping switched on at every sample": lambda s: s.redundancy.singular_condition < 5,
}


def test_the_strategy_draws_valid_short_quantization_free_scenarios_with_every_feature(spatial_arm_file):
    """Every draw is a valid scenario (scenario_from_table validates it),
    short and free of quantization, and every feature of COVERED is drawn
    (generated only: nothing runs here)."""
    seen = set()

    @settings(
        max_examples=300,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(scenario_tables(str(spatial_arm_file)))
    def check(table):
        scenario = scenario_from_table(table)
        assert scenario.timing.duration < 0.5
        assert not scenario.sensors.enabled or not np.any(scenario.sensors.per_joint(scenario.k)["counts"])
        seen.update(feature for feature, holds in COVERED.items() if holds(scenario))

    check()
    assert set(COVERED) - seen == set()
