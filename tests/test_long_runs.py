"""Long runs: their memory is estimated before anything is allocated, and
refused with a way out when it would not fit."""

import numpy as np
import pytest

from mobman_pin.budget import BUDGET_ENV, MemoryBudgetError
from mobman_pin.cli import main
from mobman_pin.experiment import build
from mobman_pin.scenario import load_scenario, paper_scenario
from mobman_pin.simulator import simulate


@pytest.fixture
def impact():
    return build(load_scenario(paper_scenario("paper_impact"), ["duration=0.1"]))


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_a_run_too_long_for_the_budget_is_refused_before_it_starts(impact, monkeypatch, backend):
    monkeypatch.setenv(BUDGET_ENV, "50M")
    calls = []

    def policy(t, q, eta):
        calls.append(t)
        return impact.controller(t, q, eta)

    with pytest.raises(MemoryBudgetError) as info:
        simulate(impact.plant, impact.q0, impact.eta0, 1000.0, policy if backend == "python" else impact.controller,
                 disturbance=impact.disturbance, backend=backend)
    message = str(info.value)
    assert "a run of 1000 s" in message and "1000001 samples" in message and "50.0 MB" in message, message
    assert info.value.needed > 50 * 2**20 and not calls
    # the same run of a tenth of the length fits
    result = simulate(impact.plant, impact.q0, impact.eta0, 0.5, impact.controller,
                      disturbance=impact.disturbance, backend=backend)
    assert len(result) == 501


def test_the_estimate_counts_every_series_and_the_sensors_noise(robot):
    from mobman_pin.simulator import run_bytes

    plain, measured = run_bytes(robot, 1000, False, 0), run_bytes(robot, 1000, True, 11)
    result = simulate(robot, robot.configuration(0, 0, 0, [0.0] * 4), np.zeros(4), 0.999, lambda t, q, e: np.zeros(4))
    recorded = sum(getattr(result, name).nbytes for name in ("t", "q", "eta", "tau", "tau_commanded", "friction",
                                                              "q_measured", "eta_measured", "d", "d_hat", "ee",
                                                              "ee_des"))
    assert plain > recorded  # the record (y, y_des are empty here) and the metrics' arrays
    assert measured - plain == 1000 * 8 * (robot.model.nq + robot.k + 11)


def test_the_command_line_refuses_it_in_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(BUDGET_ENV, "50M")
    out = tmp_path / "runs"
    status = main(["simulate", str(paper_scenario("paper_impact")), "--set", "duration=100000", "--out", str(out),
                   "--quiet"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and err.startswith("mobman: error: a run of 100000 s"), err
    assert not out.exists() or not any(out.iterdir())
