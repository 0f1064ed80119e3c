"""The MuJoCo plant (mobman_pin.mujoco.plant, mobman_pin.mujoco.model)
against the package's rolling-constraint plant: the model equals
Pinocchio's (mass, centre of mass, arm mass matrix), one open-loop torque
profile gives the same trajectories within the bounds derived in
docs/design.md ("The MuJoCo plant"), a slipping robot is seen to slip, and
bad input gets one clear error.

Without mujoco these tests skip, unless MOBMAN_PIN_REQUIRE_MUJOCO=1, when
they fail (the CI installs the test extra, which brings mujoco)."""

import importlib
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from twins import needs_mujoco

import mobman_pin as mp
from mobman_pin.common.locations import paper_robot_urdf
from mobman_pin.exceptions import ConfigurationError, MobmanError, ParameterError, SimulationError, URDFError
from mobman_pin.mujoco import model as mujoco_model
from mobman_pin.sim.friction import Friction
from mobman_pin.sim.plant import simulate

try:
    import mujoco
except ImportError:
    mujoco = None

ROOT = Path(__file__).resolve().parents[1]


def plant(robot, **options):
    from mobman_pin.mujoco.plant import MujocoPlant

    options.setdefault("friction", 1.0)
    return MujocoPlant(robot, **options)


def placed(p, q):
    """MuJoCo's data at the package's q: B level at its rest height, no settling."""
    d = p.data
    mujoco.mj_resetData(p.model, d)
    x, y, phi = p.robot.base_pose(q)
    d.qpos[0:7] = x, y, mujoco_model.rest_height(p.layout), math.cos(phi / 2), 0, 0, math.sin(phi / 2)
    d.qpos[p.joint_qpos_indices] = p.pinocchio_joint_positions(q)
    mujoco.mj_forward(p.model, d)
    return d


# ------------------------------------------------------------ (i) the model
@needs_mujoco
@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_mass_centre_of_mass_and_mass_matrix_are_pinocchios(which, request):
    robot = request.getfixturevalue(which)
    p = plant(robot)
    rng = np.random.default_rng(3)
    total = sum(inertia.mass for inertia in robot.model.inertias)
    assert p.total_mass() == pytest.approx(total, rel=1e-12)
    for _ in range(3):
        q = robot.configuration(*rng.uniform(-2, 2, 3), rng.uniform(-1.5, 1.5, robot.k))
        d = placed(p, q)
        com = pin.centerOfMass(robot.model, robot.data, q)
        np.testing.assert_allclose(d.subtree_com[p.base_body], com, atol=1e-12)
        full = np.zeros((p.model.nv, p.model.nv))
        mujoco.mj_fullM(p.model, d, full)
        M = pin.crba(robot.model, robot.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        arm_pin, arm_mj = robot.eta_velocity_indices[2:], p.qvel_indices[2:]
        np.testing.assert_allclose(full[np.ix_(arm_mj, arm_mj)], M[np.ix_(arm_pin, arm_pin)], atol=1e-12)
        # the whole planar block (base x, y, yaw and every joint) too, at a heading of 0
    q = robot.configuration(0.0, 0.0, 0.0, rng.uniform(-1.5, 1.5, robot.k))
    d = placed(p, q)
    mujoco.mj_fullM(p.model, d, full)
    M = pin.crba(robot.model, robot.data, q)
    M = np.triu(M) + np.triu(M, 1).T
    mj = [0, 1, 5, *p.joint_qvel_indices]
    pn = [0, 1, 2, *(robot.model.joints[robot.model.getJointId(n)].idx_v for n in p.layout.joints)]
    np.testing.assert_allclose(full[np.ix_(mj, mj)], M[np.ix_(pn, pn)], atol=1e-12)


@needs_mujoco
def test_tiago_rests_on_its_own_four_casters(tiago):
    p = plant(tiago)
    assert sorted(c.link for c in p.layout.casters) == sorted(
        f"caster_{end}_{side}_2_link" for end in ("front", "back") for side in ("right", "left")
    )
    q0 = tiago.configuration(0, 0, 0, np.zeros(tiago.k))
    p.reset(q0, np.zeros(tiago.k))
    # released, the arm would fall and unload the ground: hold it with gravity's torques on the
    # settled base (MuJoCo's own at rest: the base pitches by a mrad on its sprung casters)
    gravity = p.data.qfrc_bias[p.qvel_indices].copy()
    for _ in range(20):
        p.step(gravity, 1e-3)
    forces = p.contact_forces()
    assert sum(forces.values()) == pytest.approx(p.total_mass() * 9.81, rel=1e-3)
    assert all(f > 0 for f in forces.values())
    # the suspension's last rocking after the 0.3 s settle (some 0.05 mrad at 2 Hz) turns the wheels
    assert np.abs(p.eta()).max() < 2e-2


def test_the_platform_roll_and_pitch_inertias_leave_pinocchios_dynamics_unchanged(tmp_path, robot):
    """ixx = iyy from the box (triangle inequality with the paper's izz) and
    the massless casters: the reduced dynamics are bit for bit those of the
    URDF without them (izz only enters the planar model)."""
    text = paper_robot_urdf().read_text()
    match = re.search(r'<link name="base_link">.*?<inertia ixx="([^"]+)".*?iyy="([^"]+)".*?izz="([^"]+)"', text, re.S)
    ixx, iyy, izz = (float(v) for v in match.groups())
    mass, (length, width, height) = 17.25, (0.46, 0.28, 0.10)
    assert izz == 3e-5  # the paper's
    assert ixx == iyy == pytest.approx(mass * (length**2 + width**2 + 2 * height**2) / 24, rel=1e-12)
    box_ixx, box_iyy = mass * (width**2 + height**2) / 12, mass * (length**2 + height**2) / 12
    assert ixx + iyy == pytest.approx(box_ixx + box_iyy, rel=1e-12)
    assert ixx + izz >= iyy and iyy + izz >= ixx and ixx + iyy >= izz
    assert not box_ixx + izz >= box_iyy  # why the box's own pair cannot be used
    old = text.replace(f'ixx="{match.group(1)}"', 'ixx="3e-5"', 1).replace(f'iyy="{match.group(2)}"', 'iyy="3e-5"', 1)
    old = re.sub(r'\s*<joint name="(front|rear)_caster_joint".*?</link>', "", old, flags=re.S)
    assert "caster" not in old.split("-->", 1)[1]
    (tmp_path / "old.urdf").write_text(old)
    before = mp.MobileManipulator.from_urdf(tmp_path / "old.urdf")
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = robot.configuration(*rng.uniform(-3, 3, 3), rng.uniform(-3, 3, robot.k))
        eta, tau = rng.uniform(-2, 2, robot.k), rng.uniform(-5, 5, robot.k)
        assert np.array_equal(robot.state_derivative(q, eta, tau), before.state_derivative(q, eta, tau))


# ---------------------------------------------------- contacts and motors
@needs_mujoco
def test_contact_parameters_are_the_documented_ones(robot):
    p = plant(robot, friction=0.7)
    m = p.model
    assert m.opt.timestep == mujoco_model.TIMESTEP
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.impratio == mujoco_model.IMPRATIO
    assert m.opt.noslip_iterations == mujoco_model.NOSLIP_ITERATIONS
    for contact in (*p.layout.wheels, *p.layout.casters):
        g = p.contact_geom_ids[contact.name]
        np.testing.assert_array_equal(m.geom_solref[g], mujoco_model.CONTACT_SOLREF)
        np.testing.assert_array_equal(m.geom_solimp[g], mujoco_model.CONTACT_SOLIMP)
        assert m.geom_priority[g] > m.geom_priority[p.ground_geom]
        if contact.kind == "wheel":
            assert (m.geom_type[g], m.geom_condim[g], m.geom_friction[g][0]) == (
                mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                3,
                0.7,
            )
        else:
            assert (m.geom_condim[g], m.geom_friction[g][0]) == (1, 0.0)
    assert [c.link for c in p.layout.casters] == ["front_caster", "rear_caster"]
    cylinder = plant(robot, wheel_shape="cylinder")
    assert (
        cylinder.model.geom_type[cylinder.contact_geom_ids[cylinder.layout.wheels[0].name]]
        == mujoco.mjtGeom.mjGEOM_CYLINDER
    )


@needs_mujoco
def test_reset_settles_on_the_ground_and_reads_back_the_state(robot):
    p = plant(robot)
    q0 = robot.configuration(1.0, -2.0, 0.7, [0.3, -0.2, -0.785, 0.785])
    eta0 = np.array([2.0, 1.0, 0.3, -0.2])
    p.reset(q0, eta0)
    np.testing.assert_allclose(p.q(), q0, atol=1e-12)
    np.testing.assert_array_equal(p.eta(), eta0)
    np.testing.assert_allclose(p.base_twist(), robot.S[0:3] @ eta0, atol=1e-12)
    np.testing.assert_allclose(p.wheel_slip(), 0.0, atol=1e-4)  # rolling, but for the compressed radius
    z, roll, pitch = p.base_pose()[2:5]
    assert -1e-4 < z < 0 and abs(roll) < 1e-3 and abs(pitch) < 1e-3
    forces = p.contact_forces()
    assert sum(forces.values()) == pytest.approx(p.total_mass() * 9.81, rel=1e-3)
    assert forces["rear_caster_collision_0"] == 0.0  # the tip-over stop is clear of the ground
    # the front caster carries what statics gives a tripod (centre of mass ahead of the axle)
    x_com = placed(p, q0).subtree_com[p.base_body]
    p.reset(q0, np.zeros(robot.k))
    forward = np.array([math.cos(0.7), math.sin(0.7)])
    caster_x = 0.25
    share = ((x_com[:2] - q0[:2]) @ forward) / caster_x
    assert p.contact_forces()["front_caster_collision_0"] / (p.total_mass() * 9.81) == pytest.approx(share, rel=0.02)


@needs_mujoco
def test_motors_clamp_at_the_urdf_effort_limits_and_disturbances_are_added(robot):
    p = plant(robot)
    efforts = [robot.model.effortLimit[i] for i in robot.eta_velocity_indices]
    np.testing.assert_array_equal(p.layout.effort_limits, efforts)
    np.testing.assert_array_equal(p.model.actuator_ctrlrange[p.actuator_ids, 1], efforts)
    q0, rest = robot.configuration(0, 0, 0, [0, 0, -0.785, 0.785]), np.zeros(robot.k)
    p.reset(q0, rest)
    p.step([100.0, -100.0, 0.0, 5.0], 1e-3)
    np.testing.assert_array_equal(p.applied_torque(), [12.0, -12.0, 0.0, 5.0])
    free = plant(robot, effort_limits=False)
    free.reset(q0, rest)
    free.step([100.0, 0.0, 0.0, 0.0], 1e-3)
    assert free.applied_torque()[0] == 100.0
    # a disturbance is a generalized force on the same joints: tau + d, never clamped
    a, b = plant(robot, effort_limits=False), plant(robot, effort_limits=False)
    for one in (a, b):
        one.reset(q0, rest)
    a.step([1.0, 0.5, 0.2, 0.1], 2e-3)
    b.step([0.0, 0.0, 0.0, 0.0], 2e-3, disturbance=[1.0, 0.5, 0.2, 0.1])
    np.testing.assert_allclose(a.data.qpos, b.data.qpos, atol=1e-15)


@needs_mujoco
def test_the_friction_record_maps_onto_joint_damping_and_frictionloss(robot):
    record = Friction(viscous=(0.1, 0.2, 0.3, 0.4), coulomb=(0.5, 0.6, 0.7, 0.8))
    p = plant(robot, joint_friction=record)
    np.testing.assert_array_equal(p.model.dof_damping[p.qvel_indices], record.viscous)
    np.testing.assert_array_equal(p.model.dof_frictionloss[p.qvel_indices], record.coulomb)


# ------------------------------------------ (ii) against the package's plant
#: The open-loop test (docs/design.md, "The MuJoCo plant"): T, the torque
#: profile's amplitudes [N m], viscous joint friction on both plants.
DURATION = 5.0
VISCOUS = (0.05, 0.05, 0.2, 0.2)  # N m s/rad: wheels, arm
#: Stated bounds: wheel slip velocity [m/s] (either component) and the
#: platform's tilt [rad] with mu = 1 and the package's stiff contact.
SLIP_BOUND = 5e-4
TILT_BOUND = 2e-4


def profile(t):
    """The open-loop torque profile [N m]: forward and back with some turning, the arm swinging."""
    w = 2 * np.pi * t
    common = 0.5 * np.sin(0.4 * w)
    return np.array(
        [common + 0.15 * np.sin(1.1 * w), common - 0.15 * np.sin(0.7 * w), 0.3 * np.sin(w), 0.15 * np.cos(1.5 * w)]
    )


def open_loop(p, q0, dt=1e-3):
    """The MuJoCo run: q, slip (N, 2, 2) and tilt (N,) at every sample."""
    p.reset(q0, np.zeros(p.robot.k))
    qs, slips, tilts = [p.q()], [p.wheel_slip()], [0.0]
    for i in range(int(round(DURATION / dt))):
        p.step(profile(i * dt), dt)
        qs.append(p.q())
        slips.append(p.wheel_slip())
        tilts.append(float(np.hypot(*p.base_pose()[3:5])))
    return np.array(qs), np.array(slips), np.array(tilts)


@needs_mujoco
def test_one_torque_profile_gives_the_same_trajectories_on_both_plants(robot):
    q0 = robot.configuration(0.0, 0.0, 0.3, [0.0, 0.0, -0.785, 0.785])
    reference = simulate(
        robot, q0, np.zeros(robot.k), DURATION, lambda t, q, eta: profile(t), friction=Friction(viscous=VISCOUS)
    )
    qs, slips, tilts = open_loop(plant(robot, friction=1.0, joint_friction=Friction(viscous=VISCOUS)), q0)
    assert len(qs) == len(reference.q)
    assert np.abs(slips).max() < SLIP_BOUND  # longitudinal and lateral, both wheels
    assert tilts.max() < TILT_BOUND
    # the bounds of docs/design.md: heading from the wheels' slip, position from
    # slip and heading, the arm from heading and the gravity torque of the tilt
    b = robot.wheels.half_track
    heading_bound = SLIP_BOUND * DURATION / b
    travel = np.sum(np.linalg.norm(np.diff(reference.q[:, :2], axis=0), axis=1))
    position_bound = SLIP_BOUND * DURATION + travel * heading_bound
    arm_mass = sum(robot.model.inertias[robot.model.getJointId(n)].mass for n in robot.arm_joints)
    reach = 0.508  # m: the arm's centre of mass from joint 1, stretched ((l1/2 + l1 + l2/2) / 2)
    arm_bound = heading_bound + arm_mass * 9.81 * reach * TILT_BOUND * DURATION / VISCOUS[2]
    pose_mj = np.array([robot.base_pose(q) for q in qs])
    pose_pin = np.array([robot.base_pose(q) for q in reference.q])
    position = np.linalg.norm(pose_mj[:, :2] - pose_pin[:, :2], axis=1).max()
    heading = np.abs(np.angle(np.exp(1j * (pose_mj[:, 2] - pose_pin[:, 2])))).max()
    arm = max(
        np.abs(robot.joint_positions(a)[2:] - robot.joint_positions(c)[2:]).max() for a, c in zip(qs, reference.q)
    )
    assert travel > 0.5 and heading > 0 and position > 0  # the robot went somewhere, and the plants differ
    assert position < position_bound
    assert heading < heading_bound
    assert arm < arm_bound


@needs_mujoco
def test_at_low_friction_the_wheels_are_seen_to_slip(robot):
    """The negative control: mu = 0.05 gives each wheel some mu N = 1-3 N of
    traction, at most 0.15 N m at the ground; 0.5 and 0.3 N m demand more and
    spin the wheels, which roll at mu = 1."""
    slips = {}
    for mu in (0.05, 1.0):
        p = plant(robot, friction=mu)
        p.reset(robot.configuration(0, 0, 0, [0, 0, -0.785, 0.785]), np.zeros(robot.k))
        for _ in range(50):
            p.step([0.5, 0.3, 0.0, 0.0], 1e-3)
        slips[mu] = p.wheel_slip()
    assert np.abs(slips[0.05][:, 0]).min() > 100 * SLIP_BOUND  # both wheels spin: metres per second
    assert np.abs(slips[1.0]).max() < SLIP_BOUND


# ---------------------------------------------------------------- bad input
@needs_mujoco
@pytest.mark.parametrize("friction", [-0.1, float("nan"), float("inf"), "high", None])
def test_a_bad_ground_friction_is_one_clear_error(robot, friction):
    with pytest.raises(ParameterError, match=r"^friction = .*: (must be|expected)") as error:
        plant(robot, friction=friction)
    assert "\n" not in str(error.value)


@needs_mujoco
def test_bad_steps_are_refused(robot):
    p = plant(robot)
    p.reset(robot.configuration(0, 0, 0, np.zeros(robot.k)), np.zeros(robot.k))
    with pytest.raises(ParameterError, match="dt = 0.0007: must be a whole number of MuJoCo time steps of 0.0005 s"):
        p.step(np.zeros(robot.k), 7e-4)
    with pytest.raises(ConfigurationError, match="tau must have 4 entries"):
        p.step(np.zeros(3), 1e-3)
    with pytest.raises(ParameterError, match="wheel_shape"):
        plant(robot, wheel_shape="torus")


@needs_mujoco
def test_a_blow_up_is_a_simulation_error(robot):
    p = plant(robot, effort_limits=False)
    p.reset(robot.configuration(0, 0, 0, np.zeros(robot.k)), np.zeros(robot.k))
    with pytest.raises(SimulationError, match="the MuJoCo plant diverged at t = "):
        p.step([0.0, 0.0, 0.0, 1e300], 1e-3)  # MuJoCo would zero it
    p.reset(robot.configuration(0, 0, 0, np.zeros(robot.k)), np.zeros(robot.k))
    with pytest.raises(SimulationError, match="the MuJoCo plant diverged at t = "):
        p.step(np.zeros(robot.k), 1e-3, disturbance=[0.0, 0.0, 0.0, 1e12])


@needs_mujoco
def test_wheels_without_collision_geometry_and_a_robot_without_casters_are_refused(tmp_path):
    text = paper_robot_urdf().read_text()
    bare = re.sub(r'(<link name="right_wheel">.*?)<collision>.*?</collision>', r"\1", text, count=1, flags=re.S)
    (tmp_path / "bare.urdf").write_text(bare)
    robot = mp.MobileManipulator.from_urdf(tmp_path / "bare.urdf")  # the radius comes from the visual
    with pytest.raises(URDFError, match="wheel link 'right_wheel' has no collision cylinder"):
        plant(robot)
    uncastered = re.sub(r'\s*<joint name="(front|rear)_caster_joint".*?</link>', "", text, flags=re.S)
    (tmp_path / "uncastered.urdf").write_text(uncastered)
    with pytest.raises(URDFError, match="no caster"):
        plant(mp.MobileManipulator.from_urdf(tmp_path / "uncastered.urdf"))


def test_without_mujoco_the_error_names_the_extra(robot, monkeypatch):
    from mobman_pin.mujoco import plant as mujoco_plant

    real = importlib.import_module

    def missing(name, *args):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", missing)
    with pytest.raises(MobmanError, match=r"pip install 'mobman_pin\[mujoco\]'"):
        mujoco_plant.MujocoPlant(robot, friction=1.0)


def test_the_package_imports_without_mujoco():
    code = "import sys; sys.modules['mujoco'] = None; import mobman_pin, mobman_pin.mujoco.plant; print('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "ok", done.stderr


# ------------------------------------------------------------- hardening
@needs_mujoco
@pytest.mark.parametrize("timestep", [1e-8, 1e-12, 0.99 * mujoco_model.MIN_TIMESTEP])
def test_a_time_step_below_the_floor_is_refused_before_anything_is_built(robot, timestep):
    """1e-8 s made the reset settle take 3e7 MuJoCo steps in one call, 1e-12 s
    more steps than MuJoCo counts (a TypeError)."""
    from mobman_pin.scenario.records import PlantSettings

    with pytest.raises(ParameterError, match=r"^timestep = .*: must be at least 1e-05 s"):
        plant(robot, timestep=timestep)
    with pytest.raises(ParameterError, match=r"^plant\.timestep = .*: must be at least 1e-05 s"):
        PlantSettings(kind="mujoco", timestep=timestep)
    assert PlantSettings(kind="mujoco", timestep=mujoco_model.MIN_TIMESTEP).timestep == mujoco_model.MIN_TIMESTEP


@needs_mujoco
@pytest.mark.parametrize("mu", [1e308, 10.5, 1e100])
def test_a_ground_friction_beyond_the_bound_is_refused(robot, mu):
    """1e100 and beyond overflow MuJoCo's friction constraints while the
    contacts settle (MuJoCo resets the state, the contact forces are NaN)."""
    from mobman_pin.scenario.records import PlantSettings

    with pytest.raises(ParameterError, match=r"^friction = .*: must be at most 10"):
        plant(robot, friction=mu)
    with pytest.raises(ParameterError, match=r"^plant\.ground_friction = .*: must be at most 10"):
        PlantSettings(kind="mujoco", ground_friction=mu)


@needs_mujoco
def test_the_largest_ground_friction_settles_and_rolls(robot):
    p = plant(robot, friction=mujoco_model.MAX_GROUND_FRICTION)
    q0 = robot.configuration(0.0, 0.0, 0.0, [0.0, 0.0, -math.pi / 4, math.pi / 4])
    p.reset(q0, np.zeros(robot.k))
    for _ in range(100):
        p.step(np.array([0.5, 0.5, 0.0, 0.0]), 1e-3)
    p.refresh()
    forces = np.array(list(p.contact_forces().values()))
    assert np.all(np.isfinite(forces)) and forces.sum() > 100.0 and p.warnings() == []
    assert np.max(np.abs(p.wheel_slip())) < 1e-3 and p.q()[0] > 1e-3


@needs_mujoco
def test_the_settle_answers_sigint(robot):
    """At the finest time step the settle is 30 000 MuJoCo steps: a SIGINT
    50 ms in stops it between chunks, long before it ends (it was one
    MuJoCo call, which finished the whole settle first)."""
    import signal
    import threading

    from mobman_pin.mujoco.plant import SETTLE_TIME

    p = plant(robot, timestep=mujoco_model.MIN_TIMESTEP)
    q0 = robot.configuration(0.0, 0.0, 0.0, [0.0, 0.0, -math.pi / 4, math.pi / 4])
    timer = threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            p.reset(q0, np.zeros(robot.k))
            time.sleep(10)  # an interrupt that came after the settle lands here
    finally:
        timer.cancel()
    assert p.data.time < 0.5 * SETTLE_TIME, p.data.time


def test_an_interrupted_import_of_mujoco_is_an_interrupt_not_a_missing_mujoco(tmp_path):
    """A SIGINT while an extension module initialises reaches the importer
    as ImportError("initialization failed") caused by the KeyboardInterrupt
    (pybind11's module init); that is an interrupt, only a plain ImportError
    means mujoco is missing."""
    fake = tmp_path / "mujoco"
    fake.mkdir()
    (fake / "__init__.py").write_text('raise ImportError("initialization failed") from KeyboardInterrupt()\n')
    code = (
        "from mobman_pin.mujoco.plant import import_mujoco\n"
        "try:\n    import_mujoco()\n"
        "except KeyboardInterrupt:\n    print('interrupt')\n"
        "except Exception as exc:\n    print(type(exc).__name__, exc)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert done.stdout.strip() == "interrupt", (done.stdout, done.stderr)
    (fake / "__init__.py").write_text('raise ImportError("No module named mujoco._structs")\n')
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert done.stdout.startswith("MobmanError") and "mobman_pin[mujoco]" in done.stdout, done.stdout


@needs_mujoco
def test_mujoco_warnings_are_captured_not_written_to_the_working_folder(robot, tmp_path, monkeypatch):
    """A command MuJoCo refuses (beyond its 1e10) is a SimulationError; its
    warning is the plant's (warnings()), and no MUJOCO_LOG.TXT appears."""
    monkeypatch.chdir(tmp_path)
    p = plant(robot, effort_limits=False)
    q0 = robot.configuration(0.0, 0.0, 0.0, [0.0, 0.0, -math.pi / 4, math.pi / 4])
    p.reset(q0, np.zeros(robot.k))
    with pytest.raises(SimulationError, match="diverged"):
        p.step(np.array([1e20, 0.0, 0.0, 0.0]), 1e-3)
    lines = p.warnings()
    assert lines[0].startswith("mjWARN_BADCTRL: ") and any("CTRL" in line for line in lines[1:]), lines
    assert list(tmp_path.iterdir()) == []
    assert mujoco.get_mju_user_warning() is None  # the handler was the plant's for its calls only
    p.reset(q0, np.zeros(robot.k))
    assert p.warnings() == []


@needs_mujoco
def test_a_plant_in_use_by_one_thread_refuses_another(robot):
    import threading

    p = plant(robot)
    q0 = robot.configuration(0.0, 0.0, 0.0, [0.0, 0.0, -math.pi / 4, math.pi / 4])
    p.reset(q0, np.zeros(robot.k))
    inside, release = threading.Event(), threading.Event()

    def hold():
        with p.session():
            inside.set()
            release.wait(30)

    other = threading.Thread(target=hold)
    other.start()
    try:
        assert inside.wait(30)
        for call in (lambda: p.step(np.zeros(robot.k), 1e-3), p.refresh, lambda: p.reset(q0, np.zeros(robot.k))):
            with pytest.raises(ConfigurationError, match="in use by another thread"):
                call()
    finally:
        release.set()
        other.join()
    p.step(np.zeros(robot.k), 1e-3)  # free again
    with p.session():
        p.step(np.zeros(robot.k), 1e-3)  # the session's own thread steps it


@needs_mujoco
def test_wheel_slip_is_the_rim_points_velocity_from_mj_object_velocity(robot):
    """The slip reading against MuJoCo's own velocity of each wheel body
    (mj_objectVelocity at the body's origin, in the world) carried to the
    rim point below the wheel's centre, found from the wheel geom's own
    frame (its centre and its axle, the geom's z axis): both components,
    on a robot driving and turning with a tilted, swinging arm."""
    p = plant(robot)
    q0 = robot.configuration(0.3, -0.2, 0.4, [0.0, 0.0, -math.pi / 4, math.pi / 4])
    p.reset(q0, np.array([4.0, 2.0, 0.5, -0.3]))
    m, d = p.model, p.data
    for i in range(300):
        p.step(np.array([0.8 * math.sin(0.02 * i), 0.5, 1.0, -0.5]), 1e-3)
    p.refresh()
    yaw = p.base_pose()[5]
    directions = np.array([[math.cos(yaw), math.sin(yaw), 0.0], [-math.sin(yaw), math.cos(yaw), 0.0]])
    expected = np.empty((2, 2))
    for i, wheel in enumerate(p.layout.wheels):
        geom = p.contact_geom_ids[wheel.name]
        body = int(m.geom_bodyid[geom])
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
        centre, axle = d.geom_xpos[geom], d.geom_xmat[geom].reshape(3, 3)[:, 2]
        down = np.array([0.0, 0.0, -1.0])
        radial = down - (down @ axle) * axle
        point = centre + wheel.radius * radial / np.linalg.norm(radial)
        expected[i] = directions @ (velocity[3:] + np.cross(velocity[:3], point - d.xpos[body]))
    slip = p.wheel_slip()
    assert np.max(np.abs(slip - expected)) < 1e-12, slip - expected
    assert np.max(np.abs(expected)) > 1e-5  # the wheels did slip a little: the comparison is not of zeros


@needs_mujoco
def test_contact_normals_are_mj_contact_force_summed_per_geom(robot):
    """The contact readings (efc_force read directly) against MuJoCo's
    mj_contactForce of every contact, summed per geom, on a robot driving
    with its arm swinging: equal to the bit."""
    p = plant(robot)
    q0 = robot.configuration(0.0, 0.0, 0.2, [0.0, 0.0, -math.pi / 4, math.pi / 4])
    p.reset(q0, np.array([3.0, 3.5, 0.5, -0.3]))
    m, d = p.model, p.data
    force = np.zeros(6)
    for i in range(200):
        p.step(np.array([0.5, 0.4, 2.0 * math.sin(0.05 * i), -0.5]), 1e-3)
        p.refresh()
        expected = dict.fromkeys(p.contact_geom_ids, 0.0)
        names = {g: name for name, g in p.contact_geom_ids.items()}
        for c in range(d.ncon):
            geoms = d.contact[c].geom
            geom = int(geoms[1] if geoms[0] == p.ground_geom else geoms[0])
            mujoco.mj_contactForce(m, d, c, force)
            expected[names[geom]] += float(force[0])
        assert p.contact_forces() == expected
    assert sum(expected.values()) > 100.0
