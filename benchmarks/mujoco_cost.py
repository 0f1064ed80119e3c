"""Benchmark of the MuJoCo plant beside the rolling-constraint plant, in one process.

    python benchmarks/mujoco_cost.py [--quick] [--out DIR]

The scenario is the paper's robot under PD-DOB with the vibratory
disturbance on the slow circle (``paper_vibratory`` with
``reference.angular_rate = 0.25``) from the rolling plant's state at 10 s
(:func:`mobman_pin.studies.reproduce_mujoco.warm_start`), a run the wheels can
follow on MuJoCo. Per control sample (1 ms): MuJoCo's own steps
(``mj_step``, two of 0.5 ms) alone and with the refresh (``mj_forward``),
the plant's hold and refresh (:meth:`MujocoPlant.step`,
:meth:`~MujocoPlant.refresh`) with and without the readings the loop takes
(q, eta, joint friction, base pose, contact forces, slip), the whole loop
(:func:`~mobman_pin.mujoco.loop.simulate_mujoco`) with the compiled
controller twin and with the Python controller, beside the rolling plant's
loop compiled (``backend="compiled"``) and in Python; then a 30 s run end
to end (:func:`mobman_pin.scenario.experiment.run`, the warm start's own 10 s
rolling run not counted) on MuJoCo and on the compiled rolling plant.
Prints a markdown table and writes benchmarks/results/mujoco.json
(--quick: short runs into benchmarks/results/quick/, not a measurement).
Times are medians over interleaved repeats; compare the ratios, measured in
the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from run import RESULTS, machine  # noqa: E402

from mobman_pin.compiled import bridge as core  # noqa: E402
from mobman_pin.mujoco.loop import simulate_mujoco  # noqa: E402
from mobman_pin.results.result import write_json  # noqa: E402
from mobman_pin.scenario.experiment import (  # noqa: E402
    build,
    run,
    versions,
    warm_start,  # noqa: E402
)
from mobman_pin.scenario.files import load_scenario, shipped_scenario, with_values  # noqa: E402
from mobman_pin.sim.disturbances import joint_torques  # noqa: E402
from mobman_pin.sim.plant import simulate  # noqa: E402

#: The warm start's time on the rolling plant [s] and the slow circle's rate [rad/s].
WARM_START, RATE = 10.0, 0.25


def scenarios(duration: float):
    """(the MuJoCo scenario, the same on the rolling plant, theta*, the robot) of ``duration`` [s]."""
    shipped = load_scenario(shipped_scenario("paper_vibratory"))
    robot = shipped.robot.load()
    slow = with_values(shipped, {"reference.angular_rate": RATE, "duration": WARM_START + duration})
    warm, theta_star = warm_start(slow, robot, WARM_START)
    return with_values(warm, {"plant.kind": "mujoco"}), warm, theta_star, robot


def per_sample(fn, samples: int) -> float:
    """Wall time [us] per call of ``fn`` over ``samples`` calls."""
    start = time.perf_counter()
    for _ in range(samples):
        fn()
    return (time.perf_counter() - start) / samples * 1e6


def plant_parts(mujoco_scenario, robot, theta_star, samples: int) -> dict[str, float]:
    """us per control sample of MuJoCo's steps, the refresh, the plant's
    hold and its readings, each from the scenario's start under a torque
    the controller gives there, held."""
    setup = build(mujoco_scenario, robot, theta_star)
    plant = setup.mujoco
    assert plant is not None
    import mujoco as mj

    m, d = plant.model, plant.data
    dt = mujoco_scenario.timing.dt_control
    steps = int(round(dt / plant.timestep))
    plant.reset(setup.q0, setup.eta0)
    tau = setup.controller(0.0, plant.q(), plant.eta()).tau
    disturbance = joint_torques(setup.disturbance, robot.k)
    assert disturbance is not None
    state = d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.qacc_warmstart.copy()

    def restart():
        d.qpos[:], d.qvel[:], d.act[:], d.qacc_warmstart[:] = state
        d.time = 0.0
        mj.mj_forward(m, d)

    def hold():
        plant.step(tau, dt, disturbance(d.time))
        plant.refresh()

    def read():
        hold()
        plant.q(), plant.eta(), plant.joint_friction(), plant.base_pose(), plant.contact_normals(), plant.wheel_slip()

    out = {}
    for name, fn in {
        "mj_step": lambda: mj.mj_step(m, d, nstep=steps),
        "mj_step_forward": lambda: (mj.mj_step(m, d, nstep=steps), mj.mj_forward(m, d)),
        "plant_hold": hold,
        "plant_hold_readings": read,
    }.items():
        restart()
        d.ctrl[plant.actuator_ids] = tau
        with plant.session():
            out[name] = per_sample(fn, samples)
    return out


def loop_costs(mujoco_scenario, rolling_scenario, robot, theta_star, duration: float, rolling_duration: float):
    """us per control sample of the whole loop: MuJoCo with the compiled
    twin and with the Python controller, the rolling plant compiled and in Python."""
    timing = mujoco_scenario.timing
    out = {}
    for name, scenario, backend, seconds in (
        ("mujoco_compiled_controller", mujoco_scenario, "auto", duration),
        ("mujoco_python_controller", mujoco_scenario, "python", duration),
        ("rolling_compiled", rolling_scenario, "compiled", rolling_duration),
        ("rolling_python", rolling_scenario, "python", duration),
    ):
        setup = build(scenario, robot, theta_star)
        common = dict(disturbance=setup.disturbance, dt_control=timing.dt_control, backend=backend)
        start = time.perf_counter()
        if setup.mujoco is not None:
            result = simulate_mujoco(setup.mujoco, setup.q0, setup.eta0, seconds, setup.controller, **common)
        else:
            result = simulate(setup.plant, setup.q0, setup.eta0, seconds, setup.controller, **common)
        wall = time.perf_counter() - start
        assert result.message == "completed", (name, result.message)
        if name == "mujoco_compiled_controller":
            assert "compiled twin" in result.backend_reason, result.backend_reason
        out[name] = wall / (result.samples - 1) * 1e6
    return out


def medians(measure, repeat: int) -> dict[str, float]:
    """Median over ``repeat`` calls of ``measure()`` (a dict of times) of each time."""
    runs = [measure() for _ in range(repeat)]
    return {name: float(np.median([r[name] for r in runs])) for name in runs[0]}


def end_to_end(mujoco_scenario, rolling_scenario, robot, theta_star) -> dict[str, float]:
    """Wall time [s] of one run of each scenario by experiment.run (build included)."""
    out = {}
    for name, scenario in (("mujoco", mujoco_scenario), ("rolling_compiled", rolling_scenario)):
        start = time.perf_counter()
        result = run(scenario, robot, theta_star=theta_star)
        out[name] = time.perf_counter() - start
        assert result.message == "completed", (name, result.message)
        out[f"{name}_backend"] = result.backend  # type: ignore[assignment]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs (writes benchmarks/results/quick/)")
    parser.add_argument("--out", type=Path, default=None, help="folder of mujoco.json (default benchmarks/results)")
    args = parser.parse_args(argv)
    if not core.available():
        print(f"benchmarks/mujoco_cost.py: the compiled core is not usable: {core.status()}", file=sys.stderr)
        return 1
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("benchmarks/mujoco_cost.py: mujoco is not installed (pip install 'mobman_pin[mujoco]')", file=sys.stderr)
        return 1
    quick = args.quick
    repeat = 1 if quick else 5
    loop_s, rolling_s, full_s = (0.2, 0.5, 0.5) if quick else (3.0, 20.0, 30.0)
    mujoco_scenario, rolling_scenario, theta_star, robot = scenarios(full_s)
    parts = medians(lambda: plant_parts(mujoco_scenario, robot, theta_star, 200 if quick else 3000), repeat)
    loops = medians(lambda: loop_costs(mujoco_scenario, rolling_scenario, robot, theta_star, loop_s, rolling_s), repeat)
    walls = [end_to_end(mujoco_scenario, rolling_scenario, robot, theta_star) for _ in range(1 if quick else 3)]
    wall = {name: float(np.median([w[name] for w in walls])) for name in ("mujoco", "rolling_compiled")}
    backends = {name: walls[0][f"{name}_backend"] for name in ("mujoco", "rolling_compiled")}
    base = loops["rolling_compiled"]
    whole = loops["mujoco_compiled_controller"]
    rows = [
        ("MuJoCo's steps alone (mj_step, 2 x 0.5 ms)", parts["mj_step"]),
        ("... and the refresh (mj_forward)", parts["mj_step_forward"]),
        ("the plant's hold and refresh (MujocoPlant.step + refresh)", parts["plant_hold"]),
        ("... and the loop's readings (q, eta, friction, base pose, contacts, slip)", parts["plant_hold_readings"]),
        ("whole MuJoCo loop, compiled controller twin (simulate_mujoco)", whole),
        ("whole MuJoCo loop, Python controller", loops["mujoco_python_controller"]),
        ("rolling plant, compiled loop (backend=compiled)", base),
        ("rolling plant, Python loop (backend=python)", loops["rolling_python"]),
    ]
    m = machine()
    print(
        f"machine: {m.get('cpu', m['processor'])}, {m['cores']} cores; MuJoCo {mujoco.__version__}, "
        f"numpy {m['numpy']}; medians of {repeat} runs{' (quick: not a measurement)' if quick else ''}\n"
    )
    print("| per control sample (1 ms) | time | of the MuJoCo loop | x the compiled rolling loop |")
    print("|---|---:|---:|---:|")
    for label, us in rows:
        print(f"| {label} | {us:.1f} us | {us / whole:.2f} | {us / base:.1f} |")
    print(
        f"\n{full_s:g} s run end to end (experiment.run, build included): MuJoCo {wall['mujoco']:.2f} s "
        f"({backends['mujoco']} loop), compiled rolling plant {wall['rolling_compiled']:.2f} s "
        f"({backends['rolling_compiled']}); ratio {wall['mujoco'] / wall['rolling_compiled']:.1f}"
    )
    out = args.out or (RESULTS / "quick" if quick else RESULTS)
    out.mkdir(parents=True, exist_ok=True)
    write_json(
        out / "mujoco.json",
        {
            "machine": m,
            "versions": versions(),
            "mujoco": mujoco.__version__,
            "quick": quick,
            "scenario": "paper_vibratory, PD-DOB, reference.angular_rate = 0.25, warm start at 10 s",
            "per_sample_us": {**parts, **loops},
            "rows": [
                {"quantity": label, "us": us, "of_mujoco_loop": us / whole, "of_rolling_compiled": us / base}
                for label, us in rows
            ],
            "run_duration_s": full_s,
            "run_wall_s": wall,
            "run_backends": backends,
        },
    )
    print(f"\nwritten: {out / 'mujoco.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
