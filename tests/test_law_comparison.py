"""One tuning rule for every control law, and the comparison built on it
(mobman_pin/studies/law_tuning.py, mobman_pin/studies/reproduce_laws.py)."""

import dataclasses
import math

import pytest

from mobman_pin.exceptions import ScenarioError
from mobman_pin.scenario.files import load_scenario, shipped_scenario
from mobman_pin.studies.law_tuning import (
    KNOBS,
    SWEEP_FILE,
    TUNING_SCENARIO,
    law_tuning,
    law_values,
    sweep_file_text,
    tuned_values,
)
from mobman_pin.studies.observer_tuning import NOISE_BUDGET
from mobman_pin.studies.reproduce_laws import controllers, law_comparison, law_summary_table, law_table


def knob_index(knob, values):
    """The grid index whose keys are the shipped values."""
    matches = [i for i, v in enumerate(knob.grid) if knob.keys(v) == values]
    assert len(matches) == 1, (knob.label, values)
    return matches[0]


@pytest.mark.slow
def test_the_shipped_gains_are_what_the_rule_chooses():
    """Re-run the study around each shipped choice: the chosen value keeps
    its torque noise within 2 x PD's and the next, more aggressive value on
    the grid does not (or loses the robot); a law shipped over the budget
    has no completed value within it on the whole grid, and none quieter."""
    tuned = tuned_values()
    assert set(tuned) == {knob.label for knob in KNOBS}
    for knob in KNOBS:
        i = knob_index(knob, tuned[knob.label])
        study = law_tuning(knobs=(dataclasses.replace(knob, grid=knob.grid[i : i + 2]),))
        budget = NOISE_BUDGET * study["pd"]["torque_noise"]
        chosen, *after = study["laws"][knob.label]["points"]
        if chosen["completed"] and chosen["torque_noise"] <= budget:
            assert all(not p["completed"] or p["torque_noise"] > budget for p in after)
            continue
        law = law_tuning(knobs=(knob,))["laws"][knob.label]  # over the budget: the whole grid
        completed = [p for p in law["points"] if p["completed"]]
        assert not law["within_budget"] and all(p["torque_noise"] > budget for p in completed)
        assert law["values"] == tuned[knob.label]
        assert law["best"]["torque_noise"] == min(p["torque_noise"] for p in completed)


def test_the_comparison_sweep_runs_every_tuned_law_alone():
    from mobman_pin.sweep import load_sweep

    tuned = tuned_values()
    sweep = load_sweep(SWEEP_FILE)
    assert SWEEP_FILE.read_text() == sweep_file_text(tuned)  # written from the shipped gains
    names = list(sweep.variants)
    assert names[:2] == ["PD", "PD-DOB"] and set(names[2:]) == set(tuned)
    paper = load_sweep(SWEEP_FILE.with_name("paper_robustness.toml"))
    assert (sweep.samples, sweep.seed, sweep.base.name) == (paper.samples, paper.seed, paper.base.name)
    assert sweep.distributions == paper.distributions  # the same 500 samples


def test_law_values_switch_the_observer_off():
    values = law_values("pid", {"ki": 30.0})
    assert values == {"controller.law": "pid", "observer.form": "off", "controller.ki": 30.0}
    labels = [label for label, _ in controllers({"pid": {"ki": 30.0}})]
    assert labels == ["PD", "PD-DOB", "pid"]
    tuned = dict(controllers({"pid": {"ki": 30.0}}, k=9))["PD-DOB tuned"]
    assert tuned == {"observer.order": 2, "observer.gains": [200.0] * 9}


def test_the_comparison_table_has_every_controller_on_a_short_run():
    rows = law_comparison(["duration=1.0", "metrics_start=0.5"], None, (("paper, impacts", "paper_impact"),))
    assert [r["controller"] for r in rows] == [label for label, _ in controllers(k=4)]
    pd = next(r for r in rows if r["controller"] == "PD")
    assert pd["ratio_to_pd"] == 1.0
    for r in rows:
        if r["max_abs_e_m"] is not None:
            assert math.isfinite(r["torque_noise_Nm"]) and r["peak_tau_Nm"] > 0
    summary = law_summary_table(rows)
    assert summary[0].startswith("Control laws at a glance") and len(summary) == 4 + len(rows)
    assert summary[4].startswith(f"| PD | {1e3 * pd['max_abs_e_m']:.3g} (")
    lines = law_table(rows)
    assert lines[0].startswith("Control laws:") and sum(line.startswith("| paper, impacts |") for line in lines) == len(
        rows
    )


def test_a_bad_tuned_gains_file_is_one_clear_error(tmp_path):
    path = tmp_path / "tuned.toml"
    path.write_text("pid = 3\n")
    with pytest.raises(ScenarioError, match=r"'pid' is not a table of controller keys"):
        tuned_values(path)
    with pytest.raises(ScenarioError, match=r"does not exist"):
        tuned_values(tmp_path / "none.toml")
    for text, why in (
        ("", r"holds no law's gains"),
        ("[mpc]\nx = 1\n", r"\[mpc\] is not a control law of the study"),
        ("[pid]\nkind = 'smc'\n", r"\[pid\] kind is not a key of kind 'pid'"),
        ("[pid]\nki = -5\n", r"\[pid\] controller.ki = -5: must be >= 0"),
        ("[pid]\nki = { a = 1 }\n", r"\[pid\] controller.ki = \{'a': 1\}: expected a number"),
        ("[gpi]\nomega_o = 0\n", r"\[gpi\] controller.omega_o"),
        ("[pid\n", r"cannot be read as TOML"),
    ):
        path.write_text(text)
        with pytest.raises(ScenarioError, match=why) as info:
            tuned_values(path)
        assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_the_tuning_scenario_has_the_physical_robots_encoders():
    scenario = load_scenario(shipped_scenario(TUNING_SCENARIO))
    assert scenario.sensors.enabled and scenario.sensors.counts is not None
