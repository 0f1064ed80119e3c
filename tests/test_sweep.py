"""Sweeps on real Dask processes on loopback: the same rows serially, on a
LocalCluster and on a scheduler with two worker processes; a killed worker;
interrupt and resume; seeds; bad sweep files."""

import os
import re
import shutil
import signal
import socket
import subprocess
import sys

import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("pyarrow")

from processes import listening_sockets, signal_when_busy, wait_gone  # noqa: E402

from mobman_pin.cli import main  # noqa: E402
from mobman_pin.sweep import LOCK_FILE, load_sweep, read_rows, run  # noqa: E402
from mobman_pin.sweep.store import COMPLETED  # noqa: E402

SWEEP = """
name = "small"
scenario = "paper_impact"
samples = 6
seed = 11
[set]
duration = {duration}
metrics_start = 0.1
"disturbance.instants" = [0.1]
"disturbance.duration" = 0.05
[parameters]
"uncertainty.payload" = {{ uniform = [0.0, 1.0] }}
"uncertainty.base_mass_scale" = {{ normal = [1.0, 0.1] }}
"disturbance.amplitude" = {{ choice = [2.0, 5.0] }}
[variants]
PD = {{ "observer.form" = "off" }}
PD-DOB = {{}}
"""

KEYS = (
    "run",
    "sample",
    "variant",
    "digest",
    "status",
    "max_abs_e",
    "max_abs_ex",
    "max_abs_ey",
    "rms_norm",
    "torque_noise",
    "peak_tau",
    "param.uncertainty.payload",
    "param.uncertainty.base_mass_scale",
    "param.disturbance.amplitude",
)


def write_sweep(folder, duration=0.3, seed=11):
    path = folder / "small.toml"
    path.write_text(SWEEP.format(duration=duration).replace("seed = 11", f"seed = {seed}"))
    return path


def table(folder):
    return [{k: row[k] for k in KEYS} for row in read_rows(folder)]


def raw_run_indices(folder):
    import pyarrow.parquet as pq

    indices = []
    for part in sorted((folder / "rows").glob("part-*.parquet")):
        indices += pq.read_table(part).column("run").to_pylist()
    return indices


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    folder = tmp_path_factory.mktemp("serial")
    run(load_sweep(write_sweep(folder)), out=folder / "out", workers=0)
    rows = table(folder / "out")
    assert len(rows) == 12 and all(r["status"] in COMPLETED for r in rows)
    return rows


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real scheduler and two worker processes (each under its nanny), on loopback."""
    dask = [sys.executable, "-m", "dask"]  # the dask command of this Python, PATH or not
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    common = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    scheduler = subprocess.Popen(
        [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", "127.0.0.1:0"], **common
    )
    workers = [
        subprocess.Popen(
            [
                *dask,
                "worker",
                address,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--host",
                "127.0.0.1",
                "--dashboard-address",
                "127.0.0.1:0",
                "--name",
                f"w{i}",
            ],
            **common,
        )
        for i in range(2)
    ]
    from dask.distributed import Client

    client = Client(address, timeout=60)
    client.wait_for_workers(2, timeout=120)
    yield client, scheduler, workers
    client.close()
    for process in workers + [scheduler]:  # stopped by their ids, the whole session of each
        try:
            os.killpg(process.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    for process in workers + [scheduler]:
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)


def test_a_real_cluster_gives_the_serial_rows_to_the_bit(tmp_path, serial_rows, dask_cluster, monkeypatch):
    """... with the runs handed over a window at a time: the scheduler never
    holds more than a window's tasks (and one released late) of the 12."""
    from mobman_pin.sweep import runner as sweep_run

    client, scheduler, workers = dask_cluster
    for pid in (scheduler.pid, *[w.pid for w in workers]):
        assert all(address == "127.0.0.1" for address, _, _ in listening_sockets(pid))
    monkeypatch.setattr(sweep_run, "SUBMIT_PER_THREAD", 1)  # a window of 2 runs on 2 single-threaded workers
    held = []

    def progress(done, total):
        held.append(client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks)))

    summary = run(load_sweep(write_sweep(tmp_path)), client=client, out=tmp_path / "out", progress=progress)
    assert len(held) == 13 and 0 < max(held) <= 3, held
    assert summary["computed"] == 12
    assert table(tmp_path / "out") == serial_rows
    used = {row["run"]: row for row in read_rows(tmp_path / "out")}
    assert len(used) == 12 and sorted(raw_run_indices(tmp_path / "out")) == list(range(12))


def test_a_local_cluster_gives_the_serial_rows_to_the_bit(tmp_path, serial_rows):
    from mobman_pin.sweep import close_cluster, local_cluster

    client = local_cluster(2)
    try:  # the scheduler, its dashboard and both workers listen on loopback only
        sockets = listening_sockets(os.getpid())
        assert len(sockets) >= 4 and all(address == "127.0.0.1" for address, _, _ in sockets), sockets
        summary = run(load_sweep(write_sweep(tmp_path)), client=client, out=tmp_path / "out")
        settings = client.run(_worker_settings)
    finally:
        close_cluster(client)
    assert summary["computed"] == 12
    assert table(tmp_path / "out") == serial_rows
    assert len(settings) == 2  # one numeric thread each, and Dask's sampling profiler off
    assert all(s == {"OMP": "1", "OPENBLAS": "1", "MKL": "1", "profile": False} for s in settings.values()), settings


def _worker_settings():
    import dask

    threads = {name: os.environ.get(f"{name}_NUM_THREADS") for name in ("OMP", "OPENBLAS", "MKL")}
    return {**threads, "profile": dask.config.get("distributed.worker.profile.enabled")}


def test_a_killed_worker_is_rescheduled_and_every_run_appears_once(tmp_path, dask_cluster):
    """SIGKILL one worker process (its nanny starts another) once two runs are
    in, with ten still queued or running on both workers: the sweep
    completes and each run index is written exactly once."""
    client, _, _ = dask_cluster
    sweep = load_sweep(write_sweep(tmp_path, duration=2.0))
    killed = {}

    def progress(done, total):
        if done == 2 and not killed:
            pid = next(iter(client.run(os.getpid).values()))  # a worker process's own pid
            os.kill(pid, signal.SIGKILL)
            killed["pid"] = pid

    summary = run(sweep, client=client, out=tmp_path / "out", progress=progress)
    assert killed and wait_gone(killed["pid"], 10)
    assert summary["computed"] == 12
    assert sorted(raw_run_indices(tmp_path / "out")) == list(range(12))
    assert all(row["status"] in COMPLETED for row in read_rows(tmp_path / "out"))
    client.wait_for_workers(2, timeout=60)  # the nanny brought it back for the tests after this one


@pytest.mark.slow
def test_interrupt_and_resume_compute_only_the_missing_runs(tmp_path, python_only):
    path = write_sweep(tmp_path, duration=2.0)  # about 7 s of Python runs: SIGTERM lands among them
    out = tmp_path / "out"
    python = {**os.environ, "MOBMAN_PIN_CORE": "off"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "sweep",
            str(path),
            "--out",
            str(out),
            "--workers",
            "0",
            "--quiet",
            "--no-worst",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=python,
    )
    signal_when_busy(proc, signal.SIGTERM, cpu=4.0)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    kept = read_rows(out)
    assert 0 < len(kept) < 12, len(kept)
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "sweep",
            str(path),
            "--out",
            str(out),
            "--workers",
            "0",
            "--quiet",
            "--no-worst",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=python,
    )
    assert done.returncode == 0, done.stderr
    assert f"{12 - len(kept)} runs computed, {len(kept)} already done" in done.stdout
    assert sorted(raw_run_indices(out)) == list(range(12))
    fresh = tmp_path / "fresh"
    run(load_sweep(path), out=fresh, workers=0)
    assert table(out) == table(fresh)


def test_seeds_fix_the_samples(tmp_path):
    a, b = load_sweep(write_sweep(tmp_path)), load_sweep(write_sweep(tmp_path))
    other = load_sweep(write_sweep(tmp_path, seed=12))
    for i in range(12):
        assert a.scenario(i)[1]["parameters"] == b.scenario(i)[1]["parameters"]
    assert a.scenario(0)[1]["parameters"] != other.scenario(0)[1]["parameters"]
    # the variants of one sample share it
    assert a.scenario(4)[1]["parameters"] == a.scenario(5)[1]["parameters"]


def test_samples_do_not_depend_on_the_number_of_workers(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path))
    run(sweep, out=tmp_path / "one", workers=1)
    run(sweep, out=tmp_path / "two", workers=2)
    assert table(tmp_path / "one") == table(tmp_path / "two")


@pytest.mark.parametrize(
    "change, message",
    [
        (("samples = 6", "samples = 6\nsampels = 3"), r"unknown key 'sampels' \(did you mean 'samples'\?\)"),
        (("{ uniform = [0.0, 1.0] }", "{ uniform = [1.0, 0.0] }"), r"uncertainty.payload.*needs low < high"),
        (("{ uniform = [0.0, 1.0] }", "{ uniform = [0.0] }"), r"uniform takes two finite numbers"),
        (("{ normal = [1.0, 0.1] }", "{ gauss = [1.0, 0.1] }"), r"unknown distribution 'gauss'"),
        (("samples = 6", "samples = -3"), r"samples = -3: expected a whole number >= 1"),
        (("samples = 6", 'samples = 6\n[grid]\n"uncertainty.payload" = [0.0, 1.0]'), r"a \[grid\] and samples"),
        (('"uncertainty.payload"', '"uncertainty.paylod"'), r"uncertainty.paylod: unknown key"),
        (("{ uniform = [0.0, 1.0] }", "{ uniform = [-1.0, 1.0] }"), r"uncertainty.payload = -1.0: must be >= 0"),
        (('scenario = "paper_impact"', 'scenario = "paper_impakt"'), r"did you mean 'paper_impact'"),
        (("seed = 11", "seed = -1"), r"seed = -1"),
        (("PD = {", '"../PD" = {'), r"variant = '../PD': must be 1-100 letters"),
        (('name = "small"', 'name = "a/b"'), r"name = 'a/b': must be 1-94 letters"),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, capsys, change, message):
    import re

    path = write_sweep(tmp_path)
    path.write_text(path.read_text().replace(*change))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "out").exists()


def test_the_report_names_the_worst_runs(tmp_path, serial_rows):
    from mobman_pin.sweep.report import report

    path = write_sweep(tmp_path)
    run(load_sweep(path), out=tmp_path / "out", workers=0)
    summary = report(tmp_path / "out")
    assert set(summary["variants"]) == {"PD", "PD-DOB"}
    for variant, stats in summary["variants"].items():
        worst = max((r for r in serial_rows if r["variant"] == variant), key=lambda r: r["max_abs_e"])
        assert stats["worst_run"] == worst["run"] and stats["max_abs_e"]["worst"] == worst["max_abs_e"]
        assert (tmp_path / "out" / "worst" / f"{variant}.npz").exists()
    assert (tmp_path / "out" / "cdf.png").exists() and (tmp_path / "out" / "report.md").exists()
    # the worst run re-simulated gives the row's metric again, to the bit
    from mobman_pin.results.result import SimulationResult

    again = SimulationResult.load(tmp_path / "out" / "worst" / "PD.npz")
    m = again.metadata["metrics"]
    assert max(m["max_abs_ex"], m["max_abs_ey"]) == summary["variants"]["PD"]["max_abs_e"]["worst"]


def test_sweep_command_errors(tmp_path, capsys):
    path = write_sweep(tmp_path)
    cases = [
        (["sweep", str(tmp_path / "none.toml")], r"does not exist"),
        (
            [
                "sweep",
                str(path),
                "--out",
                str(tmp_path / "o"),
                "--scheduler",
                "tcp://127.0.0.1:9",
                "--connect-timeout",
                "1",
            ],
            r"cannot reach the Dask scheduler at tcp://127.0.0.1:9",
        ),
        (["sweep-report", str(tmp_path)], r"holds no sweep"),
        (
            ["sweep", str(path), "--out", str(tmp_path / "o2"), "--set", "duration=-1", "--workers", "0"],
            r"duration = -1: must be > 0",
        ),
    ]
    import re

    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and re.search(message, err), err
    with pytest.raises(SystemExit):
        main(["sweep", str(path), "--workers", "-1"])
    assert "expected 0 (serial) to 256" in capsys.readouterr().err


def test_the_shipped_sweep_validates():
    from mobman_pin.sweep import SWEEP_DIR

    sweep = load_sweep(SWEEP_DIR / "paper_robustness.toml")
    assert sweep.n_runs == 1500 and list(sweep.variants) == ["PD", "PD-DOB", "PD-DOB-QP"] and sweep.n_samples == 500
    assert sweep.base.sensors.enabled and sweep.base.actuators.limits == "urdf"
    scenario, info = sweep.scenario(1498)
    assert info["sample"] == 499 and info["variant"] == "PD-DOB"
    assert sweep.scenario(1499)[0].controller.allocation == "qp"
    assert scenario.sensors.seed == info["noise_seed"]
    assert 0.6 <= scenario.uncertainty.base_mass_scale <= 1.4


GRID = """
name = "grid"
scenario = "paper_impact"
[set]
duration = 0.3
metrics_start = 0.1
"disturbance.instants" = [0.1]
"disturbance.duration" = 0.05
"controller.kp" = 50.0
[grid]
"uncertainty.payload" = ["pi/8", 0.5]
"controller.kp" = [80, 120]
[variants]
PD = { "observer.form" = "off" }
PD-DOB = {}
"""


def test_rows_record_the_values_that_ran(tmp_path):
    """The rows hold the resolved scenario's values (an angle written pi/8
    as its number); [set] changes the base and the grid sets its key over
    it; and each row run again from its recorded values alone gives its
    metrics to the bit."""
    import math

    import tomllib

    from mobman_pin.scenario.experiment import run as run_scenario
    from mobman_pin.scenario.files import load_scenario, scenario_path, with_values

    path = tmp_path / "grid.toml"
    path.write_text(GRID)
    run(load_sweep(path), out=tmp_path / "out", workers=0)
    rows = read_rows(tmp_path / "out")
    assert len(rows) == 8 and all(r["status"] in COMPLETED for r in rows)
    assert {r["param.uncertainty.payload"] for r in rows} == {math.pi / 8, 0.5}
    assert {r["param.controller.kp"] for r in rows} == {80, 120}  # the grid's, not [set]'s 50
    raw = tomllib.loads(GRID)
    base = with_values(load_scenario(scenario_path(raw["scenario"])), raw["set"])
    for row in rows[::3]:
        params = {k[len("param.") :]: v for k, v in row.items() if k.startswith("param.")}
        again = run_scenario(with_values(base, {**params, **raw["variants"][row["variant"]]}))
        m = again.metadata["metrics"]
        assert max(m["max_abs_ex"], m["max_abs_ey"]) == row["max_abs_e"] and m["rms_norm"] == row["rms_norm"]


def test_grid_points_are_decoded_from_the_index(tmp_path, monkeypatch):
    """A run's grid point comes from its index digit by digit, in product
    order, without listing the grid: a million-point grid's last point costs
    no more memory than its first; the plan is a generator."""
    import inspect
    import itertools
    import tracemalloc

    import tomllib

    from mobman_pin.sweep import plan, sweep_from_dict

    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", "100G")
    raw = tomllib.loads(GRID)
    raw["grid"] = {
        "uncertainty.payload": [0.0, 0.5, 1.0],
        "controller.kp": [60.0, 80.0, 100.0, 120.0],
        "controller.kd": [50.0, 70.0],
    }
    small = sweep_from_dict(raw, tmp_path / "small.toml")
    points = list(itertools.product(*raw["grid"].values()))
    assert small.n_samples == len(points) == 24
    for sample, point in enumerate(points):
        assert small.grid_point(sample) == dict(zip(raw["grid"], point))
    raw["grid"] = {
        key: [low + i for i in range(10)]
        for key, low in [
            ("controller.kp", 50.0),
            ("controller.kd", 50.0),
            ("uncertainty.payload", 0.0),
            ("reference.radius", 1.0),
            ("disturbance.amplitude", 1.0),
            ("disturbance.duration", 0.01),
        ]
    }
    large = sweep_from_dict(raw, tmp_path / "large.toml")
    assert large.n_samples == 10**6
    tracemalloc.start()
    last = large.sampled(10**6 - 1)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert last["parameters"] == {key: values[-1] for key, values in raw["grid"].items()}
    assert peak < 100_000, peak
    runs = plan(large)
    assert inspect.isgenerator(runs) and next(runs)[1]["run"] == 0


def test_the_rows_are_estimated_before_anything_runs(tmp_path, monkeypatch):
    from mobman_pin.common.budget import MemoryBudgetError
    from mobman_pin.sweep import PARAMETER_BYTES, ROW_BYTES

    path = write_sweep(tmp_path)
    path.write_text(path.read_text().replace("samples = 6", "samples = 1000"))
    needed = 2000 * (ROW_BYTES + 3 * PARAMETER_BYTES)
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", str(needed - 1))
    with pytest.raises(MemoryBudgetError, match=r"the rows of 2000 runs .*use fewer samples"):
        load_sweep(path)
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", str(needed))
    assert load_sweep(path).n_runs == 2000


def test_workers_are_capped_by_cores_and_memory(tmp_path, capsys, monkeypatch):
    from mobman_pin.sweep import WORKER_BYTES, worker_count

    cores = os.cpu_count()
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", str(100 * WORKER_BYTES))
    assert worker_count(None) == (cores, "")
    assert worker_count(256)[0] == cores and f"{cores} cores" in worker_count(256)[1]
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", str(WORKER_BYTES))
    workers, why = worker_count(256)
    assert workers == 1 and "holds 1 at about 512.0 MB per worker" in why
    path = write_sweep(tmp_path)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "256", "--quiet", "--no-worst"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mobman: note: {why}"]
    assert len(read_rows(tmp_path / "out")) == 12


def test_a_folder_holds_one_sweep(tmp_path):
    """sweep.json records the sweep's identity; another sweep is refused
    with both names and identities, and the folder is left as it was."""
    from mobman_pin.exceptions import MobmanError
    from mobman_pin.sweep import read_sweep

    first = load_sweep(write_sweep(tmp_path, duration=0.2))
    other = load_sweep(write_sweep(tmp_path, duration=0.2, seed=12))
    out = tmp_path / "out"
    run(first, out=out, workers=0)
    assert read_sweep(out).identity == first.identity != other.identity
    assert not (out / LOCK_FILE).exists()  # a finished sweep leaves no lock behind
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(
        MobmanError,
        match=rf"holds sweep 'small' \({first.identity}\), not this one, "
        rf"'small' \({other.identity}\)",
    ):
        run(other, out=out, workers=0)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    shutil.copy(write_sweep(tmp_path, duration=0.2), moved / "small.toml")
    again = load_sweep(moved / "small.toml")  # the same sweep read from another path resumes
    assert again.source != first.source and run(again, out=out, workers=0)["computed"] == 0


@pytest.mark.slow
def test_two_sweeps_started_into_one_folder(tmp_path):
    """Two real mobman sweep processes into one folder: the second is
    refused while the first holds the folder's lock; the folder's rows and
    sweep.json are the first's."""
    import time

    from mobman_pin.sweep import plan, read_sweep

    first, second = write_sweep(tmp_path, duration=3.0), tmp_path / "second.toml"
    second.write_text(first.read_text().replace("seed = 11", "seed = 12"))
    out = tmp_path / "out"
    python = {**os.environ, "MOBMAN_PIN_CORE": "off"}  # Python runs: about 1 s each
    command = [
        sys.executable,
        "-m",
        "mobman_pin",
        "sweep",
        "--out",
        str(out),
        "--workers",
        "0",
        "--quiet",
        "--no-worst",
    ]
    holder = subprocess.Popen(
        command + [str(first)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=python
    )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and holder.poll() is None:
            lock = out / LOCK_FILE
            if lock.exists() and lock.read_text().strip() == f"pid {holder.pid} (mobman sweep)":
                break
            time.sleep(0.05)
        refused = subprocess.run(command + [str(second)], capture_output=True, text=True, timeout=120, env=python)
        assert holder.poll() is None, ("the first sweep ended before the second started", refused.stderr)
    finally:
        # stopped by its id, among its runs: 8 s of CPU is its imports and a few
        # of its twelve Python runs (1 to 3 s each), on a fast machine or a slow one
        signal_when_busy(holder, signal.SIGTERM, cpu=8.0)
        _, err = holder.communicate(timeout=60)
    assert refused.returncode == 2, refused.stderr
    lines = refused.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(
        rf"mobman: error: {out} is in use by another process: "
        rf"pid {holder.pid} \(mobman sweep\) holds {out}/{LOCK_FILE}; wait for it to end",
        lines[0],
    ), lines
    assert holder.returncode == 143, err
    sweep = load_sweep(first)
    assert read_sweep(out).identity == sweep.identity
    digests = {r["run"]: r["digest"] for _, r in plan(sweep)}
    rows = read_rows(out)
    assert rows and all(digests[r["run"]] == r["digest"] for r in rows)


def test_the_scheduler_help_says_it_runs_pickled_code(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "runs pickled code" in text and "connect only to a scheduler you trust" in text


def test_a_sweep_name_leaves_room_for_every_run_index(tmp_path):
    """Runs are named NAME_00042: a name that is a file name for 100,000 runs
    is one character too long for a million."""
    from mobman_pin.exceptions import ParameterError

    path = write_sweep(tmp_path)
    text = path.read_text().replace('name = "small"', f'name = "{"s" * 94}"')
    path.write_text(text.replace("samples = 6", "samples = 50000"))
    assert load_sweep(path).scenario(99_999)[0].name == "s" * 94 + "_99999"
    path.write_text(text.replace("samples = 6", "samples = 500000"))
    with pytest.raises(ParameterError, match=r"name = 's{94}': must be 1-93 letters"):
        load_sweep(path)


def test_a_runs_status_comes_from_the_exception_type(tmp_path, monkeypatch):
    """A SimulationError is "diverged", with its partial result's metrics
    and backend, whatever its message says; any other MobmanError is
    "error" with no metrics, even one whose message says "diverged"."""
    import math
    from types import SimpleNamespace

    from mobman_pin.exceptions import ParameterError, SimulationError
    from mobman_pin.scenario import experiment
    from mobman_pin.sweep import plan, run_one

    table_, info = next(plan(load_sweep(write_sweep(tmp_path))))
    metrics = {"max_abs_ex": 0.5, "max_abs_ey": 0.25, "rms_norm": 0.125, "torque_noise": 1.0, "peak_tau": [2.0, 3.0]}
    partial = SimpleNamespace(metadata={"metrics": metrics}, backend="compiled", partial=True)
    raised = {"error": None}

    def fake_run(scenario, robot=None, theta_star=None):
        raise raised["error"]

    monkeypatch.setattr(experiment, "run", fake_run)
    raised["error"] = SimulationError("the controller returned non-finite torques at t = 0.1 s", 0.1, "tau", partial)
    row = run_one(table_, info)
    assert (row["status"], row["backend"], row["max_abs_e"], row["peak_tau"]) == ("diverged", "compiled", 0.5, 3.0)
    assert row["message"] == "the controller returned non-finite torques at t = 0.1 s"
    raised["error"] = SimulationError("the simulation diverged at t = 0.2 s: q", 0.2, "q")  # no partial result
    row = run_one(table_, info)
    assert row["status"] == "diverged" and row["backend"] == "" and math.isnan(row["max_abs_e"])
    raised["error"] = ParameterError("observer.bandwidth", 1e9, "a bandwidth the run has not diverged at")
    row = run_one(table_, info)
    assert row["status"] == "error" and "diverged" in row["message"] and math.isnan(row["max_abs_e"])


def test_dask_tasks_hold_several_runs_and_shrink_as_the_sweep_ends(tmp_path):
    """A task holds RUNS_PER_TASK runs while more than a window of such tasks
    is left, then fewer, down to one; a task's rows are its runs' rows."""
    from mobman_pin.sweep import plan, run_one
    from mobman_pin.sweep.runner import RUNS_PER_TASK, run_batch, task_size

    window = 8
    assert RUNS_PER_TASK > 1
    assert task_size(1000, window) == RUNS_PER_TASK
    assert task_size(window * RUNS_PER_TASK, window) == RUNS_PER_TASK
    assert task_size(window * 3 - 1, window) == 3 and task_size(window, window) == 1
    assert task_size(1, window) == 1 and task_size(0, window) == 1
    left, sizes = 1000, []
    while left > 0:
        sizes.append(task_size(left, window))
        left -= sizes[-1]
    assert sum(sizes) == 1000 and sizes == sorted(sizes, reverse=True) and sizes[-window:] == [1] * window
    items = [item for _, item in zip(range(3), plan(load_sweep(write_sweep(tmp_path))))]
    rows = run_batch(items)
    assert [{k: r[k] for k in KEYS} for r in rows] == [{k: r[k] for k in KEYS} for r in (run_one(*i) for i in items)]


def test_a_workers_cached_robot_gives_the_rows_of_runs_that_load_it_anew(tmp_path):
    """Runs one after another in one process (its robot loaded and its arm's
    optimum searched once) give, to the bit, the rows of the same runs each
    in a fresh process's state (both caches emptied before it)."""
    from mobman_pin.sweep import plan, run_one
    from mobman_pin.sweep import runner as sweep_run

    items = list(plan(load_sweep(write_sweep(tmp_path))))[:6]  # both variants, three samples
    sweep_run.clear_caches()
    cached = [run_one(*item) for item in items]
    assert sweep_run.cached_robot.cache_info().misses == 1 and sweep_run.cached_robot.cache_info().hits >= 5
    fresh = []
    for item in items:
        sweep_run.clear_caches()
        fresh.append(run_one(*item))
    assert all(row["status"] in COMPLETED for row in cached)
    drop = {"wall_time_s"}  # NaN (a rolling run's slip) as text: equal to itself
    assert [{k: "nan" if v != v else v for k, v in r.items() if k not in drop} for r in cached] == [
        {k: "nan" if v != v else v for k, v in r.items() if k not in drop} for r in fresh
    ]


def test_an_edited_urdf_is_loaded_anew_by_a_worker(tmp_path):
    import mobman_pin as mp
    from mobman_pin.scenario.files import RobotSpec
    from mobman_pin.sweep.runner import cached_robot, urdf_digest

    urdf = tmp_path / "robot.urdf"
    text = mp.paper_robot_urdf().read_text()
    urdf.write_text(text)
    spec = RobotSpec(urdf=str(urdf))
    before = cached_robot(spec, urdf_digest(spec))
    assert cached_robot(spec, urdf_digest(spec)) is before
    mass = re.search(r'<mass value="([0-9.]+)"', text)
    assert mass is not None
    urdf.write_text(text.replace(mass.group(0), f'<mass value="{2 * float(mass.group(1))}"', 1))
    after = cached_robot(spec, urdf_digest(spec))
    assert after is not before
    masses = [sum(i.mass for i in robot.model.inertias) for robot in (before, after)]
    assert masses[1] == pytest.approx(masses[0] + float(mass.group(1)))
    assert urdf_digest(RobotSpec(urdf=str(tmp_path / "missing.urdf"))) == ""


def test_a_urdf_edited_while_the_sweep_runs_makes_an_error_row_not_a_row_of_another_robot(tmp_path):
    import mobman_pin as mp
    from mobman_pin.sweep import sweep_from_dict
    from mobman_pin.sweep.runner import run_one

    urdf = tmp_path / "robot.urdf"
    urdf.write_text(mp.paper_robot_urdf().read_text())
    sweep = sweep_from_dict(
        {"scenario": "paper_impact", "set": {"duration": 0.05, "robot.urdf": str(urdf)}}, tmp_path / "s.toml"
    )
    table, planned = sweep.planned(0)
    assert planned["urdf_sha256"] == sweep.urdfs[str(urdf)] != ""
    urdf.write_text(urdf.read_text() + "\n<!-- edited after the plan -->\n")
    row = run_one(table, planned)
    assert row["status"] == "error" and re.search(
        r"the URDF .*robot.urdf changed while the sweep ran \(SHA-256 [0-9a-f]{12} recorded, [0-9a-f]{12} now\)",
        row["message"],
    )


def test_sensitivity_table_says_no_run_for_an_empty_third():
    """Samples at both ends of a range and none in its middle third."""
    import numpy as np

    from mobman_pin.sweep.report import sensitivity, sensitivity_table

    rows = [
        {"variant": "PD", "status": "ok", "max_abs_e": e, "param.payload": x}
        for x, e in ((0.0, 0.001), (0.1, 0.002), (0.9, 0.05), (1.0, 0.08))
    ]
    sens = sensitivity(rows, ["payload"], 0.01)
    assert np.isnan(sens["PD"]["payload"]["within_tolerance_by_third"][1])
    assert "| 100 %, no run, 0 % |" in sensitivity_table(sens, 0.01)


def test_the_users_set_wins_over_the_sweep_files_set(tmp_path):
    """--set is applied last: over the sweep's [set] as over the base file."""
    from mobman_pin.sweep import load_sweep

    path = tmp_path / "s.toml"
    path.write_text(
        'name = "s"\nscenario = "paper_impact"\nsamples = 1\n[set]\nduration = 30.0\n'
        '[parameters]\n"uncertainty.payload" = { uniform = [0.0, 1.0] }\n'
    )
    assert load_sweep(path).base.timing.duration == 30.0
    assert load_sweep(path, ["duration=0.5"]).base.timing.duration == 0.5
    assert load_sweep(path, ["metrics_start=0.1"]).base.timing.duration == 30.0  # [set] still holds elsewhere


def test_a_qp_variants_worst_run_says_where_its_qp_held_a_bound(tmp_path):
    """The QP's torque never exceeds a limit, so its worst run's line says
    per joint how often the QP held a bound instead."""
    pytest.importorskip("proxsuite")
    from mobman_pin.sweep.report import report

    text = SWEEP.format(duration=0.3).replace("samples = 6", "samples = 1")
    variants = 'PD = { "observer.form" = "off" }\nPD-DOB = {}'
    assert variants in text
    qp = 'QP = { "controller.allocation" = "qp", "actuators.limits" = [3.0, 3.0, 3.0, 3.0] }'
    path = tmp_path / "qp.toml"
    path.write_text(text.replace(variants, qp))
    run(load_sweep(path), out=tmp_path / "out", workers=0)
    summary = report(tmp_path / "out")
    held = summary["variants"]["QP"]["worst_run_saturation"]["share_of_samples_at_a_qp_bound"]
    assert len(held) == 4 and max(held) > 0
    assert "Its QP (bounds -3..3, -3..3, -3..3, -3..3 N m) holds one in " in summary["table"]


def test_every_variant_gets_its_own_curve_style():
    """The report's figures draw each variant: ten colors, then the same
    dashed and dotted (a sweep of eight control laws lost four curves when
    the colors ran out)."""
    from mobman_pin.results.plots import styles

    assert len(set(styles(30))) == 30 and len(styles(8)) == 8


@pytest.mark.parametrize(
    "item, message",
    [
        (
            "uncertainty.payload=0.5",
            r"sweeps 'uncertainty.payload', so every run sets it and the --set would be ignored",
        ),
        ("observer.form=off", r"variant 'PD' sets 'observer.form' over the base, so the --set would be ignored"),
        ("controller.allocation=qp", r"variant 'PD-DOB-QP' sets 'controller.allocation' over the base"),
    ],
)
def test_a_set_the_sweep_would_ignore_is_refused(item, message, tmp_path, capsys):
    """A --set on a swept key, or on a key a variant sets, would be ignored
    in the runs that set it (issue 29, item 8): one line, exit 2, nothing run."""
    out = tmp_path / "sweep"
    assert main(["sweep", "paper_robustness", "--samples", "2", "--out", str(out), "--set", item]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mobman: error: --set {item}: ") and re.search(message, err[0]), err
    assert not out.exists()


@pytest.mark.parametrize("key", ["controller.law", "controller.kind"])
def test_a_set_that_makes_two_variants_one_is_refused(key, tmp_path, capsys):
    """--set controller.law=pid (or the deprecated kind) on a sweep whose PD
    and PD-DOB differ by the observer alone runs both without it: their rows
    were identical under two names (issue 29, item 8). One line, exit 2, nothing run."""
    out = tmp_path / "sweep"
    assert main(["sweep", "paper_robustness", "--samples", "2", "--out", str(out), "--set", f"{key}=pid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert re.fullmatch(
        r"mobman: error: \S*paper_robustness\.toml: the variants 'PD' and 'PD-DOB' run the same scenario with "
        rf"--set {key}=pid: their rows would be one controller under two names",
        err,
    ), err
    assert not out.exists()


def test_a_set_on_a_key_nobody_sweeps_still_applies(tmp_path):
    from mobman_pin.sweep import sweep_from_dict

    raw = {"scenario": "paper_impact", "samples": 1, "parameters": {"uncertainty.payload": {"uniform": [0.0, 1.0]}}}
    sweep = sweep_from_dict(raw, tmp_path / "s.toml", ["duration=2"])
    assert sweep.base.timing.duration == 2.0
