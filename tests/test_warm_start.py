"""``initial.warm_start``: a scenario that starts from the rolling plant's
state at t0 of its own run (the paper's transient from rest asks more
traction than the wheels have; on MuJoCo it spins them)."""

import json

import numpy as np
import pytest
from refusals import assert_one_error_line

from mobman_pin.cli import main
from mobman_pin.exceptions import ScenarioError
from mobman_pin.scenario.experiment import run, warm_start
from mobman_pin.scenario.files import load_scenario, scenario_digest, scenario_from_table, shipped_scenario

SHORT = ["duration=10.4", "metrics_start=10"]


def test_the_key_runs_the_warm_start_and_records_the_scenario_as_given():
    given = load_scenario(shipped_scenario("paper_impact"), [*SHORT, "initial.warm_start=10"])
    result = run(given)
    robot = given.robot.load()
    shifted, theta_star = warm_start(given, robot, 10.0, window="shifted")
    by_hand = run(shifted, robot, theta_star=theta_star)
    assert len(result) == len(by_hand) == 401
    assert np.array_equal(result.q, by_hand.q) and np.array_equal(result.tau, by_hand.tau)
    meta = result.metadata
    assert meta["warm_start"]["t0"] == 10.0
    assert meta["warm_start"]["initial"]["base"] == list(shifted.initial.base)
    assert meta["scenario"]["initial"]["warm_start"] == 10.0  # the scenario as given: it loads again to this run
    assert meta["metrics"]["window_start"] == 0.0  # the original's t >= 10 s, after the warm start
    again = run(scenario_from_table(meta["scenario"]))
    assert np.array_equal(again.tau, result.tau)
    # the first 10 s ran on the rolling plant: the start is that run's state at t = 10 s
    full = run(load_scenario(shipped_scenario("paper_impact"), SHORT))
    assert np.allclose(result.q[0], full.q[int(round(10.0 / 1e-3))], atol=1e-12)


def test_a_scenario_without_the_key_keeps_its_digest():
    paper = load_scenario(shipped_scenario("paper_impact"))
    assert scenario_digest(paper) == scenario_digest(
        load_scenario(shipped_scenario("paper_impact"), ["initial.warm_start=0"])
    )
    assert scenario_digest(paper) != scenario_digest(
        load_scenario(shipped_scenario("paper_impact"), ["initial.warm_start=5"])
    )


@pytest.mark.parametrize(
    "value, why",
    [(-1.0, "must be >= 0"), (30.0, "must be below the duration (30 s)"), (float("nan"), "finite"), ("soon", "number")],
)
def test_a_bad_warm_start_is_one_error_naming_it(value, why):
    with pytest.raises(ScenarioError, match=r"initial.warm_start") as info:
        load_scenario(
            shipped_scenario("paper_impact"),
            [f"initial.warm_start={value!r}" if isinstance(value, str) else f"initial.warm_start={value}"],
        )
    assert why in str(info.value)


def test_tiago_on_mujoco_runs_from_the_warm_start_and_a_divergence_points_to_it(tmp_path, capsys):
    out = tmp_path / "runs"
    argv = ["simulate", "tiago_circle", "--set", "plant.kind=mujoco", "--quiet", "--out", str(out)]
    assert main([*argv, "--set", "duration=10.3", "--set", "initial.warm_start=10"]) == 0
    printed = capsys.readouterr().out
    assert "(t >= 0 s after the warm start at 10 s)" in printed and "tiago_circle: completed" in printed
    assert json.loads((out / "tiago_circle.json").read_text())["warm_start"]["t0"] == 10.0
    code = main([*argv, "--set", "duration=0.3"])
    err = assert_one_error_line(code, capsys.readouterr().err, r"diverged at t = ")
    assert "--set initial.warm_start=10 starts from the rolling plant's state" in err
