"""Sweep throughput: serial against Dask with 1 and 2 worker processes.

    python benchmarks/sweep.py [--runs 24] [--duration 2.0] [--repeat 2]

Runs the same sweep (paper_impact, the payload sampled, PD and PD-DOB) in
this process without Dask, on a LocalCluster of one worker and on one of two
(clusters started before the clock runs; their start-up is reported apart),
in turn, ``--repeat`` times. Prints runs per minute, the scaling efficiency
(rate with 2 workers / twice the rate with 1), and the per-run overhead Dask
adds against the serial loop, also as a share of a 30 s paper run. Writes
benchmarks/results/sweep.json and sweep.md (or --out).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mobman_pin.results import atomic_write, write_json
from mobman_pin.scenario import load_scenario, paper_scenario
from mobman_pin.sweep import close_cluster, local_cluster, run, sweep_from_dict

ROOT = Path(__file__).resolve().parents[1]


def small_sweep(runs: int, duration: float):
    raw = {"name": "bench", "scenario": "paper_impact", "samples": runs // 2, "seed": 3,
           "set": {"duration": duration, "metrics_start": 0.5 * duration},
           "parameters": {"uncertainty.payload": {"uniform": [0.0, 1.0]}},
           "variants": {"PD": {"observer.form": "off"}, "PD-DOB": {}}}
    return sweep_from_dict(raw, ROOT / "benchmarks" / "bench_sweep.toml")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=24)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time of each run [s]")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = parser.parse_args(argv)
    sweep = small_sweep(args.runs, args.duration)
    started = {}
    clients = {}
    for workers in (1, 2):
        t = time.perf_counter()
        clients[workers] = local_cluster(workers)
        clients[workers].wait_for_workers(workers)
        started[workers] = time.perf_counter() - t
    walls = {"serial": [], "1 worker": [], "2 workers": []}
    try:
        for _ in range(args.repeat):
            for label, client, workers in (("serial", None, 0), ("1 worker", clients[1], None),
                                           ("2 workers", clients[2], None)):
                with tempfile.TemporaryDirectory() as folder:
                    t = time.perf_counter()
                    run(sweep, client=client, out=folder, workers=workers)
                    walls[label].append(time.perf_counter() - t)
    finally:
        for client in clients.values():
            close_cluster(client)
    n = sweep.n_runs
    wall = {k: float(np.median(v)) for k, v in walls.items()}
    rate = {k: 60.0 * n / v for k, v in wall.items()}
    efficiency = rate["2 workers"] / (2.0 * rate["1 worker"])
    overhead = (wall["1 worker"] - wall["serial"]) / n
    paper_run = _paper_run_seconds()
    summary = {"runs": n, "duration_s": args.duration, "wall_s": wall, "runs_per_minute": rate,
               "scaling_efficiency": efficiency, "dask_overhead_per_run_s": overhead,
               "paper_30s_run_s": paper_run, "overhead_share_of_30s_run": overhead / paper_run,
               "cluster_start_s": started}
    lines = [f"Sweep of {n} runs of {args.duration:g} s (paper_impact, PD and PD-DOB), median of {args.repeat}:", "",
             "| executor | wall [s] | runs per minute |", "|---|---|---|"]
    lines += [f"| {k} | {wall[k]:.2f} | {rate[k]:.1f} |" for k in wall]
    lines += ["", f"Scaling efficiency, 2 workers against 1: {100 * efficiency:.0f} %.",
              f"Dask's overhead per run (1 worker against the serial loop): {1e3 * overhead:.1f} ms, "
              f"{100 * overhead / paper_run:.2f} % of a 30 s paper run ({paper_run:.2f} s on the Python backend).",
              f"Cluster start-up: {started[1]:.1f} s (1 worker), {started[2]:.1f} s (2 workers)."]
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    write_json(out / "sweep.json", summary)
    atomic_write(out / "sweep.md", lambda h: h.write(text + "\n"), binary=False)
    return 0


def _paper_run_seconds() -> float:
    from mobman_pin.experiment import run as run_scenario

    scenario = load_scenario(paper_scenario("paper_impact"))
    robot = scenario.robot.load()
    t = time.perf_counter()
    run_scenario(scenario, robot)
    return time.perf_counter() - t


if __name__ == "__main__":
    sys.exit(main())
