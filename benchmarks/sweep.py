"""Sweep throughput on the shipped sweep's runs: serial against Dask with 1 and 2 worker processes.

    python benchmarks/sweep.py [--runs 60] [--repeat 1]

Runs the first ``--runs`` runs of the shipped sweep
(``mobman_pin/sweeps/paper_robustness.toml``, at their real length, on the
backend the package picks: the compiled core when it is built) in this
process without Dask, on a LocalCluster of one worker and on one of two
(clusters started, and their workers warmed up by one run each, before the
clock runs; their start-up is reported apart), in turn, ``--repeat`` times,
all in one process so that the ratios compare like with like. Prints each
executor's wall time and runs per minute, the scaling efficiency (rate with
2 workers / twice the rate with 1), Dask's overhead per run against the
serial loop, the time per run each executor spends outside runs, and the
shipped 1,000-run sweep's wall time on 2 workers that these rates give.
Writes benchmarks/results/sweep.json and sweep.md (or --out).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mobman_pin import sweep_run
from mobman_pin.results import atomic_write, write_json
from mobman_pin.scenario import read_toml
from mobman_pin.sweep import SWEEP_DIR, close_cluster, local_cluster, read_rows, run, sweep_from_dict

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = SWEEP_DIR / "paper_robustness.toml"


def shipped_runs(runs: int):
    """The shipped sweep cut to its first ``runs`` runs (its samples are
    drawn from their index alone: these are the shipped sweep's own runs)."""
    raw = read_toml(SHIPPED, "sweep file")
    raw["samples"] = max(1, runs // len(raw["variants"]))
    return raw, sweep_from_dict(raw, SHIPPED)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument(
        "--runs-per-task",
        type=int,
        default=sweep_run.RUNS_PER_TASK,
        help="runs in one Dask task at most (1: one task per run, as before batches)",
    )
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = parser.parse_args(argv)
    sweep_run.RUNS_PER_TASK = args.runs_per_task
    raw, sweep = shipped_runs(args.runs)
    full_runs = read_toml(SHIPPED, "sweep file")["samples"] * len(raw["variants"])
    started, clients = {}, {}
    warm = shipped_runs(1)[1]
    for workers in (1, 2):
        t = time.perf_counter()
        clients[workers] = local_cluster(workers)
        clients[workers].wait_for_workers(workers)
        started[workers] = time.perf_counter() - t
        with tempfile.TemporaryDirectory() as folder:  # each worker loads the robot once, as in a long sweep
            run(warm, client=clients[workers], out=folder)
    walls = {"serial": [], "1 worker": [], "2 workers": []}
    idle = {"serial": [], "1 worker": [], "2 workers": []}  # [s] per run: wall x workers not spent in a run
    backends = set()
    load = os.getloadavg()[0]
    try:
        for _ in range(args.repeat):
            for label, client, workers in (
                ("serial", None, 0),
                ("1 worker", clients[1], None),
                ("2 workers", clients[2], None),
            ):
                with tempfile.TemporaryDirectory() as folder:
                    t = time.perf_counter()
                    run(sweep, client=client, out=folder, workers=workers)
                    walls[label].append(time.perf_counter() - t)
                    rows = read_rows(folder)
                    backends |= {row["backend"] for row in rows}
                    busy = sum(row["wall_time_s"] for row in rows)
                    idle[label].append(
                        (walls[label][-1] * max(1, len(client.nthreads()) if client else 1) - busy) / len(rows)
                    )
    finally:
        for client in clients.values():
            close_cluster(client)
    n = sweep.n_runs
    wall = {k: float(np.median(v)) for k, v in walls.items()}
    rate = {k: 60.0 * n / v for k, v in wall.items()}
    efficiency = rate["2 workers"] / (2.0 * rate["1 worker"])
    overhead = (wall["1 worker"] - wall["serial"]) / n
    full = full_runs * wall["2 workers"] / n
    lost = {k: float(np.median(v)) for k, v in idle.items()}
    summary = {
        "sweep": str(SHIPPED.relative_to(ROOT)),
        "runs": n,
        "runs_per_task": args.runs_per_task,
        "backends": sorted(backends),
        "wall_s": wall,
        "runs_per_minute": rate,
        "serial_s_per_run": wall["serial"] / n,
        "scaling_efficiency": efficiency,
        "dask_overhead_per_run_s": overhead,
        "full_sweep_runs": full_runs,
        "full_sweep_on_2_workers_s": full,
        "cluster_start_s": started,
        "idle_per_run_s": lost,
        "load_average_1min": load,
    }
    lines = [
        f"The first {n} runs of the shipped sweep (paper_robustness, physical_combined, PD and PD-DOB; "
        f"backend {', '.join(sorted(backends))}; at most {args.runs_per_task} runs per Dask task), "
        f"median of {args.repeat}:",
        "",
        "| executor | wall [s] | runs per minute | idle per run [ms] |",
        "|---|---|---|---|",
    ]
    lines += [f"| {k} | {wall[k]:.2f} | {rate[k]:.1f} | {1e3 * lost[k]:.1f} |" for k in wall]
    lines += [
        "",
        f"A run: {1e3 * wall['serial'] / n:.0f} ms serially.",
        f"Scaling efficiency, 2 workers against 1: {100 * efficiency:.0f} %.",
        f"Dask's overhead per run (1 worker against the serial loop): {1e3 * overhead:.1f} ms.",
        f"The shipped {full_runs}-run sweep on 2 workers at this rate: {full:.0f} s.",
        f"Cluster start-up: {started[1]:.1f} s (1 worker), {started[2]:.1f} s (2 workers).",
        f"Idle per run: wall time times workers less the time spent in runs, per run (the dispatch's "
        f"cost). Load average when it started: {load:.1f} on {os.cpu_count()} cores (a loaded machine "
        f"slows every executor and spreads the ratios).",
    ]
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    write_json(out / "sweep.json", summary)
    atomic_write(out / "sweep.md", lambda h: h.write(text + "\n"), binary=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
