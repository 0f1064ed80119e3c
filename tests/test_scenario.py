"""Scenario files: validation with messages that say what to change, and any
TOML value either validating or naming its key (property-based)."""

import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mobman_pin.control.controller import PDGains
from mobman_pin.control.references import Circle
from mobman_pin.exceptions import MobmanError, ScenarioError
from mobman_pin.model import paper
from mobman_pin.scenario import experiment
from mobman_pin.scenario.files import (
    RECORDS,
    TIMING_KEYS,
    apply_overrides,
    key_doc,
    load_scenario,
    scenario_digest,
    scenario_from_table,
    scenario_table,
    shipped_scenario,
    shipped_scenarios,
    with_overrides,
    with_values,
)
from mobman_pin.sim.disturbances import Combined, Impact, Vibratory


def validate(raw):
    return scenario_from_table(raw)


def test_shipped_scenarios_validate():
    for name in shipped_scenarios():
        s = load_scenario(shipped_scenario(name))
        assert s.name == name and s.source.endswith(f"{name}.toml")
    for name in ("paper_vibratory", "paper_impact"):
        s = load_scenario(shipped_scenario(name))
        assert s.initial.base[2] == pytest.approx(math.pi / 2)
        assert s.initial.arm == pytest.approx([-math.pi / 4, math.pi / 4])
        assert s.observer_gains.tolist() == [20.0, 20.0, 100.0, 100.0]
    assert isinstance(load_scenario(shipped_scenario("paper_impact")).disturbance, Impact)


def test_defaults_are_the_paper_setting():
    s = validate({})
    assert s.controller == PDGains(paper.KP, paper.KD) and (s.controller.kp, s.controller.kd) == (100.0, 70.0)
    assert s.reference == Circle() and s.reference.center == paper.CIRCLE_CENTER
    assert s.timing.duration == paper.DURATION and s.timing.dt_control == paper.CONTROL_PERIOD
    assert s.robot.arm == paper.ARM_JOINTS and s.initial.base == paper.INITIAL_BASE


def test_shipped_files_say_only_what_differs_from_the_defaults():
    """Every key a shipped paper file sets either is a name or changes a default."""
    import tomllib

    defaults = scenario_table(validate({}))
    for name in ("paper_vibratory", "paper_impact"):
        raw = tomllib.loads(shipped_scenario(name).read_text())
        for key, value in raw.items():
            if key in ("name", "description"):
                continue
            assert value != defaults.get(key), f"{name}.toml restates the default {key}"
            if isinstance(value, dict):
                for sub, v in value.items():
                    if sub != "kind":
                        assert v != defaults[key].get(sub), f"{name}.toml restates {key}.{sub}"


@pytest.mark.parametrize(
    "raw, message",
    [
        ({"duraton": 5}, r"unknown key 'duraton' \(did you mean 'duration'\?\)"),
        ({"observer": {"from": "literal"}}, r"observer.from: unknown key \(did you mean 'form'\?\)"),
        ({"observer": {"form": "literall"}}, r"observer.form = 'literall'.*did you mean 'literal'"),
        ({"controller": {"kp": 0}}, r"controller.kp = 0: must be > 0"),
        ({"controller": {"kd": -70}}, r"controller.kd = -70: must be > 0"),
        ({"controller": {"kp": "high"}}, r"controller.kp = 'high': expected a number"),
        ({"controller": {"kp": [1, 2, 3]}}, r"controller.kp = \(1.0, 2.0, 3.0\): expected one number or 4"),
        ({"controller": {"kp": True}}, r"controller.kp = True: expected a number"),
        ({"observer": {"gains": [20, 20, 0, 100]}}, r"every l_i must be > 0"),
        ({"observer": {"gains": [20, 20, 100]}}, r"expected 4 numbers"),
        ({"observer": {"gains": [2000, 20, 100, 100]}}, r"l_i \* dt_control must be <= 1"),
        ({"dt_control": 1e-3, "dt_plant": 3e-4}, r"whole multiple of dt_plant"),
        ({"dt_control": 0}, r"dt_control = 0: must be > 0"),
        ({"dt_control": -1e-3}, r"must be > 0"),
        ({"duration": 0}, r"duration = 0: must be > 0"),
        ({"duration": "long"}, r"duration = 'long': expected a number"),
        ({"duration": math.inf}, r"duration = inf: must be finite"),
        ({"initial": {"base": [math.nan, 4, 0]}}, r"initial.base\[0\] = nan: must be finite"),
        ({"initial": {"arm": [0.1]}}, r"initial.arm .*expected 2 numbers"),
        ({"initial": {"eta": [0.1]}}, r"initial.eta .*expected 4 numbers"),
        ({"reference": {"kind": "circel"}}, r"reference.kind = 'circel': unknown kind \(did you mean 'circle'\?\)"),
        ({"reference": {"kind": "circle", "radius": -2}}, r"reference.radius = -2: must be > 0"),
        ({"reference": {"kind": "circle", "radious": 2}}, r"reference.radious: unknown key .*did you mean 'radius'"),
        ({"reference": {"center": [1, 2, 3]}}, r"reference.center = \(1, 2, 3\): expected 2 numbers"),
        ({"disturbance": {"kind": "earthquake"}}, r"disturbance.kind = 'earthquake': unknown kind"),
        ({"disturbance": {"kind": "impact", "duration": 0}}, r"disturbance.duration = 0: must be a positive"),
        ({"disturbance": {"kind": "impact", "shape": "square"}}, r"disturbance.shape = 'square'"),
        (
            {"disturbance": {"kind": "combined", "impact": {"amplitude": "x"}}},
            r"disturbance.impact.amplitude = 'x': expected a number",
        ),
        ({"disturbance": {"kind": "combined", "wind": {}}}, r"disturbance.wind: unknown part"),
        ({"uncertainty": {"payload": -1}}, r"uncertainty.payload = -1: must be >= 0 kg"),
        ({"robot": {"wheels": ["a"]}}, r"robot.wheels .*expected 2 names"),
        ({"robot": {"wheel_radius": 0}}, r"robot.wheel_radius = 0: must be > 0"),
        ({"robot": {"arm": ["right_wheel_joint", "x"]}}, r"robot.arm .*named twice"),
        ({"metrics_start": 40}, r"metrics_start = 40: must be in \[0, duration = 30\)"),
        # keys against the keys they interact with (docs/guide/command-line.md, "Keys that interact")
        (
            {"disturbance": {"kind": "impact", "duration": 1e-3, "shape": "half_sine"}},
            r"disturbance.duration = 0.001: is shorter than 2 plant steps \(dt_plant = 0.001 s\) for a half_sine",
        ),
        (
            {"duration": 0.5, "sensors": {"enabled": True, "delay": 500}},
            r"sensors.delay = 500: periods \(0.5 s\) are not fewer than the run's 500 control periods "
            r"\(duration = 0.5 s, dt_control = 0.001 s\)",
        ),
        ({"robot": "tiago"}, r"\[robot\] must be a table"),
        ({"name": 3}, r"name = 3: expected a string"),
        ([1, 2], r"a scenario is a table of keys, got list"),
    ],
)
def test_bad_scenarios_name_the_key_and_value(raw, message):
    with pytest.raises(ScenarioError, match=message):
        validate(raw)


def test_angles_as_strings():
    s = validate({"initial": {"base": [0, 0, "-pi/2"], "arm": ["pi/3", "2*pi/3"]}})
    assert s.initial.base[2] == pytest.approx(-math.pi / 2)
    assert s.initial.arm == pytest.approx([math.pi / 3, 2 * math.pi / 3])
    with pytest.raises(ScenarioError, match="expected a number"):
        validate({"initial": {"arm": ["pie", 0]}})


def test_not_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("duration = = 3\n")
    with pytest.raises(ScenarioError, match="is not a TOML file"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "none.toml")
    path.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ScenarioError, match="is not a TOML file"):
        load_scenario(path)


def test_overrides():
    raw = {}
    apply_overrides(
        raw, ["observer.form=literal", "duration=12", "disturbance.kind=impact", "disturbance.instants=[1.0, 2.0]"]
    )
    s = validate(raw)
    assert s.observer.form == "literal" and s.timing.duration == 12.0
    assert s.disturbance.instants == (1.0, 2.0)
    with pytest.raises(ScenarioError, match="expected key=value"):
        apply_overrides({}, ["observer.form"])
    with pytest.raises(ScenarioError, match="is not a key"):
        apply_overrides({}, ["observer..form=literal"])
    with pytest.raises(ScenarioError, match="'duration' is not a table"):
        apply_overrides({"duration": 3}, ["duration.x=1"])


def test_combined_disturbance_from_a_file():
    s = validate(
        {"disturbance": {"kind": "combined", "vibratory": {"frequencies": [5.0, 6.0]}, "impact": {"amplitude": 2.0}}}
    )
    assert isinstance(s.disturbance, Combined)
    vib, imp = s.disturbance.parts
    assert isinstance(vib, Vibratory) and vib.frequencies == (5.0, 6.0) and imp.amplitude == 2.0
    assert s.disturbance(12.1) == pytest.approx(vib(12.1) + 2.0)
    assert scenario_from_table(scenario_table(s)).disturbance == s.disturbance


def test_round_trip_and_digest():
    s = load_scenario(shipped_scenario("paper_impact"), ["controller.kp=[100, 100, 90, 90]"])
    again = scenario_from_table(scenario_table(s))
    assert scenario_table(again) == scenario_table(s) and scenario_digest(again) == scenario_digest(s)
    assert scenario_digest(with_overrides(s, ["uncertainty.payload=0.7"])) != scenario_digest(s)


def test_default_metrics_window_adapts_to_short_runs():
    assert validate({}).timing.window_start == paper.METRICS_START
    short = validate({"duration": 5})
    assert short.timing.window_start == 2.5 and "duration / 2" in short.timing.window_rule
    assert validate({"duration": 5, "metrics_start": 1}).timing.window_start == 1.0


def test_unknown_shipped_scenario():
    with pytest.raises(ScenarioError, match="did you mean 'paper_impact'"):
        shipped_scenario("paper_impakt")


def test_paper_scenario_is_a_deprecated_alias_of_shipped_scenario():
    """0.2's name still answers (any shipped scenario, not only the paper's), with a DeprecationWarning."""
    from mobman_pin.scenario.files import paper_scenario

    with pytest.warns(DeprecationWarning, match=r"use shipped_scenario\(\)"):
        assert paper_scenario("tiago_circle") == shipped_scenario("tiago_circle")


def test_relative_urdf_is_relative_to_the_scenario_file(tmp_path):
    folder = tmp_path / "experiments"
    folder.mkdir()
    (folder / "s.toml").write_text('[robot]\nurdf = "robots/mine.urdf"\n')
    s = load_scenario(folder / "s.toml")
    assert s.robot.urdf == str((folder / "robots" / "mine.urdf").resolve())


# ------------------------------------------------------------ property-based
def _section_keys():
    from dataclasses import fields

    keys = [(k,) for k in TIMING_KEYS + ("name", "description")]
    keys += [(section, f.name) for section, record in RECORDS.items() for f in fields(record)]
    keys += [
        ("reference", k) for k in ("kind", "center", "radius", "angular_rate", "phase", "size", "start", "velocity")
    ]
    keys += [
        ("disturbance", k)
        for k in (
            "kind",
            "amplitudes",
            "frequencies",
            "phases",
            "instants",
            "amplitude",
            "duration",
            "shape",
            "impact",
            "vibratory",
        )
    ]
    keys += [("arm_reference", k) for k in ("kind", "radius", "angular_rate", "plane", "phase")]
    return keys + [("bogus",), ("robot", "bogus"), ("controller", "kp", "x")]


_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.sampled_from(
        [
            "pi/2",
            "-pi/4",
            "circle",
            "impact",
            "combined",
            "off",
            "literal",
            "rectangle",
            "momentum",
            "arm_joint_1",
            "tiago",
            "",
            "1e400",
            "pose",
            "yz",
            "hold",
            "urdf",
        ]
    ),
)
_values = st.recursive(
    _scalars.filter(lambda v: v is not None),
    lambda inner: st.one_of(st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=10,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(_section_keys()), _values), min_size=1, max_size=4))
def test_any_toml_value_validates_or_names_its_key(assignments):
    """Whatever values are written at whatever keys, the scenario either
    validates or raises the package's ScenarioError whose message names a key
    that was written; never another exception."""
    raw: dict = {}
    written = []
    for path, value in assignments:
        node = raw
        for part in path[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[path[-1]] = value
        written.append(path)
    try:
        s = scenario_from_table(raw)
    except ScenarioError as exc:
        message = str(exc)
        named = [".".join(p) for p in written] + [p[0] for p in written] + [f"[{p[0]}]" for p in written]
        named += [p[-1] for p in written]
        assert any(re.search(re.escape(n), message) for n in named), (raw, message)
        return
    except MobmanError as exc:  # pragma: no cover - the assertion below reports it
        pytest.fail(f"{type(exc).__name__} instead of ScenarioError: {exc} for {raw!r}")
    assert scenario_table(scenario_from_table(scenario_table(s))) == scenario_table(s)


def _keys(table: dict, prefix: str = ""):
    for key, value in table.items():
        if isinstance(value, dict) and key != "locked":  # robot.locked maps joint names
            yield from _keys(value, f"{prefix}{key}.")
        elif key != "kind":
            yield prefix + key


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_key_of_a_shipped_scenario_is_documented_with_its_record(name):
    """What a key means comes from its record's docstring (the sweep report's
    axis labels, the file reference): a field added without its line fails."""
    scenario = load_scenario(shipped_scenario(name))
    undocumented = [key for key in _keys(scenario_table(scenario)) if not key_doc(scenario, key)]
    assert undocumented == [], undocumented
    assert "[kg]" in key_doc(scenario, "uncertainty.payload") and key_doc(scenario, "no.such.key") is None


def test_an_unknown_key_given_to_set_is_named_as_the_sets():
    """Not blamed on the scenario's file (an installed file the user never wrote)."""
    with pytest.raises(ScenarioError) as info:
        load_scenario(shipped_scenario("paper_impact"), ["duratoin=5"])
    message = str(info.value)
    assert message.startswith("--set 'duratoin=5': unknown key 'duratoin'") and "did you mean 'duration'" in message
    assert "paper_impact.toml" not in message


@settings(max_examples=25, deadline=None)
@given(
    dt_plant=st.sampled_from([1e-3, 5e-4]),
    steps=st.floats(0.25, 3.0),
    offset=st.sampled_from([0.0, 0.3, 0.5]),
    shape=st.sampled_from(["half_sine", "rectangle"]),
)
def test_an_accepted_impact_acts_and_a_refused_one_names_both_keys(dt_plant, steps, offset, shape):
    """Issue 29, item 10: a pulse of ``steps`` plant steps starting ``offset``
    steps after a step is either refused naming disturbance.duration and
    dt_plant, or, accepted, moves the robot: the run ends elsewhere than the
    same run without it (the oracle is the plant, not the rule)."""
    base = load_scenario(shipped_scenario("paper_impact"))
    values = {"duration": 0.03, "dt_plant": dt_plant, "metrics_start": 0.0, "disturbance.shape": shape}
    values.update({"disturbance.instants": [0.01 + offset * dt_plant], "disturbance.duration": steps * dt_plant})
    try:
        scenario = with_values(base, values)
    except ScenarioError as exc:
        assert str(exc).startswith("disturbance.duration = ") and "dt_plant" in str(exc), exc
        return
    pushed = experiment.run(scenario, None)
    calm = experiment.run(with_values(scenario, {"disturbance.amplitude": 0.0}), None)
    assert np.abs(pushed.eta[-1] - calm.eta[-1]).max() > 0.0


#: Which keys each time key's rule reads (docs/guide/command-line.md, "Keys that interact").
TIME_RULES = {
    "duration": {"dt_control"},
    "dt_control": {"dt_plant"},
    "record_every": {"duration", "dt_control"},
    "metrics_start": {"duration"},
    "sensors.delay": {"duration", "dt_control"},
}


@settings(max_examples=60, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    dt_plant=st.sampled_from([2.5e-4, 5e-4, 1e-3]),
    multiple=st.sampled_from([1, 1.5, 2, 3, 4]),
    duration=st.floats(1e-3, 0.04),
    record_every=st.integers(1, 60),
    metrics_start=st.one_of(st.none(), st.floats(0.0, 0.05)),
    delay=st.integers(0, 50),
)
def test_the_time_keys_are_refused_naming_both_keys_or_make_a_meaningful_run(
    dt_plant, multiple, duration, record_every, metrics_start, delay
):
    """Issue 29, item 10, over the time keys together: a combination is
    either refused with one line that starts with the key whose rule it
    breaks and names a key that rule reads, or it runs and the run shows
    what the rules promise (the oracle is the run, not the rule): at least
    two kept samples, kept samples in the metrics window, and, with a
    measurement delay, a reading newer than the first one reaching the
    controller before the end."""
    values = {
        "duration": duration,
        "dt_plant": dt_plant,
        "dt_control": multiple * dt_plant,
        "record_every": record_every if delay == 0 else 1,
        "sensors.enabled": delay > 0,
        "sensors.counts": 0,  # every movement reaches the readings
        "sensors.delay": delay,
    }
    if metrics_start is not None:
        values["metrics_start"] = metrics_start
    try:
        scenario = with_values(load_scenario(shipped_scenario("paper_impact")), values)
    except ScenarioError as exc:
        message = str(exc)
        assert "\n" not in message, message
        key = next((k for k in TIME_RULES if message.startswith(f"{k} = ")), None)
        assert key is not None, message
        assert any(other in message for other in TIME_RULES[key]), message
        event(f"refused by {key}")
        return
    event("runs" + (" with a delay" if delay else ""))
    result = experiment.run(scenario, None)
    assert len(result) >= 2
    assert np.any(result.t >= scenario.timing.window_start)
    if delay > 0:
        assert np.any(result.q_measured[1:] != result.q_measured[0]), "the controller saw only the first reading"
