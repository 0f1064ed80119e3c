"""Benchmark of one model-predictive-control update against the decoupling law's sample, side by side.

    python benchmarks/mpc.py [--quick]

In one process, for the paper robot (``paper_impact``) and TIAGo
(``tiago_circle`` at its URDF limits), both with ``controller.allocation =
"mpc"`` at the shipped settings (1 s horizon of 20 nodes, 4 SQP iterations
per update): the state 0.2 s into the scenario's MPC run on the rolling
plant is the start; one update there (:meth:`HorizonProblem.solve`,
warm-started from the solution 50 ms before it, CSQP with the constraints)
is timed again and again from the same previous solution (CSQP's
multipliers are those the previous timed update left: each timed update is
warm in them as in the loop); beside it one
node's ``calc`` and ``calcDiff`` (Python), the 1 kHz guard's call, and the
decoupling law's sample (``DecouplingController.compute``, the Python
controller, PD-DOB) at the same state. Prints a markdown table; writes
nothing. Times are medians over repeats; one core.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import machine  # noqa: E402

import mobman_pin as mp  # noqa: E402
from mobman_pin.scenario.experiment import build  # noqa: E402
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_values  # noqa: E402

#: The robots: (label, shipped scenario, values set on it).
ROBOTS = (
    ("paper robot", "paper_impact", {}),
    ("TIAGo (7-DOF arm), URDF limits", "tiago_circle", {"actuators.limits": "urdf"}),
)

#: The MPC run's time [s] whose state the update starts from (--quick: QUICK_START).
START = 0.2
QUICK_START = 0.02


def median_time(fn, repeat: int) -> float:
    """Median wall time [s] of ``fn()`` over ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def time_robot(label: str, name: str, values: dict, repeat: int, start: float = START) -> dict:
    """The row of one robot: times [ms] of an update from the state at ``start`` [s], a node, the
    guard and the law's sample."""
    base = with_values(load_scenario(shipped_scenario(name)), values)
    scenario = with_values(base, {"controller.allocation": "mpc"})
    setup = build(scenario)
    controller = setup.controller
    mp.simulate(setup.plant, setup.q0, setup.eta0, start, controller, dt_control=scenario.timing.dt_control)
    problem = controller.problem
    previous = copy.deepcopy(problem.last)
    t = start + scenario.timing.dt_control
    q, eta = controller.plan_state(t)[:2]
    x = np.concatenate([q, eta])
    tau = np.array(controller._tau)

    def update():
        problem.last = copy.deepcopy(previous)
        return problem.solve(t, x, tau)

    solution = update()
    update_s = median_time(update, repeat)
    node, data = problem.running[1], problem.running[1].createData()
    u = solution.us[1]
    calc_s = median_time(lambda: node.calc(data, solution.xs[1], u), 20 * repeat)
    diff_s = median_time(lambda: node.calcDiff(data, solution.xs[1], u), 20 * repeat)
    guard_s = median_time(lambda: controller.guard(q, eta, u), 20 * repeat)
    law = build(base).controller
    law_s = median_time(lambda: law.compute(t, q, eta), 20 * repeat)
    return {
        "robot": label,
        "nodes": problem.N,
        "update_ms": 1e3 * update_s,
        "iterations": solution.iterations,
        "kkt": solution.kkt,
        "calc_us": 1e6 * calc_s,
        "calcdiff_us": 1e6 * diff_s,
        "guard_us": 1e6 * guard_s,
        "law_us": 1e6 * law_s,
    }


def markdown(rows: list[dict]) -> str:
    head = (
        "| robot | nodes | one MPC update [ms] (SQP iterations) | KKT residual after it | node calc [us] | "
        "node calcDiff [us] | guard, one sample [us] | decoupling law (PD-DOB), one sample [us] | "
        "update / law sample |"
    )
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lines.append(
            f"| {r['robot']} | {r['nodes']} | {r['update_ms']:.1f} ({r['iterations']}) | {r['kkt']:.3g} | "
            f"{r['calc_us']:.0f} | {r['calcdiff_us']:.0f} | {r['guard_us']:.0f} | {r['law_us']:.0f} | "
            f"{1e3 * r['update_ms'] / r['law_us']:.0f}x |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--quick", action="store_true", help="few repeats, from an earlier state (a smoke test, not a measurement)"
    )
    args = parser.parse_args(argv)
    repeat, start = (2, QUICK_START) if args.quick else (15, START)
    rows = [time_robot(label, name, values, repeat, start) for label, name, values in ROBOTS]
    m = machine()
    print(
        f"machine: {m.get('cpu', m['processor'])}, {m['cores']} cores; Pinocchio {m['pinocchio']}, "
        f"numpy {m['numpy']}, Python {m['python']}" + (" (--quick: not a measurement)" if args.quick else "") + "\n"
    )
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
