"""Analytical derivatives of the reduced dynamics against references that do
not use Pinocchio's RNEA derivatives.

The references: central differences on the configuration manifold of the
package's forward dynamics (``robot.forward_dynamics``: Pinocchio's
constrained Cholesky on CRBA and RNEA, not the derivative formula) and of an
Euler step built here from it; M~^-1 from ``robot.reduced_dynamics``; the
exact polarisation of C~, which is quadratic in eta; the paper robot's sympy
Lagrangian (no Pinocchio, no URDF); the planar symmetry of the dynamics.
Last, the decoupling controller's closed loop, linearised with these
derivatives at a set point of the shipped circle and along it, has the PD's
roots on the outputs' errors.
Each state is random but seeded: x, y, phi, joint angles within the URDF's
limits (wheels in [-pi, pi]), eta, tau and d.

The compiled twin (``_core.Robot``, cpp/robot.cpp, through
:class:`mobman_pin.compiled.bridge.CompiledDerivatives`) passes the same
finite-difference checks and agrees with the Python twin to 1e-10; without
the core those tests skip, and with MOBMAN_PIN_REQUIRE_CORE=1 they fail.
"""

import numpy as np
import pinocchio as pin
import pytest
from twins import require_core

from mobman_pin.compiled import bridge as core
from mobman_pin.exceptions import ConfigurationError, ParameterError
from mobman_pin.model.derivatives import (
    EulerStepDerivatives,
    ReducedDerivatives,
    euler_step_derivatives,
    forward_dynamics_derivatives,
)

#: Random states per robot for the finite-difference checks.
STATES = 100
#: Central-difference steps on the tangent space of q [m, rad] and on eta, tau
#: [rad/s, N m]: TIAGo's light wrist makes etadot's third derivative in q large
#: (truncation about 1e-6 of the Jacobian at 1e-4, 1e-8 at 1e-5); etadot is
#: quadratic in eta and linear in tau, so there the step can be larger.
STEP_Q, STEP_RATE = 1e-5, 1e-3
#: Largest max|J - J_fd| / max|J_fd| accepted, per Jacobian and state.
TOLERANCE = 1e-6

ROBOTS = ["robot", "tiago"]
#: The two twins of the derivatives: model/derivatives.py and the compiled core's.
BACKENDS = ["python", "compiled"]
#: Largest max|compiled - python| / max|python| accepted, per array and state.
TWIN_TOLERANCE = 1e-10
#: Largest difference [m, rad, rad/s] of a step's (q+, eta+) from the step written out with
#: robot.forward_dynamics (Pinocchio's constrained Cholesky): the Python twin makes the
#: same calls; the compiled twin solves with M~'s own Cholesky (TIAGo: 1.3e-12 at most).
STEP_AGREEMENT = {"python": 1e-12, "compiled": 1e-10}


def twin(robot, backend: str):
    """(forward_dynamics_derivatives, euler_step_derivatives) of one backend,
    both with the Python twin's signature (robot, q, eta, tau[, dt], d)."""
    if backend == "python":
        return forward_dynamics_derivatives, euler_step_derivatives
    require_core()  # skips without the core, fails where MOBMAN_PIN_REQUIRE_CORE=1
    compiled = core.CompiledDerivatives(robot)

    def dynamics(robot, q, eta, tau, d=None):
        return compiled.forward_dynamics_derivatives(q, eta, tau, d)

    def step(robot, q, eta, tau, dt, d=None):
        return compiled.euler_step_derivatives(q, eta, tau, dt, d)

    return dynamics, step


def joint_ranges(robot) -> tuple[np.ndarray, np.ndarray]:
    """Position limits of the actuated joints in eta order; [-pi, pi] for
    continuous joints (the wheels) and joints without limits."""
    lower, upper = np.full(robot.k, -np.pi), np.full(robot.k, np.pi)
    for i, joint_id in enumerate(robot.actuated_joint_ids):
        joint = robot.model.joints[joint_id]
        if joint.nq == 1:
            lo, hi = robot.model.lowerPositionLimit[joint.idx_q], robot.model.upperPositionLimit[joint.idx_q]
            lower[i], upper[i] = max(lo, -np.pi), min(hi, np.pi)
    return lower, upper


def random_states(robot, seed: int, n: int = STATES):
    """n seeded (q, eta, tau, d, dt): pose in [-5, 5]^2 x [-pi, pi], joints
    within limits, eta ~ N(0, 1) rad/s, tau ~ N(0, 2) N m, d ~ N(0, 1) N m
    (None in every third state), dt log-uniform in [1 ms, 50 ms]."""
    rng = np.random.default_rng(seed)
    lower, upper = joint_ranges(robot)
    for i in range(n):
        pose = rng.uniform([-5.0, -5.0, -np.pi], [5.0, 5.0, np.pi])
        q = robot.configuration(*pose, rng.uniform(lower, upper))
        eta = rng.standard_normal(robot.k)
        tau = 2.0 * rng.standard_normal(robot.k)
        d = None if i % 3 == 0 else rng.standard_normal(robot.k)
        dt = float(np.exp(rng.uniform(np.log(1e-3), np.log(5e-2))))
        yield q, eta, tau, d, dt


def central_jacobian(fun, n: int, h: float) -> np.ndarray:
    """(fun(h e_i) - fun(-h e_i)) / 2h, column by column."""
    columns = []
    for e in np.eye(n):
        columns.append((fun(h * e) - fun(-h * e)) / (2.0 * h))
    return np.column_stack(columns)


def relative_error(J: np.ndarray, reference: np.ndarray) -> float:
    """max|J - reference| / max|reference|."""
    return float(np.abs(J - reference).max() / np.abs(reference).max())


@pytest.mark.parametrize("name", ROBOTS)
def test_etadot_is_the_forward_dynamics_and_dtau_the_inverse_reduced_inertia(name, request):
    """etadot equals robot.forward_dynamics and the dense solve of eq. 4 with
    robot.reduced_dynamics; d etadot / d tau equals inv(M~) from the latter."""
    robot = request.getfixturevalue(name)
    for q, eta, tau, d, _ in random_states(robot, seed=10, n=20):
        f = forward_dynamics_derivatives(robot, q, eta, tau, d)
        assert isinstance(f, ReducedDerivatives)
        assert f.detadot_dq.shape == (robot.k, robot.model.nv)
        assert f.detadot_deta.shape == f.detadot_dtau.shape == (robot.k, robot.k)
        rd = robot.reduced_dynamics(q, eta)
        torque = tau if d is None else tau + d
        np.testing.assert_allclose(f.etadot, robot.forward_dynamics(q, eta, tau, d), rtol=1e-10, atol=1e-10)
        assert relative_error(f.etadot, np.linalg.solve(rd.M, torque - rd.C)) < 1e-10
        assert relative_error(f.detadot_dtau, np.linalg.inv(rd.M)) < 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ROBOTS)
def test_dynamics_jacobians_match_central_differences_on_the_manifold(name, backend, request):
    """q perturbed by pin.integrate(q, +-h e_i), eta and tau by +-h e_j, at
    100 states: every Jacobian to 1e-6 of its largest entry, on both twins."""
    robot = request.getfixturevalue(name)
    derivatives, _ = twin(robot, backend)
    model, nv, k = robot.model, robot.model.nv, robot.k
    worst = {"q": 0.0, "eta": 0.0, "tau": 0.0}
    for q, eta, tau, d, _ in random_states(robot, seed=11):
        f = derivatives(robot, q, eta, tau, d)
        by_q = central_jacobian(lambda dq: robot.forward_dynamics(pin.integrate(model, q, dq), eta, tau, d), nv, STEP_Q)
        by_eta = central_jacobian(lambda de: robot.forward_dynamics(q, eta + de, tau, d), k, STEP_RATE)
        by_tau = central_jacobian(lambda du: robot.forward_dynamics(q, eta, tau + du, d), k, STEP_RATE)
        worst["q"] = max(worst["q"], relative_error(f.detadot_dq, by_q))
        worst["eta"] = max(worst["eta"], relative_error(f.detadot_deta, by_eta))
        worst["tau"] = max(worst["tau"], relative_error(f.detadot_dtau, by_tau))
    assert max(worst.values()) < TOLERANCE, worst


def reference_euler_step(robot, q, eta, tau, dt, d):
    """The step written out with the package's forward dynamics (not its derivatives)."""
    eta_next = eta + dt * robot.forward_dynamics(q, eta, tau, d)
    return pin.integrate(robot.model, q, dt * (robot.S @ eta_next)), eta_next


#: Distance [rad, m] along every tangent direction from q+ to the base point of the chart of :func:`tangent_chart`.
CHART_OFFSET = 0.5


def tangent_chart(model, centre: np.ndarray):
    """q -> its tangent coordinates at ``centre`` to first order, from pin.difference.

    pin.difference(centre, q) itself cannot measure the small changes of a
    finite difference: Pinocchio's SO(2) log (the root's heading,
    continuous joints) returns exactly 0 when the trace of the relative
    rotation exceeds 2, which rounding makes it do for angles below about
    3e-8 rad. So q is measured from a base point p half a radian (or metre)
    away, g(q) = difference(p, q), and mapped back to the tangent at centre
    by the inverse of g's derivative there (itself central differences).
    """
    nv = model.nv
    base = pin.integrate(model, centre, -CHART_OFFSET * np.ones(nv))
    g0 = pin.difference(model, base, centre)
    dg = central_jacobian(lambda dq: pin.difference(model, base, pin.integrate(model, centre, dq)), nv, STEP_Q)
    dg_inv = np.linalg.inv(dg)
    return lambda q: dg_inv @ (pin.difference(model, base, q) - g0)


def test_pinocchio_difference_snaps_small_rotations_to_zero(robot):
    """Why :func:`tangent_chart` exists: a rotation of 1e-8 rad, from a
    configuration whose (cos, sin) rounds above norm 1, differences to 0."""
    model = robot.model
    q = robot.configuration(0.0, 0.0, 0.0, np.zeros(robot.k))
    q[2:4] = -0.5433995011260371, 0.8394742296080174  # cos^2 + sin^2 - 1 = 4.4e-16
    turn = np.zeros(model.nv)
    turn[2] = 1e-8
    moved = pin.integrate(model, q, turn)
    assert pin.difference(model, q, moved)[2] == 0.0
    assert tangent_chart(model, q)(moved)[2] == pytest.approx(1e-8, rel=1e-6)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", ROBOTS)
def test_euler_step_jacobians_match_central_differences_on_the_manifold(name, backend, request):
    """Fx and Fu against central differences of the step at 100 states, the
    change of q+ measured in its tangent space (:func:`tangent_chart`), on both twins."""
    robot = request.getfixturevalue(name)
    _, euler_step = twin(robot, backend)
    model, nv, k = robot.model, robot.model.nv, robot.k
    worst = {"Fx": 0.0, "Fu": 0.0, "x+": 0.0}
    for q, eta, tau, d, dt in random_states(robot, seed=12):
        step = euler_step(robot, q, eta, tau, dt, d)
        assert isinstance(step, EulerStepDerivatives)
        assert step.Fx.shape == (nv + k, nv + k) and step.Fu.shape == (nv + k, k)
        q_next, eta_next = reference_euler_step(robot, q, eta, tau, dt, d)
        worst["x+"] = max(
            worst["x+"], np.abs(pin.difference(model, q_next, step.q)).max(), np.abs(step.eta - eta_next).max()
        )
        chart = tangent_chart(model, step.q)

        def tangent_after(q_start, eta_start, tau_):
            qn, en = reference_euler_step(robot, q_start, eta_start, tau_, dt, d)
            return np.concatenate((chart(qn), en - step.eta))

        by_q = central_jacobian(lambda dq: tangent_after(pin.integrate(model, q, dq), eta, tau), nv, STEP_Q)
        by_eta = central_jacobian(lambda de: tangent_after(q, eta + de, tau), k, STEP_RATE)
        by_u = central_jacobian(lambda du: tangent_after(q, eta, tau + du), k, STEP_RATE)
        worst["Fx"] = max(worst["Fx"], relative_error(step.Fx, np.hstack((by_q, by_eta))))
        worst["Fu"] = max(worst["Fu"], relative_error(step.Fu, by_u))
    # the Python twin steps with robot.forward_dynamics' own solve; the compiled one factors M~ itself
    assert worst["x+"] < STEP_AGREEMENT[backend] and worst["Fx"] < TOLERANCE and worst["Fu"] < TOLERANCE, worst


@pytest.mark.parametrize("name", ROBOTS)
def test_velocity_jacobian_equals_the_exact_polarisation_of_the_bias(name, request):
    """C~(q, eta) is a quadratic form in eta plus gravity, so its derivative
    along e_j is (C~(eta + e_j) - C~(eta - e_j)) / 2 exactly, for a unit step:
    d etadot / d eta = -M~^-1 dC~/d eta to rounding, from CRBA and RNEA alone."""
    robot = request.getfixturevalue(name)
    worst = 0.0
    for q, eta, tau, d, _ in random_states(robot, seed=13):
        f = forward_dynamics_derivatives(robot, q, eta, tau, d)
        rd = robot.reduced_dynamics(q, eta)
        dC = np.column_stack(
            [(robot.reduced_dynamics(q, eta + e).C - robot.reduced_dynamics(q, eta - e).C) / 2 for e in np.eye(robot.k)]
        )
        worst = max(worst, relative_error(f.detadot_deta, -np.linalg.solve(rd.M, dC)))
    assert worst < 1e-9, worst


@pytest.mark.parametrize("name", ROBOTS)
def test_configuration_jacobian_vanishes_along_the_plane(name, request):
    """Gravity is vertical and the floor flat: the dynamics do not depend on
    the base's pose, so the columns of the root (dx, dy, dphi) are zero."""
    robot = request.getfixturevalue(name)
    for q, eta, tau, d, _ in random_states(robot, seed=14, n=20):
        f = forward_dynamics_derivatives(robot, q, eta, tau, d)
        assert np.abs(f.detadot_dq[:, :3]).max() < 1e-12 * np.abs(f.detadot_dq).max()


def test_paper_robot_against_the_sympy_lagrangian(robot):
    """The paper robot's derivatives from the closed-form Lagrangian (no
    Pinocchio), differentiated by Richardson-extrapolated central differences
    in its coordinates q7 = (x, y, phi, th_r, th_l, th_1, th_2), and mapped to
    Pinocchio's tangent space: a tangent dq moves (x, y) by R(phi) (dq_0,
    dq_1) in the world, phi by dq_2 and each joint angle by its own entry."""
    pytest.importorskip("sympy")
    from mobman_pin.sim.verification import lagrangian_reduced_model

    reference = lagrangian_reduced_model()

    def etadot(q7, eta, tau):
        M, C = reference(q7, eta)
        return np.linalg.solve(M, tau - C)

    def richardson(fun, n, h=1e-3):
        return (4.0 * central_jacobian(fun, n, h / 2) - central_jacobian(fun, n, h)) / 3.0

    worst = {"q": 0.0, "eta": 0.0}
    for q, eta, tau, d, _ in random_states(robot, seed=15, n=10):
        torque = tau if d is None else tau + d
        pose = robot.base_pose(q)
        q7 = np.concatenate((pose, robot.joint_positions(q)))
        chain = np.zeros((7, robot.model.nv))  # d q7 / d (tangent of q)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        chain[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        chain[3 + np.arange(robot.k), robot.eta_velocity_indices] = 1.0
        by_q7 = richardson(lambda dq7: etadot(q7 + dq7, eta, torque), 7)
        by_eta = richardson(lambda de: etadot(q7, eta + de, torque), robot.k)
        f = forward_dynamics_derivatives(robot, q, eta, tau, d)
        worst["q"] = max(worst["q"], relative_error(f.detadot_dq, by_q7 @ chain))
        worst["eta"] = max(worst["eta"], relative_error(f.detadot_deta, by_eta))
    assert max(worst.values()) < 1e-8, worst


def test_results_are_not_views_of_pinocchio_data(robot):
    """computeRNEADerivatives returns views of data.dtau_dq and data.dtau_dv:
    a later call in the same data must leave earlier results unchanged."""
    data = robot.create_data()
    (q1, eta1, tau1, d1, dt), (q2, eta2, tau2, d2, _) = random_states(robot, seed=16, n=2)
    first = euler_step_derivatives(robot, q1, eta1, tau1, dt, d1, data)
    saved = {name: getattr(first.dynamics, name).copy() for name in ("detadot_dq", "detadot_deta", "detadot_dtau")}
    saved_Fx = first.Fx.copy()
    euler_step_derivatives(robot, q2, eta2, tau2, dt, d2, data)
    for name, value in saved.items():
        np.testing.assert_array_equal(getattr(first.dynamics, name), value)
    np.testing.assert_array_equal(first.Fx, saved_Fx)
    unchecked = forward_dynamics_derivatives(robot, q1, eta1, tau1, d1, data, check=False)
    np.testing.assert_allclose(unchecked.detadot_dq, saved["detadot_dq"], rtol=0, atol=0)


@pytest.mark.parametrize("name", ROBOTS)
def test_compiled_twin_equals_the_python_twin(name, request):
    """The core's etadot, Jacobians, (q+, eta+), Fx and Fu against
    model/derivatives.py at 100 states: each array to 1e-10 of its largest
    entry, q+ to 1e-10 [m, rad] in its tangent space."""
    require_core()
    robot = request.getfixturevalue(name)
    model, nv, k = robot.model, robot.model.nv, robot.k
    compiled = core.CompiledDerivatives(robot)
    worst: dict[str, float] = {}

    def record(key, value, reference):
        worst[key] = max(worst.get(key, 0.0), relative_error(value, reference))

    for q, eta, tau, d, dt in random_states(robot, seed=17):
        f, g = (
            forward_dynamics_derivatives(robot, q, eta, tau, d),
            compiled.forward_dynamics_derivatives(q, eta, tau, d),
        )
        assert isinstance(g, ReducedDerivatives)
        for key in ("etadot", "detadot_dq", "detadot_deta", "detadot_dtau"):
            assert getattr(g, key).shape == getattr(f, key).shape, key
            record(key, getattr(g, key), getattr(f, key))
        record("forward_dynamics", compiled.forward_dynamics(q, eta, tau, d), robot.forward_dynamics(q, eta, tau, d))
        step, twin_step = (
            euler_step_derivatives(robot, q, eta, tau, dt, d),
            compiled.euler_step_derivatives(q, eta, tau, dt, d),
        )
        assert isinstance(twin_step, EulerStepDerivatives)
        assert twin_step.Fx.shape == (nv + k, nv + k) and twin_step.Fu.shape == (nv + k, k)
        assert twin_step.q.shape == (model.nq,) and twin_step.eta.shape == (k,)
        worst["q+"] = max(worst.get("q+", 0.0), float(np.abs(pin.difference(model, step.q, twin_step.q)).max()))
        for key in ("eta", "Fx", "Fu"):
            record(key, getattr(twin_step, key), getattr(step, key))
        record("step.detadot_dq", twin_step.dynamics.detadot_dq, step.dynamics.detadot_dq)
    assert max(worst.values()) < TWIN_TOLERANCE, worst


def test_compiled_twin_checks_its_inputs_and_keeps_its_results(robot):
    """The compiled twin refuses what the Python twin refuses (with ``check``),
    the core refuses wrong sizes without it, and a later call leaves the
    arrays of an earlier one unchanged."""
    require_core()
    compiled = core.CompiledDerivatives(robot)
    (q, eta, tau, d, dt), (q2, eta2, tau2, d2, _) = random_states(robot, seed=18, n=2)
    with pytest.raises(ConfigurationError):
        compiled.forward_dynamics_derivatives(q[:-1], eta, tau, d)
    with pytest.raises(ConfigurationError):
        compiled.euler_step_derivatives(q, eta, np.full(robot.k, np.nan), dt)
    with pytest.raises(ParameterError):
        compiled.euler_step_derivatives(q, eta, tau, -dt)
    with pytest.raises(ValueError):
        compiled.forward_dynamics_derivatives(q, eta[:-1], tau, check=False)
    first = compiled.euler_step_derivatives(q, eta, tau, dt, d)
    saved = first.Fx.copy(), first.dynamics.detadot_dq.copy()
    compiled.euler_step_derivatives(q2, eta2, tau2, dt, d2)
    np.testing.assert_array_equal(first.Fx, saved[0])
    np.testing.assert_array_equal(first.dynamics.detadot_dq, saved[1])
    unchecked = compiled.euler_step_derivatives(q, eta, tau, dt, d, check=False)
    np.testing.assert_array_equal(unchecked.Fx, saved[0])
    assert isinstance(core.derivatives(robot), core.CompiledDerivatives)


def spectrum_distance(eigenvalues: np.ndarray, expected: np.ndarray) -> float:
    """Largest |eigenvalue - its match| [1/s], each expected value matched
    with the nearest eigenvalue not matched yet (repeated roots included)."""
    assert len(eigenvalues) == len(expected)
    left, worst = list(eigenvalues), 0.0
    for value in expected:
        i = int(np.argmin(np.abs(np.array(left) - value)))
        worst = max(worst, abs(left.pop(i) - value))
    return worst


class SetPoint:
    """A reference held at one point p [m] of the plane: (p, 0, 0) at every time."""

    def __init__(self, point: np.ndarray):
        self.point = np.asarray(point, dtype=float)

    def __call__(self, t: float):
        return self.point, np.zeros(2), np.zeros(2)


def test_closed_loop_linearisation_has_the_pd_roots_on_the_output_errors(robot):
    """The decoupling controller with the PD outer loop (eq. 18, Kp = 100,
    Kd = 70, no observer) linearised about a point of the shipped circle
    reference (``paper_impact``'s eq. 25 at t0 = 1 s).

    Eigenvalues of a Jacobian are coordinate-free only at an equilibrium, so
    the reference is held at that point (y1d = its point, y2d = 0, zero
    derivatives): the robot at rest there, heading along the circle and the
    arm at th*, is an equilibrium of the closed loop. In the tangent
    coordinates dx = (dq, deta), with the controller's torque tau(q, eta)
    differentiated by central differences and the plant's by
    :func:`forward_dynamics_derivatives` (the transport term -ad(S eta) of
    dq vanishes at rest):

        A = [[0,                     S                      ],
             [f_q + f_tau tau_q,     f_eta + f_tau tau_eta  ]]

    The outputs' error dynamics are e'' + Kd e' + Kp e = 0 for each of the
    p = 4 outputs, so with H = d(y, ydot)/dx (central differences of the
    outputs) H A = L H, L = [[0, I], [-Kp I, -Kd I]]: A has each root of
    s^2 + Kd s + Kp four times, on eigenvectors that H maps to output
    errors, and the remaining 3 eigenvalues at 0 on H's kernel (the zero
    dynamics at rest: the heading about o* and the two wheel angles).
    At rest on this robot (no gravity torque in its plane) f_q and f_eta
    vanish and only f_tau = M~^-1 enters A; the test on the moving circle
    below exercises all three.
    """
    from mobman_pin.control.controller import DecouplingController, PDGains
    from mobman_pin.control.outputs import DecouplingOutputs
    from mobman_pin.control.references import Circle
    from mobman_pin.model import paper
    from mobman_pin.scenario.files import load_scenario, shipped_scenario

    scenario = load_scenario(shipped_scenario("paper_impact"))
    assert isinstance(scenario.reference, Circle)
    t0 = 1.0
    point, velocity, _ = scenario.reference(t0)
    outputs = DecouplingOutputs(robot, np.array(scenario.initial.arm))
    controller = DecouplingController(robot, SetPoint(point), outputs=outputs, gains=PDGains(kp=paper.KP, kd=paper.KD))
    phi = float(np.arctan2(velocity[1], velocity[0]))
    c, s = np.cos(phi), np.sin(phi)
    base = point - np.array([[c, -s], [s, c]]) @ outputs.o_star[:2]
    q0 = robot.configuration(base[0], base[1], phi, np.concatenate(([0.0, 0.0], outputs.theta_star)))
    eta0 = np.zeros(robot.k)
    model, nv, k, p = robot.model, robot.model.nv, robot.k, outputs.p
    np.testing.assert_allclose(outputs.evaluate(q0, eta0).y, np.concatenate((point, np.zeros(p - 2))), atol=1e-12)

    def torque(dq, deta):
        return controller.compute(t0, pin.integrate(model, q0, dq), eta0 + deta).tau

    tau0 = torque(np.zeros(nv), np.zeros(k))
    f = forward_dynamics_derivatives(robot, q0, eta0, tau0)
    assert np.abs(f.etadot).max() < 1e-10  # an equilibrium
    tau_q = central_jacobian(lambda dq: torque(dq, np.zeros(k)), nv, STEP_Q)
    tau_eta = central_jacobian(lambda de: torque(np.zeros(nv), de), k, STEP_Q)
    A = np.zeros((nv + k, nv + k))
    A[:nv, nv:] = robot.S
    A[nv:, :nv] = f.detadot_dq + f.detadot_dtau @ tau_q
    A[nv:, nv:] = f.detadot_deta + f.detadot_dtau @ tau_eta

    def output_state(dx):
        state = outputs.evaluate(pin.integrate(model, q0, dx[:nv]), eta0 + dx[nv:])
        return np.concatenate((state.y, state.ydot))

    H = central_jacobian(output_state, nv + k, STEP_Q)
    L = np.block([[np.zeros((p, p)), np.eye(p)], [-paper.KP * np.eye(p), -paper.KD * np.eye(p)]])
    assert relative_error(H @ A, L @ H) < 1e-9

    roots = np.roots([1.0, paper.KD, paper.KP])  # -68.54 and -1.459 1/s
    eigenvalues, vectors = np.linalg.eig(A)
    assert spectrum_distance(eigenvalues, np.concatenate((np.repeat(roots, p), np.zeros(nv + k - 2 * p)))) < 1e-6
    on_outputs = np.abs(eigenvalues) > 1e-3
    assert on_outputs.sum() == 2 * p
    seen = np.linalg.norm(H @ vectors, axis=0) / np.linalg.norm(vectors, axis=0)
    assert seen[on_outputs].min() > 1e-3 and seen[~on_outputs].max() < 1e-6


def test_closed_loop_linearisation_on_the_circle_has_the_pd_roots_seen_from_the_turning_base(robot):
    """The same closed loop (decoupling + PD, eq. 18, no observer) linearised
    about the paper robot tracking the shipped circle (``paper_impact``,
    eq. 25, radius r = 2 m at w = 1 rad/s) without error, at t0 = 1 s.

    Steady tracking is a relative equilibrium: the plant (the root's columns
    of d etadot / d q are zero), the circle and eq. 18 are invariant under a
    rotation about the circle's centre with a time shift, so eta is
    constant and the variational equations in the body-frame tangent
    coordinates dx = (dq, deta) have a constant matrix

        A = [[-ad(S eta),            S                      ],
             [f_q + f_tau tau_q,     f_eta + f_tau tau_eta  ]],

    -ad(S eta) the transport of the root's tangent (the derivative of
    dIntegrate(q, h S eta, ARG0) at h = 0), f from
    :func:`forward_dynamics_derivatives` (here f_q and f_eta are not zero:
    the Coriolis torques of the turn), tau differentiated by central
    differences. The world-frame errors of y1 obey e'' + Kd e' + Kp e = 0,
    and a fixed dx is seen by y1 rotated by w t, so H = d(y, ydot)/dx at t0
    satisfies H A = (L - Omega) H, Omega = w blockdiag(J, 0, J, 0) with J the
    rotation generator on the y1 and y1dot rows. A's eigenvalues are
    therefore: each root s of s^2 + Kd s + Kp twice (y2, in B) and as s +- i w
    (y1), the heading's zero dynamics -(w / o*_x) sqrt(r^2 - o*_x^2) (the
    point o* ahead of the axle leads the base around the circle) and two
    zeros (the wheel angles, on which nothing depends).
    """
    from mobman_pin.control.controller import DecouplingController, PDGains
    from mobman_pin.control.outputs import DecouplingOutputs
    from mobman_pin.control.references import Circle
    from mobman_pin.model import paper
    from mobman_pin.scenario.files import load_scenario, shipped_scenario

    scenario = load_scenario(shipped_scenario("paper_impact"))
    circle = scenario.reference
    assert isinstance(circle, Circle)
    t0, w, r = 1.0, circle.angular_rate, circle.radius
    point, velocity, _ = circle(t0)
    outputs = DecouplingOutputs(robot, np.array(scenario.initial.arm))
    controller = DecouplingController(robot, circle, outputs=outputs, gains=PDGains(kp=paper.KP, kd=paper.KD))
    model, nv, k, p = robot.model, robot.model.nv, robot.k, outputs.p
    ox = outputs.o_star[0]
    assert abs(robot.wheels.axle_x) < 1e-12 and ox > 0.0  # B on the axle (v_y = 0), o* ahead of it

    # steady heading: o*'s body velocity (v_x - w o*_y, w o*_x) is the circle's velocity seen from B
    phi = float(np.arctan2(velocity[1], velocity[0]) - np.arcsin(ox / r))
    c, s = np.cos(phi), np.sin(phi)
    base = point - np.array([[c, -s], [s, c]]) @ outputs.o_star[:2]
    q0 = robot.configuration(base[0], base[1], phi, np.concatenate(([0.0, 0.0], outputs.theta_star)))
    eta0 = np.linalg.solve(outputs.evaluate(q0, np.zeros(k)).Phi, np.concatenate((velocity, np.zeros(p - 2))))
    twist = robot.S @ eta0
    assert twist[2] == pytest.approx(w, rel=1e-12)

    def torque(dq, deta):
        return controller.compute(t0, pin.integrate(model, q0, dq), eta0 + deta).tau

    f = forward_dynamics_derivatives(robot, q0, eta0, torque(np.zeros(nv), np.zeros(k)))
    assert np.abs(f.etadot).max() < 1e-9  # eta stays constant: a relative equilibrium
    assert np.abs(f.detadot_dq).max() > 1e-2 and np.abs(f.detadot_deta).max() > 1e-2
    tau_q = central_jacobian(lambda dq: torque(dq, np.zeros(k)), nv, STEP_Q)
    tau_eta = central_jacobian(lambda de: torque(np.zeros(nv), de), k, STEP_Q)
    A = np.zeros((nv + k, nv + k))
    A[:nv, :nv] = (
        pin.dIntegrate(model, q0, STEP_Q * twist, pin.ArgumentPosition.ARG0)
        - pin.dIntegrate(model, q0, -STEP_Q * twist, pin.ArgumentPosition.ARG0)
    ) / (2 * STEP_Q)
    A[:nv, nv:] = robot.S
    A[nv:, :nv] = f.detadot_dq + f.detadot_dtau @ tau_q
    A[nv:, nv:] = f.detadot_deta + f.detadot_dtau @ tau_eta

    def output_state(dx):
        state = outputs.evaluate(pin.integrate(model, q0, dx[:nv]), eta0 + dx[nv:])
        return np.concatenate((state.y, state.ydot))

    H = central_jacobian(output_state, nv + k, STEP_Q)
    L = np.block([[np.zeros((p, p)), np.eye(p)], [-paper.KP * np.eye(p), -paper.KD * np.eye(p)]])
    Omega = np.zeros((2 * p, 2 * p))
    for row in (0, p):  # y1 and y1dot
        Omega[row : row + 2, row : row + 2] = [[0.0, -w], [w, 0.0]]
    assert relative_error(H @ A, (L - Omega) @ H) < 1e-8

    roots = np.roots([1.0, paper.KD, paper.KP])
    heading = -(w / ox) * np.sqrt(r * r - ox * ox)
    expected = np.concatenate((np.repeat(roots, 2), roots + 1j * w, roots - 1j * w, [heading, 0.0, 0.0]))
    assert spectrum_distance(np.linalg.eigvals(A), expected) < 1e-6
