"""The typed boundary between Python and the compiled core.

Every setting a component hands over is written into a bound C++ struct
field by field, and must read back unchanged from it; every field of those
structs is set by some shipped component; the series the core writes are
results.SERIES; the arrays it writes into are checked before it writes.
"""

import dataclasses

import numpy as np
import pytest
from twins import require_core

from mobman_pin.compiled import bridge as core
from mobman_pin.compiled import loop as compiled
from mobman_pin.control.laws.registry import ENTRIES
from mobman_pin.control.references import ArmCircle, Circle, FigureEight, StraightLine
from mobman_pin.results.metrics import RunningMetrics
from mobman_pin.results.result import SERIES
from mobman_pin.scenario.experiment import build, run
from mobman_pin.scenario.files import load_scenario, shipped_scenario, shipped_scenarios
from mobman_pin.sim import engine as backend
from mobman_pin.sim.actuation import Actuators
from mobman_pin.sim.disturbances import Combined, Impact, Vibratory
from mobman_pin.sim.friction import Friction
from mobman_pin.sim.rolling import Recorder
from mobman_pin.sim.sensing import Sensors

require_core()

_core = core._core

#: Runs that between them use every kind of every component the core has.
RUNS = [(name, []) for name in shipped_scenarios()] + [
    ("paper_impact", ["reference.kind=figure_eight"]),
    ("paper_impact", ["reference.kind=line", "disturbance.kind=none"]),
    ("paper_impact", ["observer.form=literal", "observer.order=2"]),
    (
        "paper_impact",
        [
            "sensors.enabled=true",
            "sensors.position_noise=1e-4",
            "sensors.pose=external",
            "sensors.pose_noise=[1e-3, 1e-3, 1e-3]",
            "actuators.limits=[3.0, 3.0, 2.0, 2.0]",
            "actuators.lag=0.01",
            "friction.coulomb=0.2",
        ],
    ),
    ("tiago_circle", ["task.output=pose"]),
    ("paper_impact", ["controller.law=pid", "controller.integral_limit=0.5"]),
    ("paper_impact", ["controller.law=smc"]),
    ("paper_impact", ["controller.law=super_twisting"]),
    ("paper_impact", ["controller.law=tde", "controller.m_bar=[0.004, 0.003, 0.06, 0.007]"]),
    ("tiago_circle", ["controller.law=tde"]),
    ("tiago_circle", ["controller.law=adrc", "controller.order=2"]),
    ("physical_impact", ["controller.allocation=qp"]),
    ("physical_impact", ["controller.allocation=qp", "controller.tau_rate=500", "controller.weights=[1, 1, 2, 2]"]),
    ("tiago_circle", ["controller.allocation=qp", 'actuators.limits="urdf"', "controller.law=pid"]),
]


def handed_over(monkeypatch):
    """Run RUNS on the core briefly; the settings each handed over and the structs made of them."""
    seen = []
    structs = core.structs

    def spy(*settings):
        made = structs(*settings)
        names = ("reduction", "controller", "disturbance", "sensors", "actuators", "friction", "timing")
        seen.extend((made[name], given) for name, given in zip(names, settings))
        return made

    monkeypatch.setattr(core, "structs", spy)
    for name, overrides in RUNS:
        result = run(
            load_scenario(shipped_scenario(name), overrides + ["duration=0.01", "metrics_start=0"]), backend="compiled"
        )
        assert result.backend == "compiled", (name, overrides)
    return seen


def walk(struct, given, used: dict):
    """Check every value of ``given`` reads back from ``struct``; note the fields set, per struct type."""
    if given is None:
        assert struct is None
        return
    if isinstance(given, list):
        assert len(struct) == len(given)
        for s, g in zip(struct, given):
            walk(s, g, used)
        return
    used.setdefault(type(struct).__name__, set()).update(given)
    for name, value in given.items():
        read = getattr(struct, name)
        if isinstance(value, tuple):  # (the core's class, its table): a law's twin
            assert type(read).__name__ == value[0], (type(struct).__name__, name, read)
            walk(read, value[1], used)
        elif isinstance(value, dict):
            walk(read, value, used)
        elif name == "kind":
            assert read.name == value, (type(struct).__name__, name)
        elif isinstance(value, list) and value and isinstance(value[0], np.ndarray):
            assert all(np.array_equal(r, v) for r, v in zip(read, value)) and len(read) == len(value), name
        else:
            assert np.array_equal(np.asarray(read), np.asarray(value)), (type(struct).__name__, name, read, value)


def test_every_setting_reaches_the_core_and_every_field_is_set(monkeypatch):
    used = {}
    for struct, given in handed_over(monkeypatch):
        walk(struct, given, used)
    bound = {
        "Reduction",
        "ControllerSettings",
        "Outputs",
        "PlanarReference",
        "ArmReference",
        "Redundancy",
        "Observer",
        "PIDLaw",
        "SlidingModeLaw",
        "SuperTwistingLaw",
        "TimeDelayLaw",
        "ADRCLaw",
        "QPSettings",
        "DisturbancePart",
        "Sensors",
        "Actuators",
        "Friction",
        "Timing",
    }
    assert set(used) == bound
    assert {entry.law.twin for entry in ENTRIES.values()} <= bound  # every registered law has its class
    for name in bound:
        assert used[name] == set(core.fields(getattr(_core, name))), name


def test_the_robots_joints_reach_the_core(robot):
    model = robot.model
    given = {"type": "JointModelRZ", "parent": 3, "mass": 2.5, "placement": model.jointPlacements[2].homogeneous}
    with pytest.raises(ValueError, match="JointSpec needs axis, inertia, lever, not handed over"):
        core.fill(_core.JointSpec, given, "joint")
    spec = core.fill(
        _core.JointSpec, {**given, "axis": np.zeros(3), "lever": np.zeros(3), "inertia": np.eye(3)}, "joint"
    )
    assert (spec.type, spec.parent, spec.mass) == ("JointModelRZ", 3, 2.5)
    assert np.array_equal(spec.placement, model.jointPlacements[2].homogeneous)
    assert set(core.fields(_core.JointSpec)) == {"type", "parent", "placement", "axis", "mass", "lever", "inertia"}


def test_a_field_the_core_lacks_or_a_wrong_type_is_refused_by_name():
    from mobman_pin.sim.friction import Friction

    friction = Friction().core_settings(4)
    with pytest.raises(ValueError, match="Friction has no field 'stiction'"):
        core.fill(_core.Friction, {**friction, "stiction": 1.0}, "friction")
    timing = {name: getattr(_core.Timing(), name) for name in core.fields(_core.Timing)}
    with pytest.raises(ValueError, match="timing.substeps does not fit"):
        core.fill(_core.Timing, {**timing, "substeps": "ten"}, "timing")
    with pytest.raises(ValueError, match="the compiled core has no disturbance noise"):
        core.fill(_core.DisturbancePart, {"kind": "noise"}, "disturbance")


@pytest.mark.parametrize("name", ["Friction", "Timing", "Sensors", "Actuators", "Observer", "QPSettings", "Outputs"])
def test_a_field_left_out_is_an_error_not_a_zero(name):
    """Each struct without a kind needs every field: one left out is named."""
    struct = getattr(_core, name)
    names = core.fields(struct)
    with pytest.raises(ValueError, match=rf"the core's {name} needs {names[0]}(, | not handed over)"):
        core.fill(struct, {}, name.lower())


def test_the_cores_series_are_results_series():
    assert tuple(_core.SERIES) == SERIES


def window_of(overrides=()):
    """A compiled simulation of paper_impact and the recorder it writes into."""
    scenario = load_scenario(shipped_scenario("paper_impact"), ["duration=0.01", "metrics_start=0", *overrides])
    setup = build(scenario)
    start = compiled.prepare(setup.plant, setup.controller, setup.disturbance, None, None, None, "compiled")
    n = 11
    rec = Recorder(setup.plant, n, False, 1, RunningMetrics(0.0, 1e-3, 100), "")
    sim = start({"dt_control": 1e-3, "dt_plant": 1e-3, "substeps": 1, "n_samples": n}, rec, setup.q0, setup.eta0)
    return sim, rec


def test_a_window_is_checked_before_the_core_writes_into_it():
    sim, rec = window_of()
    good = rec.buffers()
    index = SERIES.index
    narrow = list(good)
    narrow[index("eta")] = np.zeros((11, 3))
    with pytest.raises(ValueError, match="'eta' does not have the series' width"):
        sim.set_window(narrow, 0, 11, None)
    short = list(good)
    short[index("ee")] = np.zeros((5, 3))
    with pytest.raises(ValueError, match="'ee' .* rows"):
        sim.set_window(short, 0, 11, None)
    with pytest.raises(ValueError, match="one array per series"):
        sim.set_window(good[:-1], 0, 11, None)
    for bad in (np.zeros((11, 4), dtype=np.float32), np.zeros((4, 11)).T, [[0.0] * 4] * 11):
        wrong = list(good)
        wrong[index("tau")] = bad
        with pytest.raises(TypeError):  # no silent copy the core would write into instead
            sim.set_window(wrong, 0, 11, None)
    sim.set_window(good, 0, 11, None)
    assert sim.advance(1.0) == _core.COMPLETED and np.all(rec.window["t"] == np.arange(11) * 1e-3)


#: Each settings record with a twin, from a base value, and another valid value of each of its fields.
RECORDS = {
    Circle: (Circle(), {"center": (1.0, 2.0), "radius": 1.5, "angular_rate": 0.7, "phase": 0.3}),
    FigureEight: (FigureEight(), {"center": (1.0, 2.0), "size": 1.5, "angular_rate": 0.7}),
    StraightLine: (StraightLine(), {"start": (1.0, 2.0), "velocity": (0.1, 0.2)}),
    ArmCircle: (ArmCircle(), {"radius": 0.1, "angular_rate": 2.0, "plane": "xy", "phase": 0.3}),
    Vibratory: (
        Vibratory((1.0, 1.0), (1.0, 1.0), (0.0, 0.0)),
        {"amplitudes": (1.0, 2.0), "frequencies": (3.0, 4.0), "phases": (0.1, 0.2)},
    ),
    Impact: (
        Impact((12.0,), 5.0, 0.3, "rectangle"),
        {"instants": (1.0,), "amplitude": 2.0, "duration": 0.1, "shape": "half_sine"},
    ),
    Friction: (Friction(), {"viscous": 0.1, "coulomb": 0.2, "smoothing_speed": 0.05}),
    Actuators: (Actuators(), {"limits": (3.0, 3.0, 2.0, 2.0), "lag": 0.01}),
    Sensors: (
        Sensors(enabled=True),
        {
            "counts": 1024,
            "velocity_cutoff": 50.0,
            "position_noise": 1e-4,
            "velocity_noise": 1e-3,
            "delay": 2,
            "pose": "external",
            "pose_noise": (1e-3, 1e-3, 1e-3),
        },
    ),
}
#: Fields that reach the core another way: whether sensors are modelled at
#: all, and the seed of the noise table each window brings.
ELSEWHERE = {Sensors: {"enabled", "seed"}}


def core_form(record, robot):
    """What a record hands the core for a run of ``robot`` at 1 ms from rest."""
    if isinstance(record, Sensors):
        q0 = robot.configuration(0.0, 0.0, 0.0, [0.1] * robot.k)
        return record.model(robot, q0, np.zeros(robot.k), 1e-3).core_settings()
    if isinstance(record, Actuators):
        return record.model(robot, 1e-3).core_settings()
    if isinstance(record, Friction):
        return record.core_settings(robot.k)
    return record.core_parts() if hasattr(record, "core_parts") else record.core_settings()


def same(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and a and not isinstance(a[0], float):
        return isinstance(b, list) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return np.shape(a) == np.shape(b) and np.array_equal(a, b)


def test_every_record_with_a_twin_is_walked_below():
    for kind in backend.TWINS:
        if dataclasses.is_dataclass(kind) and dataclasses.fields(kind) and kind is not Combined:
            assert kind in RECORDS, kind


@pytest.mark.parametrize("kind", list(RECORDS), ids=lambda kind: kind.__name__)
def test_every_field_of_a_record_changes_what_the_core_gets(kind, robot):
    """A record's new field fails here until it reaches the core (or says where it goes)."""
    base, changed = RECORDS[kind]
    assert {f.name for f in dataclasses.fields(kind)} == set(changed) | ELSEWHERE.get(kind, set())
    before = core_form(base, robot)
    for name, value in changed.items():
        assert not same(before, core_form(dataclasses.replace(base, **{name: value}), robot)), name


def test_a_law_names_its_twin_and_a_class_the_core_lacks_is_refused():
    scenario = load_scenario(shipped_scenario("paper_impact"), ["controller.law=pid", "observer.form=off"])
    settings = build(scenario).controller.core_settings()
    twin, table = settings["law"]
    assert twin == "PIDLaw" and set(table) == set(core.fields(_core.PIDLaw))
    made = core.fill(_core.ControllerSettings, settings, "controller")
    assert type(made.law) is _core.PIDLaw and np.array_equal(made.law.ki, table["ki"])
    with pytest.raises(ValueError, match="the compiled core has no class 'GainScheduledLaw' \\(controller.law\\)"):
        core.fill(_core.ControllerSettings, {**settings, "law": ("GainScheduledLaw", table)}, "controller")
    with pytest.raises(ValueError, match="the core's PIDLaw needs dt, not handed over \\(controller.law\\)"):
        core.fill(
            _core.ControllerSettings,
            {**settings, "law": (twin, {k: v for k, v in table.items() if k != "dt"})},
            "controller",
        )
