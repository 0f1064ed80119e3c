"""Benchmark of the reduced dynamics' analytical derivatives against one
forward-dynamics call, side by side.

    python benchmarks/derivatives.py [--quick]

In one process, for the paper robot and TIAGo (as ``tiago_circle`` loads
it): one forward-dynamics call as the plant makes it
(``robot.state_derivative``), Pinocchio's ``computeRNEADerivatives`` alone
(the floor of the derivatives), one call of
:func:`mobman_pin.model.derivatives.forward_dynamics_derivatives` with its
input checks and without (``check=False``, a solver's hot path), and one
symplectic Euler step with its Jacobians Fx, Fu
(:func:`~mobman_pin.model.derivatives.euler_step_derivatives`, unchecked).
Then, where the compiled core is built, its twin
(:class:`mobman_pin.compiled.bridge.CompiledDerivatives`, cpp/robot.cpp):
its forward dynamics, derivatives and Euler step with Fx, Fu called from
Python (unchecked, the binding's conversions included), and timed in C++
(``_core.Robot.time_derivatives``: no Python in the loop) the compiled
plant's own forward dynamics (``Plant::derivative``, what the compiled loop
calls), ``computeRNEADerivatives`` alone, the derivatives and the Euler
step. Prints two markdown tables, Python and compiled, from one run; writes
nothing. Times are medians over repeats, in [us], the calls taken in turn in
each repeat; the ratios, each to the forward-dynamics call of the same robot
and twin (the compiled ones called from Python to the compiled forward
dynamics called from Python, those in C++ to the plant's), are measured in
the same run, which is what is comparable on a noisy machine.
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import machine  # noqa: E402

import mobman_pin as mp  # noqa: E402
from mobman_pin.compiled import bridge  # noqa: E402
from mobman_pin.model.derivatives import euler_step_derivatives, forward_dynamics_derivatives  # noqa: E402
from mobman_pin.scenario.files import load_scenario, shipped_scenario  # noqa: E402

#: Step of the Euler step [s] (the package's control period).
DT = 1e-3

#: The timed calls, in table order: (key, column heading).
COLUMNS = (
    ("forward", "forward dynamics (`state_derivative`)"),
    ("rnea_derivatives", "`pin.computeRNEADerivatives`"),
    ("derivatives", "derivatives (checked)"),
    ("derivatives_unchecked", "derivatives (`check=False`)"),
    ("euler_step", "Euler step + Fx, Fu"),
)

#: The compiled twin's calls: (key, column heading, the key of its forward-dynamics baseline).
COMPILED_COLUMNS = (
    ("compiled_forward", "forward dynamics, from Python", "compiled_forward"),
    ("compiled_derivatives", "derivatives, from Python", "compiled_forward"),
    ("compiled_euler_step", "Euler step + Fx, Fu, from Python", "compiled_forward"),
    ("cpp_plant", "plant's forward dynamics (`Plant::derivative`), in C++", "cpp_plant"),
    ("cpp_rnea_derivatives", "`computeRNEADerivatives`, in C++", "cpp_plant"),
    ("cpp_derivatives", "derivatives, in C++", "cpp_plant"),
    ("cpp_euler_step", "Euler step + Fx, Fu, in C++", "cpp_plant"),
)

#: The C++ timings (``_core.Robot.time_derivatives``) by their column's key.
IN_CPP = {
    "cpp_plant": "plant_derivative",
    "cpp_rnea_derivatives": "rnea_derivatives",
    "cpp_derivatives": "forward_dynamics_derivatives",
    "cpp_euler_step": "euler_step_derivatives",
}


def robots() -> list[tuple[str, mp.MobileManipulator]]:
    """The paper robot and TIAGo, TIAGo loaded as its shipped scenario loads it."""
    tiago = load_scenario(shipped_scenario("tiago_circle")).robot.load()
    return [("paper robot", mp.MobileManipulator.from_urdf()), ("TIAGo (7-DOF arm)", tiago)]


def time_robot(name: str, robot: mp.MobileManipulator, number: int, repeat: int) -> dict:
    """Median per-call times [us] of the calls of :data:`COLUMNS` at one state."""
    rng = np.random.default_rng(0)
    q = robot.configuration(1.0, 2.0, 0.3, rng.uniform(-1.0, 1.0, robot.k))
    eta, tau = rng.standard_normal(robot.k), rng.standard_normal(robot.k)
    model, data = robot.model, robot.create_data()
    v = robot.S @ eta
    a = robot.S @ robot.state_derivative(q, eta, tau, data)[model.nv :]
    calls = {
        "forward": lambda: robot.state_derivative(q, eta, tau, data),
        "rnea_derivatives": lambda: pin.computeRNEADerivatives(model, data, q, v, a),
        "derivatives": lambda: forward_dynamics_derivatives(robot, q, eta, tau, data=data),
        "derivatives_unchecked": lambda: forward_dynamics_derivatives(robot, q, eta, tau, data=data, check=False),
        "euler_step": lambda: euler_step_derivatives(robot, q, eta, tau, DT, data=data, check=False),
    }
    twin = bridge.derivatives(robot)
    in_cpp = None
    if not isinstance(twin, str):
        calls["compiled_forward"] = lambda: twin.forward_dynamics(q, eta, tau, check=False)
        calls["compiled_derivatives"] = lambda: twin.forward_dynamics_derivatives(q, eta, tau, check=False)
        calls["compiled_euler_step"] = lambda: twin.euler_step_derivatives(q, eta, tau, DT, check=False)

        def in_cpp():
            times = twin.time_calls(q, eta, tau, DT, number)
            return {key: times[name] for key, name in IN_CPP.items()}

    row = {"robot": name, "nv": model.nv, "k": robot.k, "compiled": not isinstance(twin, str)}
    row.update(interleaved(calls, number, repeat, in_cpp))
    if isinstance(twin, str):
        row["compiled_reason"] = twin
    return row


def interleaved(calls: dict, number: int, repeat: int, in_cpp=None) -> dict:
    """Median per-call time [us] of each call, the calls timed in turn in
    every repeat, so that a drifting machine speed affects all alike;
    ``in_cpp`` (times timed in C++, by key) is called once in every repeat too."""
    samples: dict[str, list[float]] = {key: [] for key in calls}
    for fn in calls.values():
        fn()
    for _ in range(repeat):
        for key, fn in calls.items():
            samples[key].append(timeit.timeit(fn, number=number) / number * 1e6)
        if in_cpp is not None:
            for key, value in in_cpp().items():
                samples.setdefault(key, []).append(value)
    return {key: float(np.median(values)) for key, values in samples.items()}


def markdown(rows: list[dict]) -> str:
    head = "| robot | nv | k | " + " | ".join(f"{title} [us]" for _, title in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (3 + len(COLUMNS))]
    for row in rows:
        cells = [f"{row['forward']:.1f}"]
        cells += [f"{row[key]:.1f} ({row[key] / row['forward']:.2f}x)" for key, _ in COLUMNS[1:]]
        lines.append(f"| {row['robot']} | {row['nv']} | {row['k']} | " + " | ".join(cells) + " |")
    lines += ["", "In parentheses: the time over the forward-dynamics call of the same robot."]
    return "\n".join(lines)


def compiled_markdown(rows: list[dict]) -> str:
    """The compiled twin's table, each time over the compiled forward dynamics timed the same way."""
    head = "| robot | nv | k | " + " | ".join(f"{title} [us]" for _, title, _ in COMPILED_COLUMNS) + " |"
    lines = [head, "|" + "---|" * (3 + len(COMPILED_COLUMNS))]
    for row in rows:
        if not row["compiled"]:
            lines.append(
                f"| {row['robot']} | {row['nv']} | {row['k']} | " + " | ".join(["-"] * len(COMPILED_COLUMNS)) + " |"
            )
            continue
        cells = [
            f"{row[key]:.2f}" if key == base else f"{row[key]:.2f} ({row[key] / row[base]:.2f}x)"
            for key, _, base in COMPILED_COLUMNS
        ]
        lines.append(f"| {row['robot']} | {row['nv']} | {row['k']} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "In parentheses: the time over the compiled forward-dynamics call of the same robot, called the same way "
        "(from Python, or in C++).",
    ]
    missing = sorted({row["compiled_reason"] for row in rows if not row["compiled"]})
    lines += [f"No compiled twin: {reason}" for reason in missing]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="few repeats (a smoke test, not a measurement)")
    args = parser.parse_args(argv)
    number, repeat = (200, 3) if args.quick else (5000, 15)
    rows = [time_robot(name, robot, number, repeat) for name, robot in robots()]
    m = machine()
    print(
        f"machine: {m.get('cpu', m['processor'])}, {m['cores']} cores; Pinocchio {m['pinocchio']}, "
        f"numpy {m['numpy']}, Python {m['python']}" + (" (--quick: not a measurement)" if args.quick else "") + "\n"
    )
    print(markdown(rows))
    print("\nThe compiled twin (`mobman_pin.compiled.bridge.CompiledDerivatives`, unchecked):\n")
    print(compiled_markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
