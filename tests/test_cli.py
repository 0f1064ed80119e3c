"""The command line: exit codes, messages, partial results, atomic outputs."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from processes import signal_when_busy

from mobman_pin import __version__
from mobman_pin.cli import main
from mobman_pin.results.result import SimulationResult

SHORT = """
name = "short"
duration = 0.5
metrics_start = 0.1
[disturbance]
kind = "vibratory"
"""


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_help_and_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and __version__ in capsys.readouterr().out
    for command in ("reproduce", "simulate", "compare", "info", "animate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "example:" in capsys.readouterr().out


def test_info_help_examples_run_as_written(capsys):
    import shlex

    from mobman_pin.cli import EPILOG

    examples = [line.strip() for line in EPILOG["info"].splitlines()[1:]]
    assert len(examples) == 3
    for line in examples:
        assert main(shlex.split(line)[1:]) == 0, line
        assert "M~ = S^T M S" in capsys.readouterr().out


def test_simulate_writes_result_csv_and_summary(tmp_path, capsys):
    out = tmp_path / "runs"
    assert main(["simulate", str(write(tmp_path, SHORT)), "--out", str(out), "--quiet"]) == 0
    result = SimulationResult.load(out / "short.npz")
    assert len(result) == 501 and not result.partial
    summary = json.loads((out / "short.json").read_text())
    assert summary["scenario"]["duration"] == 0.5 and summary["versions"]["pinocchio"]
    assert summary["metrics"]["max_abs_ex"] > 0 and summary["wall_time_s"] > 0
    header = (out / "short.csv").read_text().splitlines()[0]
    assert header.startswith("t,ee_x,ee_y,ee_z,ee_des_x,ee_des_y,ee_des_z,tau_right_wheel_joint")
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))
    printed = capsys.readouterr().out
    assert "short (pd): max |e_x|" in printed
    assert f"torque noise {summary['metrics']['torque_noise']:.3f} N m" in printed


def test_simulate_names_the_law_and_the_qps_saturation(tmp_path, capsys):
    pytest.importorskip("proxsuite")
    argv = ["simulate", "physical_impact", "--out", str(tmp_path), "--quiet", "--set", "duration=1"]
    assert main([*argv, "--set", "metrics_start=0.5", "--set", "controller.allocation=qp"]) == 0
    printed = capsys.readouterr().out
    assert "physical_impact (pd with qp): max |e_x|" in printed and "the QP at a bound" in printed


def test_user_errors_exit_2_with_one_line(tmp_path, capsys):
    bad = write(tmp_path, "duraton = 5\n")
    assert main(["simulate", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "did you mean 'duration'" in err and "Traceback" not in err


def test_set_overrides_are_validated(tmp_path, capsys):
    path = write(tmp_path, SHORT)
    assert main(["simulate", str(path), "--set", "controller.kp=-1", "--out", str(tmp_path)]) == 2
    assert "controller.kp = -1: must be > 0" in capsys.readouterr().err


def test_singular_initial_arm(tmp_path, capsys):
    path = write(tmp_path, SHORT + "[initial]\narm = [0.3, 0.0]\n")
    assert main(["simulate", str(path), "--out", str(tmp_path)]) == 2
    assert "Phi_r is singular" in capsys.readouterr().err


def test_missing_urdf_in_scenario(tmp_path, capsys):
    path = write(tmp_path, SHORT + f'[robot]\nurdf = "{tmp_path / "none.urdf"}"\n')
    assert main(["simulate", str(path), "--out", str(tmp_path)]) == 2
    assert "none.urdf: no such file" in capsys.readouterr().err


def test_output_folder_that_cannot_be_written(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["simulate", str(write(tmp_path, SHORT)), "--out", str(blocker / "runs"), "--quiet"]) == 2
    assert "cannot write to" in capsys.readouterr().err


def test_blow_up_stops_with_time_and_quantity_and_saves_partial(tmp_path, capsys):
    # gains far beyond what a 10 ms sample can hold: the loop diverges
    text = SHORT.replace("duration = 0.5", "duration = 2.0\ndt_control = 1e-2\ndt_plant = 1e-3")
    text += '[controller]\nkp = 1e6\nkd = 5e3\n[observer]\nform = "off"\n'
    out = tmp_path / "runs"
    assert main(["simulate", str(write(tmp_path, text)), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mobman: error: the simulation diverged at t = ")
    assert err[0].endswith(f"partial result saved to {out / 'short_partial.npz'}")
    partial = SimulationResult.load(out / "short_partial.npz")
    assert partial.partial and 0 < len(partial) < 201


def test_debug_shows_the_traceback(tmp_path, capsys):
    assert main(["--debug", "simulate", str(tmp_path / "none.toml")]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_info_prints_the_reduced_model(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "M~ = S^T M S" in out and "E~ = identity" in out
    assert re.search(r"^loop: (compiled core available|python only) \(.+\)$", out, re.M)


def test_compare_prints_one_table(tmp_path, capsys):
    a = write(tmp_path, SHORT, "a.toml")
    b = write(tmp_path, SHORT.replace('"short"', '"short_pd"') + '[observer]\nform = "off"\n', "b.toml")
    assert main(["compare", str(a), str(b), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| short | pd | momentum |" in out and "| short_pd | pd | off |" in out


def interrupt_when_busy(proc, signum=signal.SIGINT):
    signal_when_busy(proc, signum)
    return proc.communicate(timeout=60)


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_saves_a_partial_result(tmp_path, signum, status):
    long = write(tmp_path, SHORT.replace("duration = 0.5", "duration = 600.0"))
    out = tmp_path / "runs"
    # the Python loop: its 600 s run is surely underway when the signal lands
    # (tests/test_core.py interrupts compiled runs)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "simulate",
            str(long),
            "--out",
            str(out),
            "--quiet",
            "--backend",
            "python",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    _, err = interrupt_when_busy(proc, signum)
    assert proc.returncode == status, err
    assert "partial result saved to" in err
    partial = SimulationResult.load(out / "short_partial.npz")
    assert partial.partial and "interrupted" in partial.message
    assert 10 < len(partial) < 600001
    assert json.loads((out / "short_partial.json").read_text())["partial"] is True
    assert np.all(np.isfinite(partial.q))


def test_sigterm_stops_reproduce_and_keeps_the_partial_run(tmp_path):
    out = tmp_path / "results"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "reproduce",
            "--out",
            str(out),
            "--quiet",
            "--no-html",
            "--workers",
            "1",
            "--set",
            "duration=600",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MOBMAN_PIN_CORE": "off"},
    )  # every run in this process (whose CPU signal_when_busy watches), on the Python loop: surely underway
    _, err = interrupt_when_busy(proc, signal.SIGTERM)
    assert proc.returncode == 143, err
    assert SimulationResult.load(out / "runs" / "vibratory_pd_partial.npz").partial
    assert not (out / "results.md").exists()  # no table from an incomplete job


@pytest.mark.parametrize("signum, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stopped_compare_says_what_its_table_holds_and_what_is_saved(tmp_path, signum, status):
    """compare stopped during its second run: the table holds the first,
    and stderr says so and that nothing is saved without --out (it said
    "every result computed before it is saved")."""
    short = write(tmp_path, SHORT)
    long = write(tmp_path, SHORT.replace("duration = 0.5", "duration = 600.0").replace('"short"', '"long"'), "l.toml")
    proc = subprocess.Popen(
        [sys.executable, "-m", "mobman_pin", "compare", str(short), str(long), "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MOBMAN_PIN_CORE": "off"},
    )  # the Python loop: the 600 s run is surely underway
    out, err = interrupt_when_busy(proc, signum)
    assert proc.returncode == status, err
    assert "| short |" in out and "| long |" not in out
    assert "degraded: short: " in out  # the completed run's reason, as a whole table gives it
    line = err.strip().splitlines()[-1]
    assert line == (
        f"mobman: stopped by {signum.name} during long: the table holds the 1 of 2 runs completed before it; "
        "nothing is saved"
    ), err


def test_a_second_signal_while_saving_loses_nothing(tmp_path):
    """The second Ctrl-C lands while the partial result is being written
    (its temporary folder exists): the file is still written whole, and the
    message that says so comes after it is on disk."""
    long = write(tmp_path, SHORT.replace("duration = 0.5", "duration = 600.0"))
    out = tmp_path / "runs"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "simulate",
            str(long),
            "--out",
            str(out),
            "--quiet",
            "--backend",
            "python",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    signal_when_busy(proc, signal.SIGINT, cpu=6.0)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None and not list(out.glob(".short_partial.*")):
        time.sleep(0.001)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert SimulationResult.load(out / "short_partial.npz").partial
    assert "already stopping" in err and err.index("already stopping") < err.index("partial result saved to")
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))


def test_output_folder_is_checked_before_running(tmp_path):
    """A folder that cannot be made is refused at once, not after a 600 s run."""
    long = write(tmp_path, SHORT.replace("duration = 0.5", "duration = 600.0"))
    (tmp_path / "file").write_text("not a folder")
    started = time.monotonic()
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "simulate",
            str(long),
            "--out",
            str(tmp_path / "file" / "runs"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and "cannot write to" in done.stderr and "Traceback" not in done.stderr
    assert time.monotonic() - started < 30


def test_a_full_disk_names_the_file_and_leaves_no_temporary(tmp_path):
    """Writes beyond 20 kB fail (RLIMIT_FSIZE, as a full disk would): one
    line naming the file and the cause, exit 2, no file half-written."""
    import resource

    def small_disk():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # fail the write instead of killing the process
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    out = tmp_path / "runs"
    done = subprocess.run(
        [sys.executable, "-m", "mobman_pin", "simulate", str(write(tmp_path, SHORT)), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=small_disk,
    )
    assert done.returncode == 2, done.stderr
    assert re.search(r"cannot write .*short\.npz: File too large; nothing was written", done.stderr)
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert list(out.iterdir()) == []


@pytest.fixture(scope="module")
def serial_reproduction(tmp_path_factory):
    """(folder, summary) of the whole job at 0.5 s per run, every run in this
    process (tests/test_slip.py has MuJoCo's section), made once for the
    tests that read it (one xdist group: they run in one worker)."""
    from mobman_pin.studies.reproduce import reproduce

    folder = tmp_path_factory.mktemp("serial_reproduction")
    return folder, reproduce(folder, ["duration=0.5"], html=False, mujoco=False, workers=1)


@pytest.mark.slow
@pytest.mark.xdist_group("serial_reproduction")
def test_reproduce_writes_both_tables_and_the_tuning_study(serial_reproduction):
    """The whole job at 0.5 s per run: the paper's table, the physical robot's,
    the tuning study with its figure."""
    from mobman_pin.studies.reproduce import results_table

    tmp_path, summary = serial_reproduction
    text = results_table(summary)
    assert text.startswith("**This reproduction ran with --set duration=0.5.** The captions below state")
    assert "The paper's setting" in text and "With a physical robot's sensors and actuators" in text
    assert "| PD-DOB tuned |" in text and "Observer tuning on `physical_impact`" in text
    assert "Control laws tuned on `physical_impact`" in text and "| TIAGo | super_twisting |" in text
    assert "the comparison below ran the shipped gains" in text or "are this study's choice" in text
    assert (tmp_path / "tuning.png").stat().st_size > 10_000 and (tmp_path / "physical_tracking_errors.png").exists()
    study = json.loads((tmp_path / "tuning.json").read_text())
    assert len(study["points"]) == 14 and set(study["best"]) == {"1", "2"}
    assert (tmp_path / "results.md").read_text().strip() == text.strip()


def tables(folder):
    """The tables a reproduction wrote, without its wall time (the one line that differs between two runs)."""
    text = (folder / "results.md").read_text()
    return re.sub(r"^Wall time .* s\.$", "", text, flags=re.M), (folder / "tuning.md").read_text()


@pytest.mark.slow
@pytest.mark.xdist_group("serial_reproduction")
def test_parallel_reproduce_writes_the_serial_tables(tmp_path, serial_reproduction):
    """Two worker processes write the tables one process writes, byte for
    byte (the wall time aside), and the same runs and rows."""
    from mobman_pin.studies.reproduce import reproduce

    serial_folder, serial = serial_reproduction
    parallel = reproduce(tmp_path / "parallel", ["duration=0.5"], html=False, mujoco=False, workers=2)
    assert tables(serial_folder) == tables(tmp_path / "parallel")
    assert "The paper's setting" in tables(tmp_path / "parallel")[0]

    def rows(summary):
        return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in summary["rows"]]

    assert rows(serial) == rows(parallel) and len(rows(parallel)) == 9
    assert sorted(p.name for p in serial_folder.rglob("*.png")) == sorted(
        p.name for p in (tmp_path / "parallel").rglob("*.png")
    )
    for name in serial["runs"]:
        a = SimulationResult.load(serial_folder / "runs" / f"{name}.npz")
        b = SimulationResult.load(tmp_path / "parallel" / "runs" / f"{name}.npz")
        assert np.array_equal(a.q, b.q) and np.array_equal(a.tau_commanded, b.tau_commanded)


def group_members(pgid):
    """The live processes of a process group (from /proc)."""
    from pathlib import Path

    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


@pytest.mark.slow
@pytest.mark.parametrize(
    "signum, status, group", [(signal.SIGTERM, 143, False), (signal.SIGINT, 130, True)], ids=["sigterm", "ctrl-c"]
)
def test_a_signal_stops_a_parallel_reproduce_keeps_its_runs_and_leaves_no_process(tmp_path, signum, status, group):
    """SIGTERM to the command alone, or SIGINT to its whole process group
    (Ctrl-C): both workers' runs underway are saved partial, no table is
    written, and no process of the group is left."""
    from processes import cpu_seconds, process_tree

    out = tmp_path / "results"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mobman_pin",
            "reproduce",
            "--out",
            str(out),
            "--quiet",
            "--no-html",
            "--workers",
            "2",
            "--set",
            "duration=600",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MOBMAN_PIN_CORE": "off"},  # the Python loop: both runs surely underway
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline and proc.poll() is None:
        workers = [pid for pid in process_tree(proc.pid) if pid != proc.pid]
        try:
            busy = [pid for pid in workers if cpu_seconds(pid) >= 6.0]  # started (2-3 s) and well into a run
        except OSError:
            busy = []
        if len(busy) >= 2:
            break
        time.sleep(0.1)
    assert len(workers) >= 2, workers
    if group:
        os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status, err
    saved = sorted(p.name for p in (out / "runs").glob("*.npz"))
    assert saved == ["vibratory_pd_dob_partial.npz", "vibratory_pd_partial.npz"], (saved, err)
    for tag in ("vibratory_pd", "vibratory_pd_dob"):
        assert SimulationResult.load(out / "runs" / f"{tag}_partial.npz").partial
    assert not (out / "results.md").exists()
    assert "Traceback" not in err and err.count("stopped by") == 1, err
    deadline = time.monotonic() + 10
    while group_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert group_members(proc.pid) == []


def test_a_signal_that_stopped_one_command_does_not_stop_the_next():
    """The signal that stopped a handle_signals block is not raised again by
    the next URDF parse (raise_if_stopping acts inside the block only)."""
    from mobman_pin.common import interrupts
    from mobman_pin.model.robot import MobileManipulator

    with interrupts.handle_signals():
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
    MobileManipulator.from_urdf()


def test_a_further_signal_during_the_saves_urdf_read_does_not_stop_it(capsys):
    """A partial run is being finished (its ground series read the URDF) when
    a further signal lands (a pool's stop sends its workers one): the
    handler never raises it, so nothing was swallowed and the read goes on.
    It stopped the run's ground series once, under load: one parallel
    reproduction in four lost a run. The first signal swallowed during a
    read is still raised."""
    from mobman_pin.common import interrupts

    def swallowing(signum):  # as yourdfpy's parser: the interrupt of a signal inside it is caught
        since = interrupts.signals_received()
        try:
            os.kill(os.getpid(), signum)
            time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        interrupts.raise_if_stopping(since)

    with interrupts.handle_signals():
        with pytest.raises(KeyboardInterrupt):  # the first signal stops the run
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        try:
            swallowing(signal.SIGTERM)  # the second, during the save's read: not raised
        except KeyboardInterrupt:
            pytest.fail("a further signal during the read was raised as if it were the first")
    assert "SIGTERM received; already stopping" in capsys.readouterr().err
    with interrupts.handle_signals(), pytest.raises(KeyboardInterrupt):
        swallowing(signal.SIGINT)  # the first, swallowed by the read: raised after it


def test_scenarios_lists_every_shipped_scenario_and_sweep(capsys):
    from mobman_pin.scenario.files import load_scenario, shipped_scenario, shipped_scenarios

    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in shipped_scenarios():
        assert f"  {name} " in out and load_scenario(shipped_scenario(name)).description in out
    from mobman_pin.sweep import SWEEP_DIR, load_sweep

    for path in SWEEP_DIR.glob("*.toml"):
        assert f"  {path.stem} " in out and f"({load_sweep(path).n_runs} runs)" in out


def test_sweep_size_and_seed_on_the_command_line(tmp_path, capsys):
    """--samples and --seed replace the file's; a sweep key given to --set
    is named as one, not reported against the base scenario's file."""
    from mobman_pin.cli import _sized
    from mobman_pin.sweep import SWEEP_DIR, load_sweep

    sweep = load_sweep(SWEEP_DIR / "paper_robustness.toml")
    small = _sized(sweep, 3, 7)
    assert (small.samples, small.seed, small.n_runs) == (3, 7, 3 * len(sweep.variants))
    assert small.variants == sweep.variants
    assert _sized(sweep, None, None) is sweep
    assert main(["sweep", "paper_robustness", "--out", str(tmp_path / "s"), "--set", "samples=20"]) == 2
    err = capsys.readouterr().err
    assert "'samples' is a key of the sweep file" in err and "--samples N" in err and "physical_combined" not in err
    for bad in ("0", "-3"):
        with pytest.raises(SystemExit):
            main(["sweep", "paper_robustness", "--samples", bad])
        assert f"--samples: {bad}: expected a whole number >= 1" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["sweep", "paper_robustness", "--seed", "-1"])
    assert "expected a whole number >= 0" in capsys.readouterr().err


def test_simulate_prints_the_height_error_of_a_pose_task(tmp_path, capsys):
    """TIAGo's task has a height: its largest error is printed too."""
    out = tmp_path / "runs"
    argv = [
        "simulate",
        "tiago_circle",
        "--out",
        str(out),
        "--quiet",
        "--set",
        "duration=0.3",
        "--set",
        "metrics_start=0",
    ]
    assert main(argv) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert re.search(r"max \|e_z\| = \d+\.\d{3} mm", line), line


def test_the_progress_line_counts_every_run_and_says_the_time_left(tmp_path):
    """One line over every run: runs and simulated seconds done of the
    total, the time left from each plant's cost so far, the figures."""
    import io

    from mobman_pin.studies.pool import Progress, _Task

    stream = io.StringIO()
    progress = Progress(tmp_path, workers=2, stream=stream, tty=False)
    tasks = [_Task(None, (), f"run {i}", 10.0, "mujoco" if i >= 2 else "rolling") for i in range(4)]
    for task in tasks:
        progress.add(task)
    tasks[0].outcome, tasks[0].wall = "done", 2.0  # 0.2 s per simulated second on the rolling plant
    tasks[2].outcome, tasks[2].wall = "done", 10.0  # 1 s per simulated second on MuJoCo
    tasks[1].outcome, tasks[1].reached = "running", 5.0
    line = progress.line()
    assert line.startswith("mobman: reproduce: 2/4 runs, 25/40 s simulated, 0:00 so far, about 0:06 left"), line
    # left: (5 s x 0.2 + 10 s x 1) / 2 workers = 5.5 s
    progress.figures([tmp_path / "fig3.png", None])
    assert stream.getvalue().rstrip().endswith(f"; 1 figures in {tmp_path.resolve()} (latest fig3.png)")
    for task in tasks:
        task.outcome = "done"
    assert progress.left() is None
    progress.finish()
    assert stream.getvalue().splitlines()[-1].startswith("mobman: reproduce: 4/4 runs, 40/40 s simulated in 0:00")


def test_reproduce_refuses_no_workers(capsys):
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--workers", "0"])
    assert info.value.code == 2
    assert "--workers: 0: expected a whole number >= 1" in capsys.readouterr().err
