"""The closed loop linearised about the shipped circle, against the PD design.

The paper robot under the decoupling law with the PD outer loop (eq. 18,
Kp = 100, Kd = 70, no observer) tracks the circle of ``paper_impact``
(eq. 25: radius r = 2 m at w = 1 rad/s) without error: a relative
equilibrium. Its linearisation (mobman_pin.control.linearisation, on the
analytical derivatives of the reduced dynamics) has the eigenvalues the
design predicts: each root of s^2 + Kd s + Kp twice (the arm's outputs y2,
in the body frame), the same roots shifted by +-i w (the platform output y1,
seen from the turning base), the heading's zero dynamics
-(w / o*_x) sqrt(r^2 - o*_x^2), and two zeros (the wheel angles).

    python examples/linearisation.py
"""

import numpy as np

import mobman_pin as mp
from mobman_pin.control.linearisation import linearise
from mobman_pin.model import paper


def complex_text(z: complex) -> str:
    """A number as 'a' or 'a +- b i', to 6 digits (an imaginary part below 1e-6 is 0)."""
    z = complex(z)
    if abs(z.imag) < 1e-6:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.6g} i"


def main() -> None:
    scenario = mp.load_scenario(mp.shipped_scenario("paper_impact"))
    robot = scenario.robot.load()
    circle = scenario.reference
    t0, w, r = 1.0, circle.angular_rate, circle.radius
    outputs = mp.DecouplingOutputs(robot, np.array(scenario.initial.arm))
    gains = mp.ControllerSettings(kp=paper.KP, kd=paper.KD)
    controller = mp.DecouplingController(robot, circle, outputs=outputs, gains=gains)

    # the steady state on the circle: o* on the reference, its velocity the circle's
    point, velocity, _ = circle(t0)
    ox = outputs.o_star[0]
    phi = float(np.arctan2(velocity[1], velocity[0]) - np.arcsin(ox / r))
    c, s = np.cos(phi), np.sin(phi)
    base = point - np.array([[c, -s], [s, c]]) @ outputs.o_star[:2]
    q0 = robot.configuration(base[0], base[1], phi, np.concatenate(([0.0, 0.0], outputs.theta_star)))
    eta0 = np.linalg.solve(outputs.evaluate(q0, np.zeros(robot.k)).Phi, np.concatenate((velocity, [0.0, 0.0])))

    loop = linearise(robot, controller, t0, q0, eta0)
    roots = np.roots([1.0, paper.KD, paper.KP])
    heading = -(w / ox) * np.sqrt(r * r - ox * ox)
    predicted = {
        "y2 (arm, in B): s^2 + Kd s + Kp = 0": np.repeat(roots, 2),
        "y1 (platform), seen from the turning base: root + i w": roots + 1j * w,
        "y1, root - i w": roots - 1j * w,
        "heading's zero dynamics -(w / o*_x) sqrt(r^2 - o*_x^2)": [heading],
        "wheel angles": [0.0, 0.0],
    }
    left = list(loop.eigenvalues)
    print(f"closed loop on the circle r = {r:g} m, w = {w:g} rad/s at t = {t0:g} s; max |etadot| = {loop.residual:.1e}")
    print("| mode | predicted [1/s] | eigenvalue of A [1/s] | difference |")
    print("|---|---|---|---|")
    worst = 0.0
    for mode, values in predicted.items():
        for value in values:
            i = int(np.argmin(np.abs(np.array(left) - value)))
            found = left.pop(i)
            worst = max(worst, abs(found - value))
            print(f"| {mode} | {complex_text(value)} | {complex_text(found)} | {abs(found - value):.1e} |")
    print(f"largest difference: {worst:.1e} 1/s")


if __name__ == "__main__":
    main()
