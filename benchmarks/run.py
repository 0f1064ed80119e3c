"""Benchmarks: the control loop against the cost of its Pinocchio calls.

    python benchmarks/run.py [--quick] [--out DIR]

A full run writes benchmarks/results/ (the committed tables); --quick (a
smoke run, not a measurement) writes benchmarks/results/quick/, which git
ignores, and refuses to write over the committed tables.

Times, in one process and side by side: Pinocchio's own calls (the floor),
the package's reduced dynamics, controller step, plant step and closed-loop
step, the same for a plain implementation (benchmarks/plain_reference.py)
and for Pinocchio's KKT constrained dynamics used as the plant, the paper's
20 s scenario end to end, and the scaling with planar arms of 2-16 links and
TIAGo. Prints a markdown table; writes benchmark.json and scaling.png.
Medians over repeats, with the interquartile range; ratios are measured in
the same run, which is what is comparable on a noisy machine.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))

from plain_reference import PlainController, PlainPlant  # noqa: E402
from planar_arms import load_planar_arm  # noqa: E402

import mobman_pin as mp  # noqa: E402
from mobman_pin.model.integrators import rkmk4_step  # noqa: E402
from mobman_pin.results.result import atomic_write, write_json  # noqa: E402
from mobman_pin.scenario.experiment import build, run, versions  # noqa: E402
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_overrides  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
DT = 1e-3
CLOSED_LOOP = "closed-loop step (controller at 1 kHz + plant step)"
SIMULATOR_LOOP = "closed-loop step inside mobman_pin.simulate (recording included)"


def measure(fn, number: int, repeat: int) -> dict:
    """Per-call time of fn in [us]: median and interquartile range over repeats."""
    fn()
    samples = np.array(timeit.Timer(fn).repeat(repeat=repeat, number=number)) / number * 1e6
    return {
        "median_us": float(np.median(samples)),
        "p25_us": float(np.percentile(samples, 25)),
        "p75_us": float(np.percentile(samples, 75)),
        "repeats": repeat,
        "number": number,
    }


def machine() -> dict:
    info = versions()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    info["cores"] = os.cpu_count()
    info["platform"] = platform.platform()
    return info


def kkt_state_derivative(robot):
    """Pinocchio's constrained forward dynamics (computeAllTerms + KKT) as the plant."""
    model, data = robot.model, robot.model.createData()
    generalized = np.zeros(model.nv)
    drift = np.zeros(3)

    def f(q, eta, torque, _plant_data=None):  # the plant's own data is not used: KKT has its own
        v = robot.S @ eta
        generalized[robot.eta_velocity_indices] = torque
        a = pin.forwardDynamics(model, data, q, v, generalized, robot.A, drift)
        return np.concatenate((v, a[robot.eta_velocity_indices]))

    return f


def closed_loop(controller, plant_step, q, eta, steps, record):
    """The simulator's loop without the simulator: control, hold, integrate, record."""
    t = 0.0
    for i in range(steps):
        tau = controller(t, q, eta)
        record(i, q, eta, tau)
        q, eta = plant_step(q, eta, tau)
        t += DT
    return q, eta


def paper_benchmarks(quick: bool) -> tuple[list, dict]:
    n, r = (200, 5) if quick else (2000, 15)
    scenario = load_scenario(shipped_scenario("paper_impact"), ["duration=20"])
    setup = build(scenario)
    plant, nominal, controller = setup.plant, setup.nominal, setup.controller
    warm = mp.simulate(plant, setup.q0, setup.eta0, 2.0, controller, dt_control=DT, backend="python")
    q, eta = warm.q[-1].copy(), warm.eta[-1].copy()
    tau = warm.tau[-1].copy()
    m, d = plant.model, plant.model.createData()
    v = plant.S @ eta
    generalized = np.zeros(m.nv)
    generalized[plant.eta_velocity_indices] = tau
    zero_a, drift = np.zeros(m.nv), np.zeros(3)
    ee = plant.end_effector_id
    pin.crba(m, d, q)
    pin.nonLinearEffects(m, d, q, v)
    pin.forwardKinematics(m, d, q, v, zero_a)
    pin.computeJointJacobians(m, d)

    floor = {
        "crba": measure(lambda: pin.crba(m, d, q), n * 10, r),
        "nonLinearEffects": measure(lambda: pin.nonLinearEffects(m, d, q, v), n * 10, r),
        "forwardDynamics (KKT on M, nle)": measure(
            lambda: pin.forwardDynamics(m, d, generalized, plant.A, drift), n * 10, r
        ),
        "integrate": measure(lambda: pin.integrate(m, q, v), n * 10, r),
        "forwardKinematics (q, v, a)": measure(lambda: pin.forwardKinematics(m, d, q, v, zero_a), n * 10, r),
        "computeJointJacobians": measure(lambda: pin.computeJointJacobians(m, d), n * 10, r),
        "updateFramePlacement": measure(lambda: pin.updateFramePlacement(m, d, ee), n * 10, r),
        "getFrameJacobian": measure(lambda: pin.getFrameJacobian(m, d, ee, LWA), n * 10, r),
        "getFrameVelocity": measure(lambda: pin.getFrameVelocity(m, d, ee, LWA), n * 10, r),
        "getFrameClassicalAcceleration": measure(lambda: pin.getFrameClassicalAcceleration(m, d, ee, LWA), n * 10, r),
        "computeCoriolisMatrix": measure(lambda: pin.computeCoriolisMatrix(m, d, q, v), n * 10, r),
        "computeGeneralizedGravity": measure(lambda: pin.computeGeneralizedGravity(m, d, q), n * 10, r),
        "framesForwardKinematics": measure(lambda: pin.framesForwardKinematics(m, d, q), n * 10, r),
        "forwardDynamics (computeAllTerms + KKT)": measure(
            lambda: pin.forwardDynamics(m, d, q, v, generalized, plant.A, drift), n * 10, r
        ),
    }
    f = {k: floor[k]["median_us"] for k in floor}
    # the Pinocchio calls one closed-loop step makes, with their counts
    calls = {
        "plant (RKMK4, 4 stages)": 4 * (f["crba"] + f["nonLinearEffects"] + f["forwardDynamics (KKT on M, nle)"])
        + 4 * f["integrate"],
        "controller": f["forwardKinematics (q, v, a)"]
        + f["computeJointJacobians"]
        + f["updateFramePlacement"]
        + f["getFrameJacobian"]
        + f["getFrameVelocity"]
        + f["getFrameClassicalAcceleration"]
        + f["crba"]
        + f["nonLinearEffects"]
        + f["computeCoriolisMatrix"]
        + f["computeGeneralizedGravity"],
        "recording": f["framesForwardKinematics"],
    }
    floor_step = sum(calls.values())

    # the package
    dynamics = plant.state_derivative

    def package_plant(q_, eta_, tau_):
        def f_(t, qq, ee_):
            return dynamics(qq, ee_, tau_)

        return rkmk4_step(m, f_, 0.0, q_, eta_, DT)

    kkt = kkt_state_derivative(plant)

    def kkt_plant(q_, eta_, tau_):
        return rkmk4_step(m, lambda t, qq, ee_: kkt(qq, ee_, tau_), 0.0, q_, eta_, DT)

    # the plain reference, checked to compute the same thing first
    o = controller.outputs
    plain_plant = PlainPlant(plant)
    plain_controller = PlainController(
        nominal, controller.reference, o.theta_star, o.o_star, controller.observer.gains, DT
    )
    check = _agreement(setup, plain_plant, plain_controller, package_plant)

    record_q = np.zeros((n + 1, m.nq))
    record_data = plant.create_data()

    def record(i, q_, eta_, tau_):  # what the simulator stores per sample
        record_q[i] = q_
        plant.end_effector_position(q_, record_data)

    kkt_robot = plant.with_model(plant.model)
    kkt_robot.state_derivative = kkt  # the same simulator loop, Pinocchio's KKT as the plant

    def minimal_loop(policy, step, reset):
        def loop():
            reset()
            closed_loop(policy, step, q, eta, n, record)

        return loop

    package_policy = lambda *x: controller.compute(*x).tau  # noqa: E731
    groups = {  # quantity -> {implementation: (fn, calls per timing)}; timed interleaved
        "reduced dynamics M~, C~ (public, checked)": {
            "package": (lambda: plant.reduced_dynamics(q, eta), n),
            "plain": (lambda: plain_plant.reduced(q, eta), n),
        },
        "forward reduced dynamics": {
            "package": (lambda: plant.state_derivative(q, eta, tau), n),
            "plain": (lambda: plain_plant.forward_dynamics(q, eta, tau), n),
            "kkt": (lambda: kkt(q, eta, tau), n),
        },
        "outputs y, Phi, Phidot eta": {"package": (lambda: o.evaluate(q, eta), n)},
        "controller step (outputs, decoupling, torque, observer)": {
            "package": (lambda: controller.compute(1.0, q, eta), n),
            "plain": (lambda: plain_controller.compute(1.0, q, eta), n),
        },
        "plant step (RKMK4, 1 ms)": {
            "package": (lambda: package_plant(q, eta, tau), n),
            "plain": (lambda: plain_plant.step(q, eta, tau, DT), n),
            "kkt": (lambda: kkt_plant(q, eta, tau), n),
        },
        CLOSED_LOOP: {
            "package": (minimal_loop(package_policy, package_plant, controller.reset), 1),
            "plain": (
                minimal_loop(
                    plain_controller.compute, lambda a, b, c: plain_plant.step(a, b, c, DT), plain_controller.reset
                ),
                1,
            ),
            "kkt": (minimal_loop(package_policy, kkt_plant, controller.reset), 1),
        },
        SIMULATOR_LOOP: {
            "package": (
                lambda: (
                    controller.reset(),
                    mp.simulate(plant, q, eta, n * DT, controller, backend="python"),
                ),
                1,
            ),
            "kkt": (
                lambda: (
                    controller.reset(),
                    mp.simulate(kkt_robot, q, eta, n * DT, controller, backend="python"),
                ),
                1,
            ),
        },
    }
    cells = {}
    for name, fns in groups.items():
        cells[name] = interleaved(fns, r, steps_per_call=n)
        controller.reset()
        plain_controller.reset()
    controller.reset()
    plain_controller.reset()
    scenario_rows = _scenario_runs(scenario, setup, plain_plant, plain_controller, quick)
    table = [
        {
            "quantity": name,
            "package_us": cell["package"]["median_us"],
            "package_iqr_us": [cell["package"]["p25_us"], cell["package"]["p75_us"]],
            "plain_us": cell.get("plain", {}).get("median_us"),
            "plain_over_package": cell.get("plain", {}).get("ratio_to_package"),
            "kkt_plant_us": cell.get("kkt", {}).get("median_us"),
            "kkt_over_package": cell.get("kkt", {}).get("ratio_to_package"),
        }
        for name, cell in cells.items()
    ]
    summary = {
        "floor_us": {k: v["median_us"] for k, v in floor.items()},
        "floor_closed_loop_step_us": floor_step,
        "floor_breakdown_us": calls,
        "rows": table,
        "scenario_20s": scenario_rows,
        "agreement_with_plain": check,
        "ratios": {
            "closed_loop / floor": cells[CLOSED_LOOP]["package"]["median_us"] / floor_step,
            "simulator loop / floor": cells[SIMULATOR_LOOP]["package"]["median_us"] / floor_step,
            "plain / package, closed loop": cells[CLOSED_LOOP]["plain"]["ratio_to_package"],
            "kkt plant / package plant": cells["plant step (RKMK4, 1 ms)"]["kkt"]["ratio_to_package"],
        },
    }
    return table, summary


def interleaved(fns: dict, repeat: int, steps_per_call: int) -> dict:
    """Time several implementations of one quantity in turn, ``repeat`` times.

    Each entry of ``fns`` is (function, calls per timing); a function timed
    with 1 call is a loop of ``steps_per_call`` steps. Returns per-step
    medians and quartiles in [us] and, for each implementation, the median of
    its per-repeat ratio to the package's time: alternating the
    implementations keeps a drifting machine speed out of the ratios.
    """
    samples = {name: [] for name in fns}
    for fn, _ in fns.values():
        fn()
    for _ in range(repeat):
        for name, (fn, number) in fns.items():
            per_step = number if number > 1 else steps_per_call
            samples[name].append(timeit.Timer(fn).timeit(number) / per_step * 1e6)
    out = {}
    for name, values in samples.items():
        values = np.array(values)
        out[name] = {
            "median_us": float(np.median(values)),
            "p25_us": float(np.percentile(values, 25)),
            "p75_us": float(np.percentile(values, 75)),
            "ratio_to_package": float(np.median(values / np.array(samples["package"]))),
        }
    return out


def _agreement(setup, plain_plant, plain_controller, package_plant, steps=300):
    """Max difference of torques and states between plain and package over steps."""
    q1 = q2 = setup.q0
    e1 = e2 = setup.eta0
    setup.controller.reset()
    worst_tau = worst_state = 0.0
    for i in range(steps):
        t1 = setup.controller.compute(i * DT, q1, e1)
        t2 = plain_controller.compute(i * DT, q2, e2)
        worst_tau = max(worst_tau, float(np.abs(t1.tau - t2).max()))
        q1, e1 = package_plant(q1, e1, t1.tau)
        q2, e2 = plain_plant.step(q2, e2, t2, DT)
        worst_state = max(worst_state, float(np.abs(q1 - q2).max()), float(np.abs(e1 - e2).max()))
    if worst_tau > 1e-6 or worst_state > 1e-9:
        raise SystemExit(f"plain and package disagree: tau {worst_tau:.3g}, state {worst_state:.3g}")
    return {"steps": steps, "max_abs_tau_difference_Nm": worst_tau, "max_abs_state_difference": worst_state}


def _scenario_runs(scenario, setup, plain_plant, plain_controller, quick):
    duration = 2.0 if quick else 20.0
    scenario = with_overrides(scenario, [f"duration={duration}", "metrics_start=0.0"])
    start = time.perf_counter()
    run(scenario, setup.nominal, backend="python")
    package_wall = time.perf_counter() - start

    steps = int(round(duration / DT))
    q, eta = setup.q0, setup.eta0
    plain_controller.reset()
    recorder_data = setup.plant.create_data()
    start = time.perf_counter()
    for i in range(steps + 1):
        tau = plain_controller.compute(i * DT, q, eta)
        setup.plant.end_effector_position(q, recorder_data)
        if i < steps:
            q, eta = plain_plant.step(q, eta, tau, DT)
    plain_wall = time.perf_counter() - start
    return {
        "duration_s": duration,
        "package_wall_s": package_wall,
        "package_real_time_factor": duration / package_wall,
        "plain_wall_s": plain_wall,
        "plain_real_time_factor": duration / plain_wall,
    }


def scaling(quick: bool, folder: Path) -> list[dict]:
    n, r = (100, 3) if quick else (1000, 9)
    robots = [(f"planar arm, {k} links", load_planar_arm(k, folder)) for k in (2, 4, 8, 16)]
    robots.append(
        (
            "TIAGo (7-DOF arm, 39 joints locked)",
            mp.MobileManipulator.from_urdf(
                mp.tiago_urdf(),
                wheels=("wheel_right_joint", "wheel_left_joint"),
                arm=[f"arm_{i}_joint" for i in range(1, 8)],
                end_effector="arm_tool_link",
            ),
        )
    )
    rows = []
    for name, robot in robots:
        rng = np.random.default_rng(0)
        q = robot.configuration(1.0, 2.0, 0.3, rng.uniform(-1, 1, robot.k))
        eta, tau = rng.standard_normal(robot.k), rng.standard_normal(robot.k)
        plain = PlainPlant(robot)

        def step():
            return rkmk4_step(robot.model, lambda t, qq, ee: robot.state_derivative(qq, ee, tau), 0.0, q, eta, DT)

        rows.append(
            {
                "robot": name,
                "nv": robot.model.nv,
                "k": robot.k,
                "crba_us": measure(lambda: pin.crba(robot.model, robot.data, q), n * 10, r)["median_us"],
                "forward_dynamics_us": measure(lambda: robot.state_derivative(q, eta, tau), n, r)["median_us"],
                "plant_step_us": measure(step, n, r)["median_us"],
                "plain_plant_step_us": measure(lambda: plain.step(q, eta, tau, DT), n, r)["median_us"],
            }
        )
    return rows


def robots_closed_loop(quick: bool) -> dict:
    """The closed-loop step (controller with observer at 1 kHz + RKMK4 plant
    step) of the paper robot and of TIAGo's redundant arm (position output,
    posture in the null space), interleaved: their ratio."""
    n, r = (100, 3) if quick else (500, 9)
    loops = {}
    for name in ("paper_impact", "tiago_circle"):
        setup = build(load_scenario(shipped_scenario(name)))
        plant, controller = setup.plant, setup.controller
        data = plant.create_data()
        q0, eta0 = setup.q0, setup.eta0

        def plant_step(q_, eta_, tau_, plant=plant, data=data):
            return rkmk4_step(
                plant.model, lambda t, qq, ee: plant.state_derivative(qq, ee, tau_, data), 0.0, q_, eta_, DT
            )

        def loop(controller=controller, plant_step=plant_step, q0=q0, eta0=eta0):
            controller.reset()
            closed_loop(lambda *x: controller.compute(*x).tau, plant_step, q0, eta0, n, lambda *a: None)

        loops[name] = (loop, 1)
    cells = interleaved({"package": loops["paper_impact"], "tiago": loops["tiago_circle"]}, r, steps_per_call=n)
    return {
        "paper_us": cells["package"]["median_us"],
        "tiago_us": cells["tiago"]["median_us"],
        "tiago_over_paper": cells["tiago"]["ratio_to_package"],
    }


def plot_scaling(rows, path: Path):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    arms = [row for row in rows if row["robot"].startswith("planar")]
    others = [row for row in rows if not row["robot"].startswith("planar")]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for key, label, style, color in (
        ("plant_step_us", "plant step, mobman_pin", "o-", "tab:blue"),
        ("plain_plant_step_us", "plant step, plain numpy glue", "s--", "tab:orange"),
        ("forward_dynamics_us", "forward reduced dynamics", "^-", "tab:green"),
        ("crba_us", "pin.crba alone", "x:", "tab:red"),
    ):
        ax.plot([r["nv"] for r in arms], [r[key] for r in arms], style, color=color, label=label)
        ax.plot([r["nv"] for r in others], [r[key] for r in others], "*", color=color, ms=11)
    for row in others:
        ax.annotate("TIAGo", (row["nv"], row["plant_step_us"]), textcoords="offset points", xytext=(6, -12))
    ax.set_xlabel("number of velocity variables nv")
    ax.set_ylabel("time per call [us]")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("Cost against model size (planar arms of 2-16 links, TIAGo)")
    fig.tight_layout()
    atomic_write(path, lambda handle: fig.savefig(handle, format="png", dpi=110), binary=True)
    plt.close(fig)
    return path


def _cell(value) -> str:
    return "" if value is None else f"{value:.1f}"


def markdown(table, summary, scale) -> str:
    lines = [
        "| quantity | mobman_pin [us] | (IQR) | plain [us] | plain / mobman_pin | KKT plant [us] |",
        "|---|---|---|---|---|---|",
    ]
    for row in table:
        plain, kkt = row["plain_us"], row["kkt_plant_us"]
        ratio = "" if plain is None else f"{row['plain_over_package']:.2f}"
        low, high = row["package_iqr_us"]
        lines.append(
            f"| {row['quantity']} | {row['package_us']:.1f} | {low:.1f}-{high:.1f} | {_cell(plain)} | "
            f"{ratio} | {_cell(kkt)} |"
        )
    lines.append(
        f"| Pinocchio calls of one closed-loop step (floor) | {summary['floor_closed_loop_step_us']:.1f} | | | | |"
    )
    s = summary["scenario_20s"]
    lines += [
        "",
        f"Paper scenario, {s['duration_s']:g} s simulated at 1 kHz: mobman_pin {s['package_wall_s']:.2f} s "
        f"(real-time factor {s['package_real_time_factor']:.1f}), plain {s['plain_wall_s']:.2f} s "
        f"(real-time factor {s['plain_real_time_factor']:.1f}).",
    ]
    ratio = summary["ratios"]
    lines += [
        f"Ratios: closed-loop step / floor = {ratio['closed_loop / floor']:.2f} (inside simulate "
        f"{ratio['simulator loop / floor']:.2f}); plain / mobman_pin (closed loop) = "
        f"{ratio['plain / package, closed loop']:.2f}; "
        f"KKT plant / mobman_pin plant = {ratio['kkt plant / package plant']:.2f}."
    ]
    lines += [
        "",
        "Floor (each Pinocchio call alone, median us): "
        + ", ".join(f"{k} {v:.2f}" for k, v in summary["floor_us"].items()),
    ]
    lines += [
        "",
        "| robot | nv | pin.crba [us] | forward reduced dynamics [us] | plant step [us] | plain plant step [us] |",
        "|---|---|---|---|---|---|",
    ]
    for row in scale:
        lines.append(
            f"| {row['robot']} | {row['nv']} | {row['crba_us']:.2f} | {row['forward_dynamics_us']:.1f} | "
            f"{row['plant_step_us']:.1f} | {row['plain_plant_step_us']:.1f} |"
        )
    two = next(r for r in scale if r["robot"] == "planar arm, 2 links")
    sixteen = next(r for r in scale if r["robot"] == "planar arm, 16 links")
    lines.append(f"\nPlant step, 16 links / 2 links = {sixteen['plant_step_us'] / two['plant_step_us']:.2f}.")
    loops = summary.get("robots_closed_loop")
    if loops:
        lines += [
            "",
            "| closed-loop step (controller with observer + plant step) | [us] |",
            "|---|---|",
            f"| paper robot (`paper_impact`) | {loops['paper_us']:.1f} |",
            f"| TIAGo, 7-joint arm, posture in the null space (`tiago_circle`) | {loops['tiago_us']:.1f} |",
            "",
            f"TIAGo / paper robot, closed-loop step = {loops['tiago_over_paper']:.2f}.",
        ]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="few repeats (a smoke test, not a measurement)")
    parser.add_argument(
        "--out", default=None, help=f"output folder (default: {RESULTS.relative_to(ROOT)}, or its quick/ with --quick)"
    )
    args = parser.parse_args(argv)
    out = Path(args.out) if args.out else (RESULTS / "quick" if args.quick else RESULTS)
    if args.quick and out.resolve() == RESULTS.resolve():
        parser.error(f"--quick does not write over the committed tables in {RESULTS}; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    table, summary = paper_benchmarks(args.quick)
    with tempfile.TemporaryDirectory() as folder:
        scale = scaling(args.quick, Path(folder))
    summary["scaling"] = scale
    summary["robots_closed_loop"] = robots_closed_loop(args.quick)
    summary["machine"] = machine()
    summary["quick"] = args.quick
    summary["wall_time_s"] = time.perf_counter() - started
    text = markdown(table, summary, scale)
    plot = plot_scaling(scale, out / "scaling.png")
    summary["plot"] = str(plot) if plot else None
    write_json(out / "benchmark.json", summary)
    atomic_write(out / "benchmark.md", lambda handle: handle.write(text + "\n"), binary=False)
    m = summary["machine"]
    print(
        f"machine: {m.get('cpu', m['processor'])}, {m['cores']} cores; Pinocchio {m['pinocchio']}, "
        f"numpy {m['numpy']}, Python {m['python']}\n"
    )
    print(text)
    print(f"\nwritten: {out / 'benchmark.json'}, {out / 'benchmark.md'}" + (f", {plot}" if plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
