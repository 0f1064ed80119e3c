"""Sweeps on real Dask processes on loopback: the same rows serially, on a
LocalCluster and on a scheduler with two worker processes; a killed worker;
interrupt and resume; seeds; bad sweep files."""

import os
import signal
import socket
import subprocess
import sys

import pytest

pytest.importorskip("dask.distributed")
pytest.importorskip("pyarrow")

from mobman_pin.cli import main  # noqa: E402
from mobman_pin.sweep import load_sweep, read_rows, run  # noqa: E402
from processes import listening_sockets, signal_when_busy, wait_gone  # noqa: E402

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

KEYS = ("run", "sample", "variant", "digest", "status", "max_abs_e", "max_abs_ex", "max_abs_ey", "rms_norm",
        "torque_noise", "peak_tau", "param.uncertainty.payload", "param.uncertainty.base_mass_scale",
        "param.disturbance.amplitude")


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
    assert len(rows) == 12 and all(r["status"] == "ok" for r in rows)
    return rows


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real scheduler and two worker processes (each under its nanny), on loopback."""
    dask = [sys.executable, "-m", "dask"]  # the dask command of this Python, PATH or not
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    common = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    scheduler = subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--dashboard-address", "127.0.0.1:0"], **common)
    workers = [subprocess.Popen([*dask, "worker", address, "--nworkers", "1", "--nthreads", "1",
                                 "--host", "127.0.0.1", "--dashboard-address", "127.0.0.1:0", "--name", f"w{i}"], **common)
               for i in range(2)]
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


def test_a_real_cluster_gives_the_serial_rows_to_the_bit(tmp_path, serial_rows, dask_cluster):
    client, scheduler, workers = dask_cluster
    for pid in (scheduler.pid, *[w.pid for w in workers]):
        assert all(address == "127.0.0.1" for address, _, _ in listening_sockets(pid))
    summary = run(load_sweep(write_sweep(tmp_path)), client=client, out=tmp_path / "out")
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
    finally:
        close_cluster(client)
    assert summary["computed"] == 12
    assert table(tmp_path / "out") == serial_rows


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
    assert all(row["status"] == "ok" for row in read_rows(tmp_path / "out"))
    client.wait_for_workers(2, timeout=60)  # the nanny brought it back for the tests after this one


def test_interrupt_and_resume_compute_only_the_missing_runs(tmp_path, python_only):
    path = write_sweep(tmp_path, duration=3.0)  # about 10 s of Python runs: SIGTERM lands among them
    out = tmp_path / "out"
    python = {**os.environ, "MOBMAN_PIN_CORE": "off"}
    proc = subprocess.Popen([sys.executable, "-m", "mobman_pin", "sweep", str(path), "--out", str(out),
                             "--workers", "0", "--quiet", "--no-worst"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=python)
    signal_when_busy(proc, signal.SIGTERM, cpu=4.0)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    kept = read_rows(out)
    assert 0 < len(kept) < 12, len(kept)
    done = subprocess.run([sys.executable, "-m", "mobman_pin", "sweep", str(path), "--out", str(out),
                           "--workers", "0", "--quiet", "--no-worst"], capture_output=True, text=True, timeout=300,
                          env=python)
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


@pytest.mark.parametrize("change, message", [
    (('samples = 6', 'samples = 6\nsampels = 3'), r"unknown key 'sampels' \(did you mean 'samples'\?\)"),
    (('{ uniform = [0.0, 1.0] }', '{ uniform = [1.0, 0.0] }'), r"uncertainty.payload.*needs low < high"),
    (('{ uniform = [0.0, 1.0] }', '{ uniform = [0.0] }'), r"uniform takes two finite numbers"),
    (('{ normal = [1.0, 0.1] }', '{ gauss = [1.0, 0.1] }'), r"unknown distribution 'gauss'"),
    (('samples = 6', 'samples = -3'), r"samples = -3: expected a whole number >= 1"),
    (('samples = 6', 'samples = 6\n[grid]\n"uncertainty.payload" = [0.0, 1.0]'), r"a \[grid\] and samples"),
    (('"uncertainty.payload"', '"uncertainty.paylod"'), r"uncertainty.paylod: unknown key"),
    (('{ uniform = [0.0, 1.0] }', '{ uniform = [-1.0, 1.0] }'), r"uncertainty.payload = -1.0: must be >= 0"),
    (('scenario = "paper_impact"', 'scenario = "paper_impakt"'), r"did you mean 'paper_impact'"),
    (('seed = 11', 'seed = -1'), r"seed = -1"),
    (('PD = {', '"../PD" = {'), r"variant = '../PD': must be 1-100 letters"),
    (('name = "small"', 'name = "a/b"'), r"name = 'a/b': must be 1-94 letters"),
])
def test_bad_sweep_files_name_the_key(tmp_path, capsys, change, message):
    import re

    path = write_sweep(tmp_path)
    path.write_text(path.read_text().replace(*change))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "0"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "out").exists()


def test_the_report_names_the_worst_runs(tmp_path, serial_rows):
    from mobman_pin.sweep_report import report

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
    from mobman_pin.results import SimulationResult

    again = SimulationResult.load(tmp_path / "out" / "worst" / "PD.npz")
    m = again.metadata["metrics"]
    assert max(m["max_abs_ex"], m["max_abs_ey"]) == summary["variants"]["PD"]["max_abs_e"]["worst"]


def test_sweep_command_errors(tmp_path, capsys):
    path = write_sweep(tmp_path)
    cases = [
        (["sweep", str(tmp_path / "none.toml")], r"does not exist"),
        (["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9",
          "--connect-timeout", "1"], r"cannot reach the Dask scheduler at tcp://127.0.0.1:9"),
        (["sweep-report", str(tmp_path)], r"holds no sweep"),
        (["sweep", str(path), "--out", str(tmp_path / "o2"), "--set", "duration=-1", "--workers", "0"],
         r"duration = -1: must be > 0"),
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
    assert sweep.n_runs == 1000 and list(sweep.variants) == ["PD", "PD-DOB"] and sweep.n_samples == 500
    assert sweep.base.sensors.enabled and sweep.base.actuators.limits == "urdf"
    scenario, info = sweep.scenario(999)
    assert info["sample"] == 499 and info["variant"] == "PD-DOB"
    assert scenario.sensors.seed == info["noise_seed"]
    assert 0.6 <= scenario.uncertainty.base_mass_scale <= 1.4
