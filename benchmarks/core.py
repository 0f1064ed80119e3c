"""Benchmark of the compiled core against the Python loop, side by side.

    python benchmarks/core.py [--quick]

In one process: the closed-loop step (controller at 1 kHz, RKMK4 plant step,
recording) of the compiled core and of the Python loop on the paper's impact
scenario, the summed cost of the Pinocchio calls one compiled step makes
(timed in C++, :meth:`mobman_pin._core.Robot.time_calls`), the paper's 20 s
scenario end to end, TIAGo's compiled step, what calling a Python
policy back costs the compiled plant per sample (:func:`callback_overhead`),
and what the compiled controller costs the Python loop per sample as its
policy against the Python controller (:func:`policy_cost`), and the torque
QP's solve time per saturated sample in both twins (:func:`qp_solve_time`).
Prints a markdown table
and writes benchmarks/results/core.json (--quick: benchmarks/results/quick/).
Times are medians over repeats; compare the ratios, measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from run import RESULTS, machine  # noqa: E402

from mobman_pin.compiled import bridge as core  # noqa: E402
from mobman_pin.results.result import write_json  # noqa: E402
from mobman_pin.scenario.experiment import (  # noqa: E402
    build,
    versions,
    warm_start,  # noqa: E402
)
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_overrides  # noqa: E402
from mobman_pin.sim.compiled_policy import compiled_policy  # noqa: E402
from mobman_pin.sim.plant import simulate  # noqa: E402

#: Pinocchio calls per closed-loop step with the momentum observer: the
#: plant's four RKMK4 stages and the controller's M~ and C~ (CRBA + RNEA),
#: the outputs' kinematics with the observer's drift, the recorder's end
#: effector, four integrations.
CALLS_PER_STEP = {"mass_and_bias": 5, "end_effector_motion_and_drift": 1, "end_effector_position": 1, "integrate": 4}


def one_run(scenario, backend: str) -> tuple[float, float]:
    """(us per closed-loop step inside simulate, s for the simulate call) of one run."""
    setup = build(scenario)
    start = time.perf_counter()
    result = simulate(
        setup.plant,
        setup.q0,
        setup.eta0,
        scenario.timing.duration,
        setup.controller,
        disturbance=setup.disturbance,
        dt_control=scenario.timing.dt_control,
        backend=backend,
    )
    wall = time.perf_counter() - start
    assert result.backend == backend and not result.partial
    return wall / (len(result) - 1) * 1e6, wall


def interleaved(runs: dict, repeat: int) -> dict:
    """Median (us per step, s per call) of each named (scenario, backend),
    the runs taken in turn, so that a drifting machine speed affects all alike."""
    samples = {name: [] for name in runs}
    for _ in range(repeat):
        for name, (scenario, backend) in runs.items():
            samples[name].append(one_run(scenario, backend))
    return {name: tuple(float(np.median([s[i] for s in values])) for i in (0, 1)) for name, values in samples.items()}


def pinocchio_floor(scenario) -> tuple[float, dict]:
    """Summed C++ cost [us] of the Pinocchio calls of one step, and each call's."""
    setup = build(scenario)
    robot = core.robot(setup.plant)
    v = setup.plant.S @ np.linspace(1.0, 2.0, setup.plant.k)
    calls = robot.time_calls(setup.q0, v, 20000)
    return sum(CALLS_PER_STEP[name] * calls[name] for name in CALLS_PER_STEP), calls


def callback_overhead(scenario, repeat: int) -> dict:
    """What calling a Python policy back costs the compiled plant per sample
    beyond the policy's own time [us]: a trivial policy (it returns a
    preallocated zero array) on the compiled plant, with one and with two
    plant steps per period, gives a sample's cost without its plant steps
    (2 T1 - T2: the call back, its conversions, the sample's record); the
    same number of bare calls of the policy from Python is its own time.
    Medians over ``repeat`` interleaved runs."""
    setup = build(scenario)
    zero = np.zeros(setup.plant.k)

    def trivial(t, q, eta):
        return zero

    dt = scenario.timing.dt_control

    def per_sample(dt_plant: float) -> tuple[float, int]:
        start = time.perf_counter()
        result = simulate(
            setup.plant, setup.q0, setup.eta0, scenario.timing.duration, trivial, dt_control=dt, dt_plant=dt_plant
        )
        wall = time.perf_counter() - start
        assert result.backend == "compiled" and result.backend_reason.startswith("compiled plant, Python policy")
        return wall / len(result) * 1e6, len(result)

    one, two, bare = [], [], []
    for _ in range(repeat):
        t1, n = per_sample(dt)
        one.append(t1)
        two.append(per_sample(dt / 2)[0])
        q, eta = setup.q0, setup.eta0
        start = time.perf_counter()
        for i in range(n):
            trivial(i * dt, q, eta)
        bare.append((time.perf_counter() - start) / n * 1e6)
    t1, t2, own = (float(np.median(x)) for x in (one, two, bare))
    sample = 2 * t1 - t2
    return {
        "sample_us": t1,
        "plant_step_us": t2 - t1,
        "without_plant_us": sample,
        "policy_us": own,
        "overhead_us": sample - own,
    }


class Timed:
    """A policy timed in the loop: the wall time [s] of its calls and of
    its observe_applied, summed."""

    def __init__(self, policy):
        self.policy, self.seconds, self.calls = policy, 0.0, 0

    def reset(self) -> None:
        self.policy.reset()

    def __call__(self, t, q, eta):
        start = time.perf_counter()
        step = self.policy(t, q, eta)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return step

    def observe_applied(self, tau) -> None:
        start = time.perf_counter()
        self.policy.observe_applied(tau)
        self.seconds += time.perf_counter() - start


def policy_cost(scenario, repeat: int) -> dict:
    """The cost per control sample [us] of the decoupling controller as the
    policy of the Python loop (simulate, backend="python"): the Python
    controller, and its compiled twin (``compiled_policy``, its state
    handed back every sample, and with sync off), each call and its
    observe_applied timed in the loop, and the loop's whole step under
    each. Medians over ``repeat`` interleaved runs."""
    setup = build(scenario)
    policies = {
        "python": setup.controller,
        "compiled": compiled_policy(setup.controller),
        "compiled_unsynced": compiled_policy(setup.controller, sync=False),
    }
    own: dict[str, list] = {name: [] for name in policies}
    step: dict[str, list] = {name: [] for name in policies}
    for _ in range(repeat):
        for name, policy in policies.items():
            timed = Timed(policy)
            start = time.perf_counter()
            result = simulate(
                setup.plant,
                setup.q0,
                setup.eta0,
                scenario.timing.duration,
                timed,
                disturbance=setup.disturbance,
                dt_control=scenario.timing.dt_control,
                backend="python",
            )
            wall = time.perf_counter() - start
            assert result.backend == "python" and not result.partial
            own[name].append(timed.seconds / timed.calls * 1e6)
            step[name].append(wall / len(result) * 1e6)
    out = {f"{name}_us": float(np.median(own[name])) for name in policies}
    out.update({f"{name}_loop_step_us": float(np.median(step[name])) for name in policies})
    out["speedup"] = out["python_us"] / out["compiled_us"]
    return out


def qp_solve_time(scenario, repeat: int, theta_star=None) -> dict:
    """The torque QP's solve time per saturated sample [us]: the Python
    loop runs ``scenario`` (controller.allocation = "qp"; ``theta_star`` for
    :func:`build`) once, recording the inputs of every sample at which the
    law's torque left the bounds; each twin then solves that sequence in
    order, warm-started as in the run (and the compiled one cold too: no
    active-set warm start, proxsuite from its equality-constrained guess),
    the compiled one timed in C++ over the whole sequence. Medians over
    ``repeat`` passes."""
    from mobman_pin.control.torque_qp import TorqueQP

    calls: list = []
    solve = TorqueQP.solve

    def spy(qp, *args):
        calls.append(args)
        return solve(qp, *args)

    setup = build(scenario, theta_star=theta_star)
    TorqueQP.solve = spy
    try:
        simulate(
            setup.plant,
            setup.q0,
            setup.eta0,
            scenario.timing.duration,
            setup.controller,
            disturbance=setup.disturbance,
            dt_control=scenario.timing.dt_control,
            actuators=scenario.actuators,
            backend="python",
        )
    finally:
        TorqueQP.solve = solve
    qp = setup.controller.qp
    assert qp is not None and calls, "the scenario never saturates"
    k = qp.k
    inputs = [(*args[:6], np.zeros(k) if args[6] is None else args[6], args[7]) for args in calls]
    times: dict[str, list] = {"python": [], "compiled": [], "compiled_cold": []}
    iterations = 0
    for _ in range(repeat):
        python = TorqueQP(qp.tau_min, qp.tau_max, qp.p, qp.weights, qp.redundant)
        start = time.perf_counter()
        for args in calls:
            solve(python, *args)
        times["python"].append((time.perf_counter() - start) / len(calls) * 1e6)
        for name, warm in (("compiled", True), ("compiled_cold", False)):
            twin = core.torque_qp({**qp.core_settings(), "warm_start": warm})
            seconds, solver_iterations = twin.time_solves(inputs)  # timed in C++, the inputs converted first
            iterations += solver_iterations if warm else 0
            times[name].append(seconds / len(inputs) * 1e6)
    result = {f"{name}_us": float(np.median(values)) for name, values in times.items()}
    result.update(samples=len(calls), mean_iterations=iterations / (repeat * len(calls)))
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run (writes benchmarks/results/quick/)")
    args = parser.parse_args(argv)
    if not core.available():
        print(f"benchmarks/core.py: the compiled core is not usable: {core.status()}", file=sys.stderr)
        return 1
    repeat = 1 if args.quick else 5
    paper = load_scenario(shipped_scenario("paper_impact"), ["duration=2" if args.quick else "duration=20"])
    paper_short = with_overrides(paper, ["duration=2"])
    tiago = load_scenario(shipped_scenario("tiago_circle"), ["duration=2" if args.quick else "duration=10"])

    medians = interleaved(
        {"compiled": (paper, "compiled"), "python": (paper_short, "python"), "tiago": (tiago, "compiled")}, repeat
    )
    (compiled_us, paper_wall), (python_us, _), (tiago_us, _) = (medians[n] for n in ("compiled", "python", "tiago"))
    callback = callback_overhead(paper_short, 3 if args.quick else 9)
    quick_policy = with_overrides(paper_short, ["duration=0.5" if args.quick else "duration=1"])
    policy = policy_cost(quick_policy, 1 if args.quick else 5)
    tiago_policy = policy_cost(
        with_overrides(tiago, ["duration=0.5" if args.quick else "duration=1"]), 1 if args.quick else 3
    )
    qp_paper = qp_solve_time(
        load_scenario(
            shipped_scenario("physical_impact"),
            ["duration=3" if args.quick else "duration=20", 'controller.allocation="qp"'],
        ),
        1 if args.quick else 5,
    )
    # TIAGo from its state at t = 10 s: the start's transient is beyond the QP (docs/design.md, section 17)
    tiago_limited = with_overrides(tiago, ["duration=11" if args.quick else "duration=13", 'actuators.limits="urdf"'])
    tiago_warm, tiago_theta = warm_start(tiago_limited, tiago_limited.robot.load(), 10.0)
    qp_tiago = qp_solve_time(
        with_overrides(tiago_warm, ['controller.allocation="qp"']), 1 if args.quick else 5, tiago_theta
    )
    floor_us, calls = pinocchio_floor(paper)
    tiago_floor_us, _ = pinocchio_floor(tiago)
    rows = [
        ("compiled closed-loop step, paper robot", f"{compiled_us:.2f} us", "1"),
        ("Python closed-loop step, paper robot", f"{python_us:.1f} us", f"{python_us / compiled_us:.1f}x the compiled"),
        (
            "its Pinocchio calls in C++ (sum per step)",
            f"{floor_us:.2f} us",
            f"{floor_us / compiled_us:.2f} of the compiled step",
        ),
        ("compiled closed-loop step, TIAGo", f"{tiago_us:.2f} us", f"{tiago_us / compiled_us:.2f}x the paper robot's"),
        (
            "TIAGo's Pinocchio calls in C++ (sum per step)",
            f"{tiago_floor_us:.2f} us",
            f"{tiago_floor_us / tiago_us:.2f} of its compiled step",
        ),
        (
            "a trivial Python policy on the compiled plant: per sample beyond the policy's own time",
            f"{callback['overhead_us']:.2f} us",
            f"{callback['overhead_us'] / compiled_us:.2f} of the compiled step",
        ),
        (
            "the Python controller as the Python loop's policy, per sample, paper robot",
            f"{policy['python_us']:.1f} us",
            f"{policy['python_loop_step_us']:.1f} us the loop's step",
        ),
        (
            "its compiled twin (compiled_policy) there, state handed back every sample",
            f"{policy['compiled_us']:.2f} us",
            f"{policy['speedup']:.1f}x faster; {policy['compiled_loop_step_us']:.1f} us the loop's step",
        ),
        (
            "its compiled twin with sync=False",
            f"{policy['compiled_unsynced_us']:.2f} us",
            f"{policy['python_us'] / policy['compiled_unsynced_us']:.1f}x faster",
        ),
        (
            "the same on TIAGo: Python controller, compiled twin",
            f"{tiago_policy['python_us']:.1f} us, {tiago_policy['compiled_us']:.2f} us",
            f"{tiago_policy['speedup']:.1f}x faster",
        ),
        (
            f"torque QP, per saturated sample, paper robot (physical_impact, {qp_paper['samples']} samples): "
            "compiled warm, cold; Python",
            f"{qp_paper['compiled_us']:.1f} us, {qp_paper['compiled_cold_us']:.1f} us; {qp_paper['python_us']:.0f} us",
            f"{qp_paper['python_us'] / qp_paper['compiled_us']:.1f}x faster; "
            f"{qp_paper['mean_iterations']:.1f} iterations",
        ),
        (
            f"torque QP, per saturated sample, TIAGo (tiago_circle, URDF limits, from t = 10 s, "
            f"{qp_tiago['samples']} samples)",
            f"{qp_tiago['compiled_us']:.1f} us, {qp_tiago['compiled_cold_us']:.1f} us; {qp_tiago['python_us']:.0f} us",
            f"{qp_tiago['python_us'] / qp_tiago['compiled_us']:.1f}x faster; "
            f"{qp_tiago['mean_iterations']:.1f} iterations",
        ),
        (
            f"paper scenario end to end, {paper.timing.duration:g} s simulated (simulate call)",
            f"{paper_wall * 1e3:.0f} ms",
            f"{paper.timing.duration / paper_wall:.0f}x real time",
        ),
    ]
    m = machine()
    print(
        f"machine: {m.get('cpu', m['processor'])}, {m['cores']} cores; Pinocchio {m['pinocchio']}, "
        f"numpy {m['numpy']}; medians of {repeat} runs{' (quick: not a measurement)' if args.quick else ''}\n"
    )
    print("| compiled core | time | ratio |\n|---|---:|---:|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print(
        "\nPinocchio calls of one step (us each, C++): "
        + ", ".join(f"{CALLS_PER_STEP[n]} x {n} {calls[n]:.3f}" for n in CALLS_PER_STEP)
    )
    out = RESULTS / "quick" if args.quick else RESULTS
    out.mkdir(parents=True, exist_ok=True)
    write_json(
        out / "core.json",
        {
            "machine": m,
            "versions": versions(),
            "compiled_step_us": compiled_us,
            "python_step_us": python_us,
            "speedup": python_us / compiled_us,
            "pinocchio_floor_us": floor_us,
            "pinocchio_calls_us": calls,
            "tiago_step_us": tiago_us,
            "tiago_floor_us": tiago_floor_us,
            "tiago_over_paper": tiago_us / compiled_us,
            "callback": callback,
            "policy": policy,
            "tiago_policy": tiago_policy,
            "qp_paper": qp_paper,
            "qp_tiago": qp_tiago,
            "paper_end_to_end_s": paper_wall,
            "paper_duration_s": paper.timing.duration,
        },
    )
    print(f"\nwritten: {out / 'core.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
