"""The ground forces of the rolling model (mobman_pin.model.supports), each
checked against a reference built another way: the ground's wrench against
a free-flyer model of the same URDF and the centroidal momentum's rate, the
constraint forces against Pinocchio's KKT multipliers and the wheel's own
torque balance, the loads at rest against hand statics of the tripod and
against MuJoCo's contacts, the load transfer of a forward acceleration
against m a h / L, and the paper's first sample for its traction.

The MuJoCo checks skip without mujoco, unless MOBMAN_PIN_REQUIRE_MUJOCO=1."""

import numpy as np
import pinocchio as pin
import pytest
from twins import needs_mujoco

import mobman_pin as mp
from mobman_pin.common.locations import paper_robot_urdf
from mobman_pin.exceptions import ConfigurationError, ParameterError
from mobman_pin.model import contacts
from mobman_pin.model import supports as support_loads
from mobman_pin.model.robot import ROOT_JOINT
from mobman_pin.model.supports import rolling_support_forces, support_forces, support_layout
from mobman_pin.mujoco import model as mujoco_model
from mobman_pin.scenario import experiment
from mobman_pin.scenario.files import load_scenario, shipped_scenario

try:
    import mujoco
except ImportError:
    mujoco = None

G = 9.81


def random_sample(robot, rng, speed=1.0, acceleration=3.0):
    """A random (q, eta, etadot): heading and joints anywhere, rates and accelerations of the given scales."""
    q = robot.configuration(*rng.uniform([-3, -3, -np.pi], [3, 3, np.pi]), rng.uniform(-np.pi, np.pi, robot.k))
    return q, speed * rng.standard_normal(robot.k), acceleration * rng.standard_normal(robot.k)


def free_flyer_twin(robot):
    """The robot's URDF on a free-flyer root, the same joints locked at the same (neutral) positions."""
    full = pin.buildModelFromXML(robot.source.text, pin.JointModelFreeFlyer())
    locked = [full.getJointId(name) for name in robot.locked_joints]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    assert list(model.names[2:]) == list(robot.model.names[2:])
    return model


def lift(q, v):
    """A planar (q, v) as the free flyer's: B level on the ground, its yaw about z."""
    phi = np.arctan2(q[3], q[2])
    q_ff = np.r_[q[0], q[1], 0.0, 0.0, 0.0, np.sin(phi / 2), np.cos(phi / 2), q[4:]]
    return q_ff, np.r_[v[0], v[1], 0.0, 0.0, 0.0, v[2], v[3:]]


def yaw_rotation(q):
    c, s = q[2], q[3]
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# ------------------------------------------------------------ the ground's wrench
@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_the_root_joints_spatial_force_is_the_free_flyers_wrench_and_the_momentums_rate(which, request):
    """data.f[root] after RNEA on the planar model holds all six components
    of the ground's wrench: the free flyer's six root torques at the same
    motion (its S is the identity), and the rate of the centroidal momentum
    less gravity moved to the ground point O; the planar joint's own
    generalized force is only its (f_x, f_y, n_z)."""
    robot = request.getfixturevalue(which)
    model = robot.model
    twin = free_flyer_twin(robot)
    rng = np.random.default_rng(11)
    mass = pin.computeTotalMass(model)
    for _ in range(4):
        q, eta, etadot = random_sample(robot, rng)
        v, a = robot.S @ eta, robot.S @ etadot
        data = model.createData()
        generalized = pin.rnea(model, data, q, v, a)
        root = data.f[model.getJointId(ROOT_JOINT)]
        q_ff, v_ff = lift(q, v)
        _, a_ff = lift(q, a)
        free = pin.rnea(twin, twin.createData(), q_ff, v_ff, a_ff)
        np.testing.assert_allclose(root.vector, free[:6], atol=1e-9 * max(1.0, np.abs(free[:6]).max()))
        np.testing.assert_allclose(generalized[:3], root.vector[[0, 1, 5]], atol=1e-9)
        # the centroidal route: d/dt h_G - (m g, 0) at the centre of mass, world-aligned
        centroidal = model.createData()
        pin.computeCentroidalMomentumTimeVariation(model, centroidal, q, v, a)
        at_com = pin.Force(centroidal.dhg.vector - np.r_[mass * model.gravity.linear, 0.0, 0.0, 0.0])
        layout = support_layout(robot)
        ground = np.r_[q[0], q[1], layout.ground_height]
        expected = pin.SE3(np.eye(3), centroidal.com[0] - ground).act(at_com).vector
        out = support_forces(robot, q, eta, etadot)
        np.testing.assert_allclose(out.wrench, expected, atol=1e-9 * max(1.0, np.abs(expected).max()))
        rotation = yaw_rotation(q)
        np.testing.assert_allclose(out.wrench[:3], rotation @ out.wrench_base[:3], atol=1e-9)
        np.testing.assert_allclose(out.wrench[3:], rotation @ out.wrench_base[3:], atol=1e-9)


# ---------------------------------------------------------- constraint forces
@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_the_multipliers_are_pinocchios_kkt_multipliers(which, request):
    """Under random torques the rolling plant's KKT solve (state_derivative,
    data.lambda_c) and the module's lambda from the wrench agree; A^T lambda
    is what the joints' RNEA torques hold beyond the motors' (the sign: forces
    on the robot); the residual of the given torques is round-off."""
    robot = request.getfixturevalue(which)
    rng = np.random.default_rng(5)
    for _ in range(4):
        q, eta, _ = random_sample(robot, rng)
        tau = 5.0 * rng.standard_normal(robot.k)
        data = robot.create_data()
        etadot = robot.state_derivative(q, eta, tau, data)[robot.model.nv :]
        kkt = data.lambda_c.copy()
        out = support_forces(robot, q, eta, etadot, tau)
        np.testing.assert_allclose(out.multipliers, kkt, atol=1e-8 * max(1.0, np.abs(kkt).max()))
        generalized = pin.rnea(robot.model, robot.create_data(), q, robot.S @ eta, robot.S @ etadot)
        applied = np.zeros(robot.model.nv)
        applied[robot.eta_velocity_indices] = tau
        np.testing.assert_allclose(generalized - applied, robot.A.T @ kkt, atol=1e-8 * max(1.0, np.abs(kkt).max()))
        assert out.residual < 1e-8 * max(1.0, np.abs(tau).max())
        np.testing.assert_allclose(out.longitudinal, kkt[1:], rtol=1e-12, atol=1e-9)
        assert out.lateral.sum() == pytest.approx(kkt[0], rel=1e-12, abs=1e-9)
        # the split rule: in proportion to the wheels' loads (both loaded at these gentle samples)
        if np.all(out.wheel_normal > 0):
            np.testing.assert_allclose(out.lateral / kkt[0], out.wheel_normal / out.wheel_normal.sum(), rtol=1e-12)
        # the planar part of the wrench at B is A_B^T lambda: forces along x at each wheel, along y at the axle
        b = robot.wheels
        at_b = pin.SE3(np.eye(3), np.array([0.0, 0.0, -out.layout.ground_height])).actInv(
            pin.Force(out.wrench_base[:3], out.wrench_base[3:])
        )
        planar = np.array([kkt[1] + kkt[2], kkt[0], b.axle_x * kkt[0] - b.right_y * kkt[1] - b.left_y * kkt[2]])
        np.testing.assert_allclose(at_b.vector[[0, 1, 5]], planar, atol=1e-8 * max(1.0, np.abs(planar).max()))


def wheel_axle_inertia(robot, joint):
    """The wheel's moment of inertia [kg m^2] about its own axle (its centre of mass is on it), armature included."""
    model = robot.model
    j = model.getJointId(joint)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    axis = np.asarray(data.joints[j].S).reshape(6, -1)[3:, 0]
    inertia = model.inertias[j]
    assert np.linalg.norm(np.cross(inertia.lever, axis)) < 1e-12  # the wheel's centre of mass on its axle
    return float(axis @ inertia.inertia @ axis) + float(model.armature[model.joints[j].idx_v])


@pytest.mark.parametrize(("which", "rtol"), [("robot", 1e-9), ("tiago", 1e-6)])
def test_a_wheels_ground_force_is_its_torque_less_its_spin_up_over_the_radius(which, rtol, request):
    """The wheel's own balance about its axle: tau_i - r F_i = I_w thetaddot_i
    (the ground's force F_i at the rim, r below the axle; the joint's
    reactions pass through the axle, and an axisymmetric wheel's momentum
    along the axle is I_w thetadot_i whatever the yaw). The paper robot's
    wheels are discs (measured: 2e-13); TIAGo's tensor is axisymmetric to
    some 4e-8 kg m^2 (its products of inertia), whose gyroscopic torques
    leave some 5e-8 of the force."""
    robot = request.getfixturevalue(which)
    r = robot.wheels.radius
    inertia = np.array([wheel_axle_inertia(robot, name) for name in robot.wheel_joints])
    rng = np.random.default_rng(8)
    for _ in range(4):
        q, eta, _ = random_sample(robot, rng)
        tau = 5.0 * rng.standard_normal(robot.k)
        out = rolling_support_forces(robot, q, eta, tau)
        etadot = robot.forward_dynamics(q, eta, tau)
        expected = (tau[:2] - inertia * etadot[:2]) / r
        np.testing.assert_allclose(out.longitudinal, expected, rtol=rtol, atol=1e-9)


def test_with_massless_wheel_spin_the_ground_force_is_the_torque_over_the_radius(robot):
    """Wheels of negligible spin inertia (1e-9 kg m^2, mass kept): F_i = tau_i / r to 1e-6 (the
    spin-up term is some 1e-7 of it; a smaller inertia costs the plant's KKT solve digits instead)."""
    model = robot.model.copy()
    for name in robot.wheel_joints:
        j = model.getJointId(name)
        old = model.inertias[j]
        model.inertias[j] = pin.Inertia(old.mass, old.lever, 1e-9 * np.eye(3))
    light = robot.with_model(model)
    rng = np.random.default_rng(2)
    for _ in range(3):
        q, eta, _ = random_sample(light, rng)
        tau = np.r_[rng.uniform(-10, 10, 2), rng.uniform(-2, 2, light.k - 2)]
        out = rolling_support_forces(light, q, eta, tau)
        np.testing.assert_allclose(out.longitudinal, tau[:2] / light.wheels.radius, rtol=1e-6)


# ------------------------------------------------------------- loads at rest
@pytest.mark.parametrize("arm", [(-np.pi / 4, np.pi / 4), (0.0, 0.0), (1.2, -2.0), (2.5, 0.3), (np.pi, 0.0)], ids=str)
def test_the_tripods_loads_at_rest_are_hand_statics(robot, arm):
    """At rest the wheels (x = 0, y = -+b) and the front caster (x = L, y = 0)
    carry m g between them with the moments of the centre of mass: the caster
    N_c = m g x_c / L, the wheels m g - N_c shared by the roll moment
    (N_l - N_r) b = m g y_c; the ZMP is under the centre of mass; at rest no
    wheel needs friction."""
    heading = 0.9
    q = robot.configuration(1.0, -2.0, heading, [0.4, -0.3, *arm])
    zero = np.zeros(robot.k)
    out = support_forces(robot, q, zero, zero)
    weight = pin.computeTotalMass(robot.model) * G
    com_world = pin.centerOfMass(robot.model, robot.data, q)
    x_c, y_c, _ = yaw_rotation(q).T @ (com_world - np.r_[q[0], q[1], 0.0])  # in B
    b = robot.wheels.half_track
    length = 0.25  # the front caster's x in the URDF
    caster = weight * x_c / length
    left = 0.5 * (weight - caster) + weight * y_c / (2 * b)
    right = weight - caster - left
    assert out.layout.names == ("right_wheel_collision_0", "left_wheel_collision_0", "front_caster_collision_0")
    assert out.layout.stops == ("rear_caster_collision_0",)
    assert out.rule == "tripod" and out.pitch == 0.0
    np.testing.assert_allclose(out.normal, [right, left, caster], rtol=1e-9, atol=1e-9)
    assert out.normal.sum() == pytest.approx(weight, rel=1e-12)
    np.testing.assert_allclose(out.zmp, [x_c, y_c], atol=1e-12)
    np.testing.assert_allclose(out.zmp_world, com_world[:2], atol=1e-12)
    lever = com_world[:2] - q[:2]  # the moments are about O, the ground point under B
    np.testing.assert_allclose(out.wrench, [0, 0, weight, weight * lever[1], -weight * lever[0], 0], atol=1e-9)
    np.testing.assert_allclose(out.required_friction, 0.0, atol=1e-15)
    np.testing.assert_allclose(out.friction_margin, support_loads.GROUND_FRICTION, atol=1e-15)
    inside = bool(np.all(out.normal > 0))
    assert (out.zmp_margin > 0) == inside and out.tips == (not inside)
    assert out.min_normal == out.normal.min()


def test_the_zmps_margin_is_its_distance_to_the_triangles_nearest_edge(robot):
    """The paper robot's support triangle (0, -b), (L, 0), (0, b): at rest
    the margin is the ZMP's distance to the nearest of its three edges
    (each edge's inward normal by hand); a hard forward acceleration (the
    ZMP at x_c - h a / g) puts the ZMP behind the axle line x = 0, the margin
    minus its distance behind it, and the caster's load negative (it tips)."""
    b, length = robot.wheels.half_track, 0.25
    zero = np.zeros(robot.k)
    q = robot.configuration(0, 0, 0, [0, 0, 0.6, -1.1])
    inside = support_forces(robot, q, zero, zero)
    p = inside.zmp
    right = (p - np.array([0.0, -b])) @ (np.array([-b, length]) / np.hypot(b, length))
    left = (p - np.array([length, 0.0])) @ (np.array([-b, -length]) / np.hypot(b, length))
    assert min(p[0], right, left) > 0 and not inside.tips
    assert inside.zmp_margin == pytest.approx(min(p[0], right, left), abs=1e-12)
    a = 20.0
    behind = support_forces(robot, q, zero, np.r_[a / robot.wheels.radius, a / robot.wheels.radius, 0.0, 0.0])
    assert behind.zmp[0] < 0 and abs(behind.zmp[1]) < b and behind.normal[2] < 0 and behind.tips
    assert behind.zmp_margin == pytest.approx(behind.zmp[0], abs=1e-12)


def test_tiagos_springs_rule_balances_and_loads_each_caster_by_its_spring(tiago):
    """Six supports: the wheels rigid, each caster on the MuJoCo model's
    preloaded spring. The loads balance the weight and its moments; the
    casters' loads are P + k theta (x_j - axle_x) at the pitch theta the rule
    reports (each pair alike, TIAGo's casters being symmetric); with the arm
    at tiago_circle's start the rear pair lifts (load 0) and the rest still
    balances. The minimum-norm rule balances too, with loads orthogonal to
    every load pattern that balances nothing."""
    layout = support_layout(tiago)
    assert layout.springs == contacts.sprung(tiago, [0.0] * 4)
    assert layout.kinds == ("wheel", "wheel", "caster", "caster", "caster", "caster") and layout.stops == ()
    weight = pin.computeTotalMass(tiago.model) * G
    zero = np.zeros(tiago.k)
    start = np.array(load_scenario(shipped_scenario("tiago_circle")).initial.arm)
    for arm, lifted in ((np.zeros(7), False), (start, True)):
        q = tiago.configuration(0.0, 0.0, 0.0, np.r_[0.0, 0.0, arm])
        com = pin.centerOfMass(tiago.model, tiago.data, q)
        out = support_forces(tiago, q, zero, zero, layout=layout)
        points = layout.ground_points
        assert out.rule == "springs"
        assert out.normal.sum() == pytest.approx(weight, rel=1e-12)
        np.testing.assert_allclose(points.T @ out.normal, weight * com[:2], atol=1e-9 * weight)
        lever = points[2:, 0] - tiago.wheels.axle_x
        springs = layout.springs.preload + layout.springs.stiffness * out.pitch * lever
        np.testing.assert_allclose(out.normal[2:], np.maximum(springs, 0.0), atol=1e-9)
        front, rear = lever > 0, lever < 0
        assert np.ptp(out.normal[2:][front]) < 1e-9 and np.ptp(out.normal[2:][rear]) < 1e-9
        assert out.pitch > 0  # nose down: the centre of mass is ahead of the axle
        assert (out.normal[2:][rear] == 0).all() == lifted and (springs[rear] < 0).all() == lifted
        assert out.normal[:2].min() > 0 and out.zmp_margin > 0
        least = support_forces(tiago, q, zero, zero, rule="minimum_norm", layout=layout)
        equations = np.vstack([np.ones(6), points[:, 1], -points[:, 0]])
        np.testing.assert_allclose(equations @ least.normal, equations @ out.normal, atol=1e-9 * weight)
        null = np.linalg.svd(equations)[2][3:]
        np.testing.assert_allclose(null @ least.normal, 0.0, atol=1e-9 * weight)


# ------------------------------------------------------- MuJoCo's contacts at rest
def held_contact_loads(plant, q0, seconds, average_over=0.0):
    """MuJoCo's normal force [N] on each support, by name, and B's pitch
    [rad] after the plant's reset at q0, every joint held at q0 by the
    model's own joint equalities (the reset's hold, kept on) for
    ``seconds``; with ``average_over`` [s], their means over that last
    stretch, sampled every 10 ms."""
    plant.reset(q0, np.zeros(plant.robot.k))
    m, d = plant.model, plant.data
    holds = [
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"{name}{mujoco_model.HOLD_SUFFIX}")
        for name in plant.layout.joints
    ]
    m.eq_data[holds, 0] = plant.pinocchio_joint_positions(q0)
    d.eq_active[holds] = 1
    per_sample = int(round(0.01 / plant.timestep))
    mujoco.mj_step(m, d, int(round((seconds - average_over) / 0.01)) * per_sample)
    loads, pitches = [plant.contact_forces()], [plant.base_pose()[4]]
    for _ in range(int(round(average_over / 0.01))):
        mujoco.mj_step(m, d, per_sample)
        loads.append(plant.contact_forces())
        pitches.append(plant.base_pose()[4])
    return {name: float(np.mean([s[name] for s in loads])) for name in loads[0]}, float(np.mean(pitches))


@needs_mujoco
@pytest.mark.parametrize("which", ["robot", "tiago"])
def test_the_supports_are_the_mujoco_models_contact_geoms(which, request):
    """The layout's supports are the MuJoCo model's wheel and caster geoms
    (less the stops), each contact point the geom's centre less its radius
    with B level at the origin and its wheels on the ground."""
    from mobman_pin.mujoco.plant import MujocoPlant

    robot = request.getfixturevalue(which)
    plant = MujocoPlant(robot, friction=1.0)
    layout = support_layout(robot)
    geoms = (*plant.layout.wheels, *plant.layout.casters)
    assert set(layout.names) | set(layout.stops) == {g.name for g in geoms}
    m, d = plant.model, plant.data
    mujoco.mj_resetData(m, d)
    d.qpos[2] = mujoco_model.rest_height(plant.layout)
    mujoco.mj_forward(m, d)
    radius = {g.name: g.radius for g in geoms}
    for name, point in zip(layout.names, layout.points):
        centre = d.geom_xpos[plant.contact_geom_ids[name]] - np.r_[0.0, 0.0, d.qpos[2]]
        np.testing.assert_allclose(point, centre - np.r_[0.0, 0.0, radius[name]], atol=1e-12)
    assert plant.layout.ground_height == pytest.approx(layout.ground_height, abs=1e-15)


@needs_mujoco
def test_the_paper_robots_loads_at_rest_are_mujocos(robot):
    """The tripod's loads at rest, arm at four postures, within 10 % of
    MuJoCo's (measured: 1e-4); MuJoCo's rear stop carries nothing."""
    from mobman_pin.mujoco.plant import MujocoPlant

    plant = MujocoPlant(robot, friction=1.0)
    zero = np.zeros(robot.k)
    for arm in ((-np.pi / 4, np.pi / 4), (0.0, 0.0), (1.2, -2.0), (2.5, 0.3)):
        q0 = robot.configuration(0.5, -0.3, 0.7, [0.0, 0.0, *arm])
        measured, _ = held_contact_loads(plant, q0, 0.2)
        out = support_forces(robot, q0, zero, zero)
        assert measured["rear_caster_collision_0"] == 0.0
        ours = dict(zip(out.layout.names, out.normal))
        for name, load in ours.items():
            assert load == pytest.approx(measured[name], rel=0.10), (arm, name, load, measured[name])


@needs_mujoco
def test_tiagos_loads_at_rest_are_mujocos_on_its_sprung_casters(tiago):
    """TIAGo on MuJoCo's sprung casters, every joint held: its rear casters
    chatter at rest (tens of hertz, their load swinging between 0 and some
    30 N with the arm at zero), so MuJoCo's loads are averaged over 10 s.
    The wheels and the front casters within 10 % of the springs' rule, the
    rear casters (some 3 % of the weight) within 1 % of the weight, the
    lifted rear pair at 0 in both; the pitch within 15 % (MuJoCo's soft
    contacts add their own compliance in series with the springs)."""
    from mobman_pin.mujoco.plant import MujocoPlant

    plant = MujocoPlant(tiago, friction=1.0)
    zero = np.zeros(tiago.k)
    weight = pin.computeTotalMass(tiago.model) * G
    start = np.array(load_scenario(shipped_scenario("tiago_circle")).initial.arm)
    for arm in (np.zeros(7), start):
        q0 = tiago.configuration(0.0, 0.0, 0.0, np.r_[0.0, 0.0, arm])
        measured, pitch = held_contact_loads(plant, q0, 11.0, average_over=10.0)
        out = support_forces(tiago, q0, zero, zero)
        assert sum(measured.values()) == pytest.approx(weight, rel=2e-3)
        for name, load, kind in zip(out.layout.names, out.normal, out.layout.kinds):
            if kind == "wheel" or "front" in name:
                assert load == pytest.approx(measured[name], rel=0.10), (name, load, measured[name])
            else:
                assert abs(load - measured[name]) < 0.01 * weight, (name, load, measured[name])
        assert out.pitch == pytest.approx(pitch, rel=0.15)


# ----------------------------------------------------------- load transfer
def test_a_forward_acceleration_moves_m_a_h_over_l_from_the_caster_to_the_wheels(robot):
    """From rest, the whole robot accelerating forward at a (wheels at
    a / r, the arm still): the ground pushes m a forward at the contacts, a
    pitching moment m a h (h the centre of mass's height) that the tripod of
    length L takes by moving m a h / L from the front caster to the wheels,
    plus the wheels' own spin-up 2 I_w (a / r) / L (0.2 % of it here)."""
    zero = np.zeros(robot.k)
    q = robot.configuration(0.0, 0.0, 0.3, [0.0, 0.0, -np.pi / 4, np.pi / 4])
    r, length = robot.wheels.radius, 0.25
    mass = pin.computeTotalMass(robot.model)
    h = pin.centerOfMass(robot.model, robot.data, q)[2]
    spin = sum(wheel_axle_inertia(robot, name) for name in robot.wheel_joints)
    rest = support_forces(robot, q, zero, zero)
    for a in (-2.0, 0.5, 2.0):
        etadot = np.r_[a / r, a / r, zero[2:]]
        out = support_forces(robot, q, zero, etadot)
        transfer = out.normal - rest.normal
        textbook = mass * a * h / length
        assert transfer[2] == pytest.approx(-textbook, rel=0.01)
        assert transfer[2] == pytest.approx(-textbook - spin * (a / r) / length, rel=1e-9)
        assert transfer[:2].sum() == pytest.approx(-transfer[2], rel=1e-9)
        assert out.longitudinal.sum() == pytest.approx(mass * a, rel=1e-9)  # the ground pushes m a
        assert out.wrench_base[0] == pytest.approx(mass * a, rel=1e-9)


# ------------------------------------------------------- the paper's first sample
def test_the_paper_first_sample_asks_for_more_friction_than_any_ground_has():
    """paper_vibratory's first torque (the decoupling controller at the
    initial state, the vibratory disturbance at t = 0) on its perturbed
    plant: each wheel's required friction is |(F_long, F_lat)| / N where it
    is loaded and inf where not, above mu = 1 for one wheel at least; the
    longitudinal forces are the wheels' torques less their spin-up over r."""
    scenario = load_scenario(shipped_scenario("paper_vibratory"))
    setup = experiment.build(scenario)
    plant = setup.plant
    step = setup.controller.compute(0.0, setup.q0, setup.eta0)
    torque = step.tau + np.broadcast_to(np.asarray(setup.disturbance(0.0), dtype=float), (plant.k,))
    out = rolling_support_forces(plant, setup.q0, setup.eta0, torque)
    assert out.residual < 1e-8 * np.abs(torque).max()
    tangential = np.hypot(out.longitudinal, out.lateral)
    for i in range(2):
        if out.normal[i] > 0:
            assert out.required_friction[i] == pytest.approx(tangential[i] / out.normal[i], rel=1e-12)
            assert out.friction_margin[i] == pytest.approx(1.0 - out.required_friction[i], rel=1e-12)
        else:
            assert out.required_friction[i] == np.inf and out.friction_margin[i] == -np.inf
    assert out.required_friction.max() > support_loads.GROUND_FRICTION and out.slips
    etadot = plant.forward_dynamics(setup.q0, setup.eta0, torque)
    inertia = np.array([wheel_axle_inertia(plant, name) for name in plant.wheel_joints])
    np.testing.assert_allclose(out.longitudinal, (torque[:2] - inertia * etadot[:2]) / plant.wheels.radius, rtol=1e-9)
    assert out.normal.sum() == pytest.approx(pin.computeTotalMass(plant.model) * G, rel=1e-12)


# ----------------------------------------------------------------- refusals
def test_a_rule_that_does_not_fit_the_supports_and_bad_input_are_refused(robot, tiago):
    zero = np.zeros(robot.k)
    q = robot.configuration(0, 0, 0, zero)
    with pytest.raises(ConfigurationError, match="does not fit 3 supports"):
        support_forces(robot, q, zero, zero, rule="springs")
    with pytest.raises(ParameterError, match="rule"):
        support_forces(robot, q, zero, zero, rule="tripd")
    with pytest.raises(ParameterError, match="friction"):
        support_forces(robot, q, zero, zero, friction=-0.1)
    with pytest.raises(ConfigurationError, match="etadot"):
        support_forces(robot, q, zero, np.zeros(3))
    with pytest.raises(ConfigurationError, match="does not fit 6 supports"):
        support_forces(
            tiago, tiago.configuration(0, 0, 0, np.zeros(tiago.k)), np.zeros(tiago.k), np.zeros(tiago.k), rule="tripod"
        )


def test_a_robot_without_a_resting_caster_does_not_stand(tmp_path):
    """Both casters lifted 2 mm clear (stops only): two wheels alone."""
    text = paper_robot_urdf().read_text().replace('<origin xyz="0.250 0 0.025"', '<origin xyz="0.250 0 0.027"')
    path = tmp_path / "no_caster.urdf"
    path.write_text(text)
    robot = mp.MobileManipulator.from_urdf(path)
    with pytest.raises(ConfigurationError, match="two wheels alone do not stand"):
        support_layout(robot)
