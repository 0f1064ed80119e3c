"""TIAGo on MuJoCo (docs/design.md, "TIAGo on MuJoCo"): its four casters on
springs, so the wheels carry the load a suspension gives them; a short
closed-loop run of ``tiago_circle`` on MuJoCo beside the rolling plant's;
the rolling plant's TIAGo results as the README states them.

Without mujoco the tests that step it skip, unless MOBMAN_PIN_REQUIRE_MUJOCO=1."""

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from twins import needs_mujoco

from mobman_pin.model import contacts
from mobman_pin.mujoco import model as mujoco_model
from mobman_pin.results.metrics import tracking_metrics
from mobman_pin.scenario import experiment
from mobman_pin.scenario.experiment import warm_start
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_values
from mobman_pin.studies.reproduce_mujoco import tiago_plant_table
from mobman_pin.studies.reproduce_runs import controller_variants

try:
    import mujoco
except ImportError:
    mujoco = None


ROOT = Path(__file__).resolve().parents[1]
_CACHE: dict = {}


def tiago_scenario():
    return load_scenario(shipped_scenario("tiago_circle"))


def warm(robot, controller):
    """tiago_circle's variant from the rolling plant's state at 10 s, and its theta*."""
    if controller not in _CACHE:
        scenario = tiago_scenario()
        _CACHE[controller] = warm_start(controller_variants(scenario)[controller], robot, scenario.timing.window_start)
    return _CACHE[controller]


def resting_loads(plant, robot, arm, hold=0.1):
    """Normal forces [N] by contact name after reset at the arm angles, the
    arm held for ``hold`` s by MuJoCo's own gravity torques (at rest,
    qfrc_bias is gravity on the settled, tilted base)."""
    q0 = robot.configuration(0.0, 0.0, 0.0, np.r_[0.0, 0.0, arm])
    plant.reset(q0, np.zeros(robot.k))
    for _ in range(int(round(hold / 1e-3))):
        plant.step(plant.data.qfrc_bias[plant.qvel_indices].copy(), 1e-3)
    plant.refresh()
    return plant.contact_forces(), q0


@needs_mujoco
def test_tiagos_sprung_casters_leave_the_wheels_the_load_statics_allows(tiago):
    """Six supports on rigid casters share TIAGo's weight (646 N) by the
    contacts' compliance: the wheels 18 %, the left one 12 N. On springs
    preloaded to CASTER_LOAD_SHARE (20 %) of the weight, the wheels carry
    the rest: at least 75 % with the arm at zero (measured 80 %). With the
    arm at the scenario's start the centre of mass is 6.2 cm ahead of the
    axle, the front casters must carry W x_com / x_front and the rear ones
    lift, so statics leaves the wheels at most 1 - x_com / x_front (60 %):
    they carry at least 45 % (measured 58 %), each wheel at least 50 N
    (mu N r = 4.9 N m of traction at mu = 1, beyond the scenario's 2 N m
    pulses)."""
    from mobman_pin.mujoco.plant import MujocoPlant

    plant = MujocoPlant(tiago, friction=1.0)
    sliders = [plant.model.joint(f"{c.name}{mujoco_model.SPRING_SUFFIX}") for c in plant.layout.casters]
    assert len(sliders) == 4 and all(j.type[0] == mujoco.mjtJoint.mjJNT_SLIDE for j in sliders)
    weight = plant.total_mass() * 9.81
    wheels = [c.name for c in plant.layout.wheels]
    front = [c.name for c in plant.layout.casters if "front" in c.name]
    x_front = float(plant.model.body(f"{front[0]}{mujoco_model.SPRING_SUFFIX}").pos[0])
    for arm, share in ((np.zeros(7), 0.75), (np.array(tiago_scenario().initial.arm), 0.45)):
        forces, q0 = resting_loads(plant, tiago, arm)
        assert sum(forces.values()) == pytest.approx(weight, rel=1e-3)
        carried = sum(forces[w] for w in wheels) / weight
        x_com = pin.centerOfMass(tiago.model, tiago.data, q0)[0]
        assert share <= carried <= 1.0 - x_com / x_front + 0.03
        assert min(forces[w] for w in wheels) > 50.0
        assert np.abs(plant.base_pose()[3:5]).max() < 0.02  # the springs hold the platform within 20 mrad


@needs_mujoco
def test_the_paper_robots_tripod_keeps_its_rigid_casters(robot):
    """Wheels and one front caster are statics' tripod: no springs there."""
    from mobman_pin.mujoco.plant import MujocoPlant

    plant = MujocoPlant(robot, friction=1.0)
    assert plant.model.nv == 6 + len(plant.layout.joints)
    assert contacts.sprung(robot, [0.0, 0.002]) is None
    assert contacts.sprung(robot, [0.0, 0.0]) is not None


@needs_mujoco
def test_a_short_tiago_run_on_mujoco_tracks_within_the_stated_bound_of_the_rolling_plants(tiago):
    """tiago_circle with PD-DOB, 1 s from the warm start, on both plants.
    The stated bound: MuJoCo's max |e| (x, y, z each) within 10 % plus
    0.5 mm of the rolling plant's. The loop is the same; MuJoCo's platform
    pitches by some 10 mrad on its springs, which puts gravity torques of the
    order m g reach theta on the arm that the controller's model lacks (the
    observer takes them up within its 10 ms), rolls on a compressed radius
    and slips below a mm/s. The arm, held by MuJoCo's equalities during the
    reset, is held by the controller's first torques: its angles stay within
    5 mrad of the rolling plant's over the first 50 ms."""
    scenario, theta_star = warm(tiago, "PD-DOB")
    results = {}
    for kind in ("pinocchio", "mujoco"):
        results[kind] = experiment.run(
            with_values(scenario, {"plant.kind": kind, "duration": 1.0}), tiago, theta_star=theta_star
        )
    errors = {kind: np.abs(r.ee_error).max(axis=0) for kind, r in results.items()}
    assert np.all(np.abs(errors["mujoco"] - errors["pinocchio"]) < 0.1 * errors["pinocchio"] + 5e-4)
    assert not np.array_equal(errors["mujoco"], errors["pinocchio"])
    first = results["pinocchio"].t <= 0.05
    arm = slice(tiago.model.nq - 7, tiago.model.nq)  # the arm's revolute joints are the last seven of q
    drift = np.abs(results["mujoco"].q[first, arm] - results["pinocchio"].q[first, arm]).max()
    assert drift < 5e-3
    assert results["mujoco"].contact_force[:, :2].min() > 20.0  # both wheels stay loaded


@needs_mujoco
def test_the_scenarios_own_start_is_beyond_traction_on_mujoco(tiago):
    """The scenario starts with the end effector 1.9 m off its reference:
    the first sample asks the wheels for hundreds of newton-metres against a
    few of traction, and the run on MuJoCo diverges within 50 ms (the table
    says so with its numbers)."""
    from mobman_pin.studies.reproduce_mujoco import tiago_measured

    scenario = with_values(controller_variants(tiago_scenario())["PD"], {"plant.kind": "mujoco", "duration": 0.05})
    out = tiago_measured(scenario, tiago, None, None, 0.0)
    assert out["ended"].startswith("diverged")
    assert min(abs(t) for t in out["first_wheel_torque_Nm"]) > 10 * max(out["traction_Nm"])
    row = {"start": "scenario start", "controller": "PD", "window_start_s": 0.0, "mujoco": out}
    row["pinocchio"] = {**out, "ended": "completed", "platform_m": [0.0, 0.0], "ee_m": [0.0, 0.0, 0.0]}
    table = "\n".join(tiago_plant_table([row]))
    assert "diverged at t =" in table and "their traction mu N r" in table


def test_warm_start_continues_the_arm_circle(tiago):
    """The warm start shifts the end effector's circle by its own rate: its
    first desired end effector is the original run's at t0 (here 2 s)."""
    variant = controller_variants(tiago_scenario())["PD"]
    original = experiment.run(with_values(variant, {"duration": 2.0, "record_every": 1}), tiago)
    shifted, theta_star = warm_start(variant, tiago, 2.0)
    first = experiment.run(with_values(shifted, {"duration": 0.01}), tiago, theta_star=theta_star)
    np.testing.assert_allclose(first.ee_des[0], original.ee_des[-1], atol=1e-9)
    assert np.linalg.norm(first.ee_error[0]) < 0.2  # the run goes on from where it was (1.9 m off at t = 0)


def test_the_rolling_plants_tiago_results_are_the_committed_ones():
    """tiago_circle on the rolling plant gives the committed reproduction's
    table (docs/reproduction/results.md, which the README includes) to the
    digit: the MuJoCo model's casters and springs never touch it."""
    text = (ROOT / "docs" / "reproduction" / "results.md").read_text()
    text = text[text.index("TIAGo (") :]
    expected = {}
    for controller in ("PD", "PD-DOB"):
        line = re.search(rf"^\| {controller} \|" + r" ([0-9.]+) \|" * 6, text, re.M)
        assert line is not None
        expected[controller] = [float(v) for v in line.groups()]
    scenario = tiago_scenario()
    for controller, variant in controller_variants(scenario).items():
        result = experiment.run(variant, None)
        m = tracking_metrics(result, scenario.timing.window_start)
        values = (m.max_abs_ex, m.max_abs_ey, m.max_abs_ez, m.rms_ex, m.rms_ey, m.rms_ez)
        measured = [round(1e3 * v, 3) for v in values]
        assert measured == expected[controller]
