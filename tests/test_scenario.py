"""Scenario files: validation with messages that say what to change."""

import math

import pytest

from mobman_pin.exceptions import ScenarioError
from mobman_pin.scenario import DEFAULTS, apply_overrides, load_scenario, paper_scenario, validate


def test_shipped_scenarios_validate():
    for name in ("paper_vibratory", "paper_impact"):
        s = load_scenario(paper_scenario(name))
        assert s["initial"]["base"][2] == pytest.approx(math.pi / 2)
        assert s["initial"]["arm"] == pytest.approx([-math.pi / 4, math.pi / 4])
        assert s["observer"]["gains"] == [20.0, 20.0, 100.0, 100.0]
    assert load_scenario(paper_scenario("paper_impact"))["disturbance"]["kind"] == "impact"


def test_defaults_are_the_paper_setting():
    s = validate({})
    assert s["controller"] == {"kp": 100.0, "kd": 70.0}
    assert s["reference"] == {"kind": "circle"}


@pytest.mark.parametrize(
    "raw, message",
    [
        ({"duraton": 5}, r"unknown key 'duraton' \(did you mean 'duration'\?\)"),
        ({"observer": {"from": "literal"}}, r"observer.from: unknown key \(did you mean 'form'\?\)"),
        ({"observer": {"form": "literall"}}, r"observer.form = 'literall'.*did you mean 'literal'"),
        ({"controller": {"kp": 0}}, r"controller.kp = 0: must be > 0"),
        ({"controller": {"kd": -70}}, r"controller.kd = -70: must be > 0"),
        ({"controller": {"kp": "high"}}, r"controller.kp = 'high': expected a number"),
        ({"observer": {"gains": [20, 20, 0, 100]}}, r"every l_i must be > 0"),
        ({"observer": {"gains": [20, 20, 100]}}, r"expected 4 numbers"),
        ({"observer": {"gains": [2000, 20, 100, 100]}}, r"l_i \* dt_control must be <= 1"),
        ({"dt_control": 1e-3, "dt_plant": 3e-4}, r"whole multiple of dt_plant"),
        ({"dt_control": 0}, r"dt_control = 0: must be > 0"),
        ({"dt_control": -1e-3}, r"must be > 0"),
        ({"duration": 0}, r"duration = 0: must be > 0"),
        ({"duration": "long"}, r"duration = 'long': expected a number"),
        ({"initial": {"base": [math.nan, 4, 0]}}, r"initial.base\[0\] = nan: must be finite"),
        ({"initial": {"arm": [0.1]}}, r"initial.arm .*expected 2 numbers"),
        ({"reference": {"kind": "circel"}}, r"reference.kind = 'circel': unknown kind \(did you mean 'circle'\?\)"),
        ({"reference": {"kind": "circle", "radius": -2}}, r"reference.radius = -2.0 is invalid: must be a positive"),
        ({"reference": {"kind": "circle", "radious": 2}}, r"reference.radious: unknown key .*did you mean 'radius'"),
        ({"disturbance": {"kind": "earthquake"}}, r"disturbance.kind = 'earthquake': unknown kind"),
        ({"disturbance": {"kind": "impact", "duration": 0}}, r"disturbance.duration = 0.0 is invalid"),
        ({"disturbance": {"kind": "impact", "shape": "square"}}, r"disturbance.shape = 'square'"),
        ({"uncertainty": {"payload": -1}}, r"uncertainty.payload = -1.0: must be > 0"),
        ({"robot": {"wheels": ["a"]}}, r"robot.wheels .*two joint names"),
        ({"metrics_start": 40}, r"metrics_start = 40.0: must be in \[0, duration"),
        ({"robot": "tiago"}, r"\[robot\] must be a table"),
    ],
)
def test_bad_scenarios_name_the_key_and_value(raw, message):
    with pytest.raises(ScenarioError, match=message):
        validate(raw)


def test_angles_as_strings():
    s = validate({"initial": {"base": [0, 0, "-pi/2"], "arm": ["pi/3", "2*pi/3"]}})
    assert s["initial"]["base"][2] == pytest.approx(-math.pi / 2)
    assert s["initial"]["arm"] == pytest.approx([math.pi / 3, 2 * math.pi / 3])
    with pytest.raises(ScenarioError, match="expected a number"):
        validate({"initial": {"arm": ["pie", 0]}})


def test_not_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("duration = = 3\n")
    with pytest.raises(ScenarioError, match="is not a TOML file"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "none.toml")


def test_overrides():
    raw = {}
    apply_overrides(raw, ["observer.form=literal", "duration=12", "disturbance.kind=impact",
                          "disturbance.instants=[1.0, 2.0]"])
    s = validate(raw)
    assert s["observer"]["form"] == "literal" and s["duration"] == 12.0
    assert s["disturbance"]["instants"] == [1.0, 2.0]
    with pytest.raises(ScenarioError, match="expected key=value"):
        apply_overrides({}, ["observer.form"])


def test_unknown_shipped_scenario():
    with pytest.raises(ScenarioError, match="did you mean 'paper_impact'"):
        paper_scenario("paper_impakt")


def test_defaults_table_is_complete():
    assert set(validate({})) == set(DEFAULTS)


def test_relative_urdf_is_relative_to_the_scenario_file(tmp_path):
    folder = tmp_path / "experiments"
    folder.mkdir()
    (folder / "s.toml").write_text('[robot]\nurdf = "robots/mine.urdf"\n')
    s = load_scenario(folder / "s.toml")
    assert s["robot"]["urdf"] == str((folder / "robots" / "mine.urdf").resolve())
