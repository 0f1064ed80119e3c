"""The physics checks behind the test suite, printed as numbers.

    python examples/verification.py

Needs sympy (the test extra) for the independent Lagrangian model.
"""

import numpy as np

import mobman_pin as mp
from mobman_pin.sim.plant import simulate
from mobman_pin.sim.verification import (
    convergence_orders,
    kkt_forward_dynamics,
    lagrangian_reduced_model,
    lateral_slip,
    power_balance,
    rolling_residual,
)

robot = mp.MobileManipulator.from_urdf()
tiago = mp.MobileManipulator.from_urdf(
    mp.tiago_urdf(),
    wheels=("wheel_right_joint", "wheel_left_joint"),
    arm=[f"arm_{i}_joint" for i in range(1, 8)],
    end_effector="arm_tool_link",
)
rng = np.random.default_rng(0)

reference = lagrangian_reduced_model()
dM = dC = 0.0
for _ in range(200):
    q7 = np.concatenate([rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi, 5)])
    eta = 3.0 * rng.standard_normal(4)
    M_ref, C_ref = reference(q7, eta)
    rd = robot.reduced_dynamics(robot.configuration(*q7[:3], q7[3:]), eta)
    dM, dC = max(dM, np.abs(rd.M - M_ref).max()), max(dC, np.abs(rd.C - C_ref).max())
print(f"sympy Lagrangian vs Pinocchio, 200 random states: max |dM~| = {dM:.1e}, max |dC~| = {dC:.1e}")

for name, r in (("paper robot", robot), ("TIAGo", tiago)):
    worst = 0.0
    for _ in range(100):
        q = r.configuration(*rng.uniform(-3, 3, 3), rng.uniform(-np.pi, np.pi, r.k))
        eta, tau, d = rng.standard_normal((3, r.k))
        a_kkt, _ = kkt_forward_dynamics(r, q, eta, tau, d)
        worst = max(worst, np.abs(a_kkt - r.S @ r.forward_dynamics(q, eta, tau, d)).max() / max(1, np.abs(a_kkt).max()))
    print(
        f"{name}: reduced forward dynamics vs Pinocchio KKT (contact-point constraints), 100 states: "
        f"max relative difference {worst:.1e}"
    )

q0 = robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, -np.pi / 4, np.pi / 4])
free = simulate(robot, q0, np.array([3.0, 1.0, 0.5, -1.0]), 10.0, lambda t, q, e: np.zeros(4), dt_control=1e-3)
T = np.array([robot.kinetic_energy(q, e) for q, e in zip(free.q, free.eta)])
print(f"free motion, 10 s at h = 1 ms: kinetic energy relative drift {np.abs(T - T[0]).max() / T[0]:.1e}")
slip, forward = lateral_slip(robot, free)
print(
    f"same run: max lateral velocity of P0 from differences of the recorded poses {slip.max():.1e} m/s "
    f"(forward speed up to {forward.max():.2f} m/s)"
)
print(
    f"same run: wheel contact points' velocity from Pinocchio's Jacobians, |J_c S eta|, "
    f"max {np.abs(rolling_residual(robot, free)).max():.1e} m/s"
)
for name, r in (("paper robot", robot), ("TIAGo", tiago)):
    mismatch, work = power_balance(r)
    print(f"{name}: power balance, 2 s of sinusoidal torques: |(T + V) change - work| = {mismatch / work:.1e} relative")
print("RKMK4 measured orders (h = 5, 2.5, 1.25 ms): " + ", ".join(f"{o:.2f}" for o in convergence_orders(robot)))

import mobman_pin.model.integrators as integrators  # noqa: E402  (the RKMK4 ablation below patches it)

integrators.se2_pull_back = lambda step, v: v
print("without the SE(2) pull-back: " + ", ".join(f"{o:.2f}" for o in convergence_orders(robot)))
