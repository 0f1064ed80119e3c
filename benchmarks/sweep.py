"""Sweep throughput on the shipped sweep's runs: serial against Dask with 1 and 2 worker processes.

    python benchmarks/sweep.py [--runs 60] [--repeat 1] [--executors serial,1,2] [--idle]
    python benchmarks/sweep.py --runs 1000 --executors 2     # the whole shipped sweep on 2 workers
    python benchmarks/sweep.py --command                     # ... as the command line runs it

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
shipped 1,000-run sweep's wall time on 2 workers that these rates give
(measured, not projected, with ``--runs 1000``).

Wall times on a shared machine move with its load, so each executor's CPU
time is counted too, by process (``time.process_time`` in this process and
in each worker, before and after): per run, the workers' CPU against the
serial loop's is the dispatch's cost in the workers, and this process's
(the plan, the rows' storing, and a LocalCluster's scheduler and nannies,
which run in it) is what it takes from the same cores; ``--idle`` counts
what an idle 2-worker LocalCluster takes, with Dask's default settings and
with the package's (``sweep_run.CLUSTER_CONFIG``). A shared virtual
machine inflates CPU time too (contention, stolen time): compare CPU
times of one benchmark run, not across runs.
``--command`` times instead the command a user types for the whole shipped
sweep, ``python -m mobman_pin sweep mobman_pin/sweeps/paper_robustness.toml
--quiet`` (a LocalCluster of one worker per core, then the report, which
re-simulates each variant's worst run), end to end in a new process, with
the sweep's own wall time as it prints it.
Writes benchmarks/results/sweep.json and sweep.md (or --out; --command:
sweep_command.json and .md).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mobman_pin.results.result import atomic_write, write_json
from mobman_pin.scenario.files import read_toml
from mobman_pin.sweep import SWEEP_DIR, close_cluster, local_cluster, read_rows, run, sweep_from_dict
from mobman_pin.sweep import runner as sweep_run

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = SWEEP_DIR / "paper_robustness.toml"


def shipped_runs(runs: int):
    """The shipped sweep cut to its first ``runs`` runs (its samples are
    drawn from their index alone: these are the shipped sweep's own runs)."""
    raw = read_toml(SHIPPED, "sweep file")
    raw["samples"] = max(1, runs // len(raw["variants"]))
    return raw, sweep_from_dict(raw, SHIPPED)


#: The executors, by their name on the command line: (label, LocalCluster workers; 0 serial).
EXECUTORS = {"serial": ("serial", 0), "1": ("1 worker", 1), "2": ("2 workers", 2)}

#: How long [s] an idle cluster's CPU is counted (``--idle``).
IDLE_SECONDS: float = 10.0


def _process_seconds() -> float:
    return time.process_time()


def _worker_threads() -> dict:
    """A worker's numeric-library thread settings and its thread count (Linux)."""
    names = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    tasks = Path("/proc/self/task")
    return {
        **{name: os.environ.get(name, "") for name in names},
        "threads": len(list(tasks.iterdir())) if tasks.is_dir() else -1,
    }


def cpu_seconds(client) -> tuple[float, float]:
    """(this process, the workers added up) CPU time so far [s]."""
    if client is None:
        return _process_seconds(), 0.0
    return _process_seconds(), sum(client.run(_process_seconds).values())


def idle_share(client, seconds: float = IDLE_SECONDS) -> float:
    """CPU time this process and the workers take while the cluster has
    nothing to run, as a share of one core."""
    before = cpu_seconds(client)
    t = time.perf_counter()
    time.sleep(seconds)
    after = cpu_seconds(client)
    return (sum(after) - sum(before)) / (time.perf_counter() - t)


def idle_cost(workers: int) -> dict[str, float]:
    """Idle CPU (share of one core) of a LocalCluster of ``workers`` as
    :func:`local_cluster` starts it, and of the same cluster with Dask's
    default settings."""
    from dask.distributed import Client, LocalCluster

    shares = {}
    for name, start in (
        (
            "Dask's defaults",
            lambda: Client(
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address="127.0.0.1:0",
                    scheduler_port=0,
                )
            ),
        ),
        ("CLUSTER_CONFIG", lambda: local_cluster(workers)),
    ):
        client = start()
        try:
            client.wait_for_workers(workers)
            time.sleep(1.0)  # past the start-up
            shares[name] = idle_share(client)
        finally:
            close_cluster(client)
    return shares


def parse_executors(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    bad = [name for name in names if name not in EXECUTORS]
    if bad or not names:
        raise SystemExit(f"--executors: {text!r}: expected a comma-separated list of {', '.join(EXECUTORS)}")
    return names


def time_command(out: Path) -> tuple[dict, str]:
    """Run the whole shipped sweep as a user does, in a new process; its
    summary and the lines that say it."""
    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-m", "mobman_pin", "sweep", str(SHIPPED), "--out", folder, "--quiet"]
        load = os.getloadavg()[0]
        t = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, cwd=folder)
        wall = time.perf_counter() - t
        load_after = os.getloadavg()[0]
        if done.returncode:
            raise SystemExit(f"the sweep command failed ({done.returncode}): {done.stderr.strip()}")
        rows = read_rows(folder)
    said = re.search(r"(\d+) runs computed.*\(([0-9.]+) s\)", done.stdout)
    if said is None:
        raise SystemExit(f"the sweep command did not say how long it took: {done.stdout[:200]!r}")
    runs, sweep_wall = int(said.group(1)), float(said.group(2))
    summary = {
        "command": "python -m mobman_pin sweep mobman_pin/sweeps/paper_robustness.toml --quiet",
        "runs": runs,
        "backends": sorted({row["backend"] for row in rows}),
        "statuses": {s: sum(row["status"] == s for row in rows) for s in sorted({row["status"] for row in rows})},
        "command_wall_s": wall,
        "sweep_wall_s": sweep_wall,
        "load_average_1min": [load, load_after],
        "cores": os.cpu_count(),
    }
    text = "\n".join(
        [
            f"`{summary['command']}` (backend {', '.join(summary['backends'])}; {runs} runs, "
            + ", ".join(f"{n} {s}" for s, n in summary["statuses"].items())
            + "):",
            "",
            f"The sweep, as the command prints it: {sweep_wall:.1f} s ({60 * runs / sweep_wall:.0f} runs per minute).",
            f"The command end to end (start-up, cluster, sweep, report): {wall:.1f} s.",
            f"Load average: {load:.1f} when it started, {load_after:.1f} when it ended, on {os.cpu_count()} cores.",
        ]
    )
    return summary, text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=60, help="the first RUNS runs of the shipped sweep (1000: all)")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument(
        "--executors", default="serial,1,2", help="which to time, in turn: serial, 1 and/or 2 (workers)"
    )
    parser.add_argument(
        "--runs-per-task",
        type=int,
        default=sweep_run.RUNS_PER_TASK,
        help="runs in one Dask task at most (1: one task per run, as before batches)",
    )
    parser.add_argument(
        "--command", action="store_true", help="time the whole shipped sweep's command line instead (see above)"
    )
    parser.add_argument(
        "--idle",
        action="store_true",
        help="also count the CPU an idle 2-worker LocalCluster takes, with Dask's defaults and the package's",
    )
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    args = parser.parse_args(argv)
    if args.command:
        summary, text = time_command(Path(args.out))
        print(text)
        write_json(Path(args.out) / "sweep_command.json", summary)
        atomic_write(Path(args.out) / "sweep_command.md", lambda h: h.write(text + "\n"), binary=False)
        return 0
    executors = [EXECUTORS[name] for name in parse_executors(args.executors)]
    sweep_run.RUNS_PER_TASK = args.runs_per_task
    raw, sweep = shipped_runs(args.runs)
    full_runs = read_toml(SHIPPED, "sweep file")["samples"] * len(raw["variants"])
    started, clients, threads = {}, {}, {}
    warm = shipped_runs(1)[1]
    for _, workers in executors:
        if workers == 0:
            continue
        t = time.perf_counter()
        clients[workers] = local_cluster(workers)
        clients[workers].wait_for_workers(workers)
        started[workers] = time.perf_counter() - t
        with tempfile.TemporaryDirectory() as folder:  # each worker loads the robot once, as in a long sweep
            run(warm, client=clients[workers], out=folder)
        threads[workers] = list(clients[workers].run(_worker_threads).values())
    idle_cpu = idle_cost(2) if args.idle else {}
    labels = [label for label, _ in executors]
    walls: dict[str, list[float]] = {k: [] for k in labels}
    idle: dict[str, list[float]] = {k: [] for k in labels}  # [s] per run: wall x workers not spent in a run
    cpu: dict[str, list[tuple[float, ...]]] = {k: [] for k in labels}  # [s] per run: this process, workers
    backends = set()
    load = os.getloadavg()[0]
    try:
        for _ in range(args.repeat):
            for label, workers in executors:
                client = clients.get(workers)
                with tempfile.TemporaryDirectory() as folder:
                    before = cpu_seconds(client)
                    t = time.perf_counter()
                    run(sweep, client=client, out=folder, workers=0 if client is None else None)
                    walls[label].append(time.perf_counter() - t)
                    after = cpu_seconds(client)
                    rows = read_rows(folder)
                    backends |= {row["backend"] for row in rows}
                    busy = sum(row["wall_time_s"] for row in rows)
                    idle[label].append((walls[label][-1] * max(1, workers) - busy) / len(rows))
                    cpu[label].append(tuple((b - a) / len(rows) for a, b in zip(before, after)))
    finally:
        for client in clients.values():
            close_cluster(client)
    load_after = os.getloadavg()[0]
    n = sweep.n_runs
    wall = {k: float(np.median(v)) for k, v in walls.items()}
    rate = {k: 60.0 * n / v for k, v in wall.items()}
    lost = {k: float(np.median(v)) for k, v in idle.items()}
    spent = {k: [float(np.median([c[i] for c in v])) for i in range(2)] for k, v in cpu.items()}
    in_runs = {k: spent[k][0] if k == "serial" else spent[k][1] for k in spent}  # [s] per run, where runs run
    efficiency = rate["2 workers"] / (2.0 * rate["1 worker"]) if {"1 worker", "2 workers"} <= set(wall) else None
    overhead = (wall["1 worker"] - wall["serial"]) / n if {"serial", "1 worker"} <= set(wall) else None
    fastest = "2 workers" if "2 workers" in wall else min(wall, key=wall.get)
    full = full_runs * wall[fastest] / n
    summary = {
        "sweep": SHIPPED.relative_to(SWEEP_DIR.parents[1]).as_posix(),
        "runs": n,
        "runs_per_task": args.runs_per_task,
        "repeat": args.repeat,
        "backends": sorted(backends),
        "wall_s": wall,
        "runs_per_minute": rate,
        "serial_s_per_run": wall["serial"] / n if "serial" in wall else None,
        "scaling_efficiency": efficiency,
        "dask_overhead_per_run_s": overhead,
        "cpu_per_run_s": {k: {"in_runs": in_runs[k], "this_process": v[0], "workers": v[1]} for k, v in spent.items()},
        "full_sweep_runs": full_runs,
        "full_sweep_executor": fastest,
        "full_sweep_s": full,
        "full_sweep_measured": n == full_runs,
        "cluster_start_s": started,
        "worker_threads": threads,
        "idle_per_run_s": lost,
        "idle_cluster_cpu_share_of_a_core": idle_cpu,
        "load_average_1min": [load, load_after],
        "cores": os.cpu_count(),
    }
    lines = [
        f"The first {n} runs of the shipped sweep (paper_robustness, physical_combined, PD and PD-DOB; "
        f"backend {', '.join(sorted(backends))}; at most {args.runs_per_task} runs per Dask task), "
        f"median of {args.repeat}:",
        "",
        "| executor | wall [s] | runs per minute | idle per run [ms] | CPU per run in the runs' process [ms] "
        "| this process's CPU per run (client, scheduler, nannies) [ms] |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {k} | {wall[k]:.2f} | {rate[k]:.1f} | {1e3 * lost[k]:.1f} | {1e3 * in_runs[k]:.1f} | "
        + (f"{1e3 * spent[k][0]:.1f} |" if k != "serial" else "- |")
        for k in wall
    ]
    lines.append("")
    if "serial" in wall:
        lines.append(f"A run: {1e3 * wall['serial'] / n:.0f} ms serially ({1e3 * in_runs['serial']:.0f} ms of CPU).")
    if efficiency is not None:
        lines.append(f"Scaling efficiency, 2 workers against 1: {100 * efficiency:.0f} %.")
    if overhead is not None:
        lines.append(f"Dask's overhead per run (1 worker against the serial loop): {1e3 * overhead:.1f} ms.")
    lines += [
        (
            f"The shipped {full_runs}-run sweep on {fastest}: {full:.1f} s (measured)."
            if n == full_runs
            else f"The shipped {full_runs}-run sweep on {fastest} at this rate: {full:.0f} s."
        ),
        *(
            [
                "Cluster start-up: "
                + ", ".join(f"{v:.1f} s ({k} worker{'s' * (k > 1)})" for k, v in started.items())
                + ".",
                "Worker threads: "
                + "; ".join(
                    f"{k} worker{'s' * (k > 1)}: "
                    + ", ".join(
                        f"{t['threads']} threads (OMP/OPENBLAS/MKL {t['OMP_NUM_THREADS']}/"
                        f"{t['OPENBLAS_NUM_THREADS']}/{t['MKL_NUM_THREADS']})"
                        for t in v
                    )
                    for k, v in threads.items()
                )
                + ".",
            ]
            if started
            else []
        ),
        *(
            [
                f"An idle 2-worker LocalCluster, CPU over {IDLE_SECONDS:.0f} s (this process and the workers, "
                "share of one core): " + ", ".join(f"{100 * v:.1f} % with {k}" for k, v in idle_cpu.items()) + "."
            ]
            if idle_cpu
            else []
        ),
        "Idle per run: wall time times workers less the time spent in runs, per run (the dispatch's "
        "cost). CPU per run: process time of the process that ran the runs (this one serially, the "
        "workers added up on Dask), and of this process on Dask (planning, storing rows, the "
        "LocalCluster's scheduler and nannies).",
        f"Load average: {load:.1f} when it started, {load_after:.1f} when it ended, on {os.cpu_count()} cores "
        "(a loaded machine slows every executor and spreads the ratios).",
    ]
    text = "\n".join(lines)
    print(text)
    out = Path(args.out)
    write_json(out / "sweep.json", summary)
    atomic_write(out / "sweep.md", lambda h: h.write(text + "\n"), binary=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
