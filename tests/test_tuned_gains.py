"""The laws' tuned gains by name: ``controller.gains = "tuned"`` fills a law's
keys from mobman_pin/tuned_laws.toml (mobman_pin/control/laws/tuned.py); a key
set explicitly wins; the summary says which gains ran."""

import json

import pytest

from mobman_pin.cli import main
from mobman_pin.control.controller import PDGains
from mobman_pin.control.laws.registry import LAW_KEYS
from mobman_pin.control.laws.tuned import LABELS, gains_note, tuned_keys, tuned_values
from mobman_pin.exceptions import ParameterError, ScenarioError
from mobman_pin.scenario.files import (
    load_scenario,
    scenario_digest,
    scenario_from_table,
    scenario_table,
    shipped_scenario,
    with_values,
)

ADRC = ["--set", "controller.law=adrc", "--set", "observer.form=off"]
SHORT = ["--set", "duration=0.05", "--quiet"]


def test_simulate_runs_the_tuned_gains_by_name(tmp_path, capsys):
    argv = ["simulate", "physical_impact", *ADRC, "--set", "controller.gains=tuned", *SHORT]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    controller = json.loads((tmp_path / "physical_impact.json").read_text())["scenario"]["controller"]
    assert controller["gains"] == "tuned" and controller["law"] == "adrc"
    assert controller["omega_o"] == tuned_values()["adrc"]["omega_o"] == 400.0
    assert "physical_impact (adrc, gains: tuned (tuned_laws.toml)): max |e_x|" in capsys.readouterr().out


def test_the_default_gains_are_said_to_be_the_defaults(tmp_path, capsys):
    assert main(["simulate", "physical_impact", *ADRC, *SHORT, "--out", str(tmp_path)]) == 0
    controller = json.loads((tmp_path / "physical_impact.json").read_text())["scenario"]["controller"]
    assert "gains" not in controller and "omega_o" not in controller  # the law's own default, 250 rad/s
    assert "physical_impact (adrc, gains: defaults): max |e_x|" in capsys.readouterr().out


def test_an_explicit_key_wins_over_the_tuned_one():
    gains = PDGains(law="adrc", gains="tuned", omega_o=300.0)
    assert gains.omega_o == 300.0
    assert gains_note("adrc", "tuned", {"omega_o": 300.0}) == "tuned (tuned_laws.toml), omega_o = 300 as set"
    assert gains_note("adrc", "tuned", {"omega_o": 400.0}) == "tuned (tuned_laws.toml)"
    assert gains_note("adrc", "default", {"omega_c": 4.0}) == "defaults, omega_c = 4 as set"
    assert gains_note("decoupling", "default", {}) == ""


def test_every_tuned_table_fills_its_law():
    for label, keys in tuned_values().items():
        gains = PDGains(law=LABELS[label], gains="tuned", order=keys.get("order"))
        assert {key: getattr(gains, key) for key in keys} == keys, label
        assert all(getattr(gains, key) is None for key in LAW_KEYS if key not in keys), label
    assert PDGains(law="adrc", gains="tuned", order=2).omega_o == tuned_keys("adrc", 2)["omega_o"] == 250.0


def test_the_studys_laws_are_the_files_tables():
    from mobman_pin.studies.law_tuning import KINDS
    from mobman_pin.studies.law_tuning import tuned_values as studies_tuned_values

    assert KINDS == LABELS and studies_tuned_values is tuned_values


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("best", "controller.gains = 'best': allowed: default, tuned"),
        ("Tuned", "controller.gains = 'Tuned': allowed: default, tuned (did you mean 'tuned'?)"),
    ],
)
def test_an_unknown_gains_value_is_one_line_listing_the_choices(tmp_path, capsys, value, message):
    argv = ["simulate", "physical_impact", *ADRC, "--set", f"controller.gains={value}", *SHORT]
    assert main([*argv, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"mobman: error: {message}\n"


def test_a_law_without_tuned_gains_is_refused(tmp_path, capsys):
    argv = ["simulate", "paper_impact", "--set", "controller.gains=tuned", *SHORT, "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("mobman: error: controller.gains = 'tuned': law 'pd' has no tuned gains")
    assert err.count("\n") == 1
    with pytest.raises(ParameterError, match="law 'pd' has no tuned gains"):
        PDGains(allocation="qp", gains="tuned")


def test_a_tuned_scenario_loads_again_to_itself():
    base = load_scenario(shipped_scenario("physical_impact"))
    law = with_values(base, {"controller.law": "pid", "observer.form": "off"})
    tuned = with_values(law, {"controller.gains": "tuned"})
    assert tuned.controller.ki == tuned_values()["pid"]["ki"]
    assert scenario_from_table(scenario_table(tuned)) == tuned.replace(source="")
    assert "gains" not in scenario_table(law)["controller"]  # the default: the digest of before the key
    assert scenario_digest(law) != scenario_digest(tuned)


def test_a_broken_tuned_file_is_named(tmp_path):
    path = tmp_path / "tuned.toml"
    for text, reason in [
        ("[adrc]\nomega_o = 400.0\n[gpj]\nomega_o = 1.0\n", "[gpj] is not a control law of the study"),
        ("[adrc]\nki = 3.0\n", "[adrc] ki is not a key of kind 'adrc'"),
        ("[adrc]\nomega_o = -1.0\n", "[adrc] controller.omega_o"),
        ("[adrc\n", "cannot be read as TOML"),
        ("", "holds no law's gains"),
    ]:
        path.write_text(text)
        with pytest.raises(ScenarioError, match=f"^{path}|tuned gains file {path}") as info:
            tuned_values(path)
        assert reason in str(info.value), (text, str(info.value))
    path.write_text("[adrc]\nomega_o = 300.0\n")
    assert tuned_values(path) == {"adrc": {"omega_o": 300.0}}
    path.write_text("[adrc]\nomega_o = 350.0\n")  # read again once changed
    assert tuned_keys("adrc", path=path) == {"omega_o": 350.0}
    with pytest.raises(ScenarioError, match="does not exist"):
        tuned_values(tmp_path / "missing.toml")
