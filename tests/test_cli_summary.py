"""What the command line prints of a run and a sweep: only the errors a task
has, no negative zeros, words where there are no numbers."""

import re

import numpy as np
import pytest

import mobman_pin as mp
from mobman_pin import cli
from mobman_pin.results.metrics import NO_OUTPUTS, tracking_metrics
from mobman_pin.sweep.report import SENSITIVITY_RUNS, counted, sensitivity, sensitivity_runs, sensitivity_table

NEGATIVE_ZERO = re.compile(r"-0\.0*(?![0-9])")


def test_the_planar_robots_summary_has_no_height_error(tmp_path, capsys):
    argv = ["simulate", "paper_impact", "--out", str(tmp_path), "--quiet", "--set", "duration=0.05"]
    assert cli.main(argv) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "max |e_x|" in line and "e_z" not in line, line


def test_info_prints_no_negative_zero(capsys):
    assert cli.main(["info"]) == 0
    printed = capsys.readouterr().out
    assert "M~ = S^T M S" in printed and not NEGATIVE_ZERO.search(printed), NEGATIVE_ZERO.findall(printed)
    text = str(cli.shown(np.array([-0.0, -1e-9, -0.5, 2e-7])))
    assert not NEGATIVE_ZERO.search(text) and "-0.5" in text, text
    assert NEGATIVE_ZERO.search(str(np.array([-0.0])))  # what NumPy alone prints: the pattern sees it


def torques_only(robot, duration=0.05):
    """A run of a policy that returns torques and nothing else."""
    q = robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, -np.pi / 4, np.pi / 4])
    return mp.simulate(robot, q, np.zeros(robot.k), duration, lambda t, q, eta: np.zeros(robot.k))


def test_a_policy_without_outputs_is_said_to_have_none(robot, capsys):
    result = torques_only(robot)
    assert np.isnan(result.y).all()
    m = tracking_metrics(result, 0.0)
    assert m.note == NO_OUTPUTS and not m.outputs and np.isnan(m.max_abs_ex)
    assert str(m).startswith(NO_OUTPUTS + ", torque noise") and "nan" not in str(m)
    assert m.as_dict()["note"] == NO_OUTPUTS
    result.metadata = {**result.metadata, "metrics": m.as_dict(), "wall_time_s": 0.1}
    cli._print_metrics("torques", result)
    line = capsys.readouterr().out
    assert f"torques (pd): {NO_OUTPUTS}, torque noise" in line and "nan" not in line, line


def test_a_controllers_metrics_have_no_note(robot):
    q = robot.configuration(6.0, 4.0, np.pi / 2, [0.0, 0.0, -np.pi / 4, np.pi / 4])
    controller = mp.DecouplingController(robot, mp.Circle(), theta_start=[-np.pi / 4, np.pi / 4])
    m = tracking_metrics(mp.simulate(robot, q, np.zeros(robot.k), 0.05, controller), 0.0)
    assert m.outputs and "note" not in m.as_dict()
    assert str(m).startswith("max |e_x| = ") and str(m).endswith("N m (t >= 0 s)")


def rows(samples: int, variants=("PD", "PD-DOB")) -> list[dict]:
    """A sweep's completed rows: ``samples`` per variant, one swept parameter."""
    return [
        {"run": 2 * s + v, "sample": s, "variant": name, "status": "ok", "max_abs_e": 0.01 * (s + 1), "param.x": s}
        for s in range(samples)
        for v, name in enumerate(variants)
    ]


@pytest.mark.parametrize("samples", [1, 2])
def test_too_few_samples_for_a_sensitivity_table_is_said(samples):
    done = rows(samples)
    sens = sensitivity(done, ["x"], 0.01)
    text = sensitivity_table(sens, 0.01, sensitivity_runs(done))
    runs = "1 completed run" if samples == 1 else f"{samples} completed runs"
    assert text == (
        f"Sensitivity: too few samples for a sensitivity table ({runs} of a variant, fewer than {SENSITIVITY_RUNS})."
    )
    assert "|" not in text and "<" not in text


def test_enough_samples_give_the_table():
    done = rows(SENSITIVITY_RUNS)
    text = sensitivity_table(sensitivity(done, ["x"], 0.01), 0.01, sensitivity_runs(done))
    assert "| PD | x (0 to 2) |" in text
    assert sensitivity_table({"PD": {}}, 0.01, 5) == "Sensitivity: no numeric swept parameter for a sensitivity table."


def test_counts_are_singular_for_one():
    assert [counted(n, "sample") for n in (0, 1, 2)] == ["0 samples", "1 sample", "2 samples"]


def test_a_one_sample_sweep_report_says_one_sample(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "sweep"
    argv = ["sweep", "paper_robustness", "--samples", "1", "--workers", "0", "--out", str(out), "--quiet"]
    argv += ["--no-worst", "--set", "duration=0.05", "--set", "metrics_start=0"]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "3 runs computed" in printed and "(1 sample)" in printed and "1 samples" not in printed
    assert "too few samples for a sensitivity table (1 completed run of a variant, fewer than 3)" in printed
