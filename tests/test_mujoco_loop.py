"""The simulation loop on the MuJoCo plant (mobman_pin.mujoco.loop): the
same controller, sensors, actuators and disturbances as on the rolling
plant; the scenario's [plant]; the result's MuJoCo series saved and loaded;
the command line; the paper's experiments on both plants (validation iii,
docs/design.md "The MuJoCo plant in the loop"); bad input.

Without mujoco the tests that step it skip, unless MOBMAN_PIN_REQUIRE_MUJOCO=1."""

import importlib
import json

import numpy as np
import pytest
from twins import needs_mujoco

from mobman_pin.cli import main
from mobman_pin.exceptions import MobmanError, ParameterError, ScenarioError, SimulationError
from mobman_pin.mujoco import loop as mujoco_loop
from mobman_pin.results.result import SimulationResult
from mobman_pin.scenario import experiment
from mobman_pin.scenario.experiment import warm_start
from mobman_pin.scenario.files import (
    load_scenario,
    scenario_digest,
    scenario_from_table,
    scenario_table,
    shipped_scenario,
    with_values,
)
from mobman_pin.sim import engine as backend
from mobman_pin.sim.sensing import DEFAULT_COUNTS

try:
    import mujoco
except ImportError:
    mujoco = None


def paper(name="paper_impact", **values):
    return with_values(load_scenario(shipped_scenario(name)), {"plant.kind": "mujoco", **values})


_WARM = {}


def gentle(robot, name="paper_impact", **values):
    """The paper's experiment on the slow circle (w = 0.25 rad/s) from the
    rolling plant's state at 10 s (reproduce_mujoco.warm_start): a run the
    wheels can follow (the paper's own start asks for more traction than
    they have, docs/design.md). Returns (scenario on MuJoCo, theta*)."""
    if name not in _WARM:
        slow = with_values(load_scenario(shipped_scenario(name)), {"reference.angular_rate": 0.25})
        _WARM[name] = warm_start(slow, robot, 10.0)
    scenario, theta_star = _WARM[name]
    return with_values(scenario, {"plant.kind": "mujoco", **values}), theta_star


def run_or_partial(scenario, robot, theta_star):
    """The run's result, or the partial one of a run that diverged."""
    try:
        return experiment.run(scenario, robot, theta_star=theta_star)
    except SimulationError as exc:
        return exc.result


def odometry_error(result):
    """Largest distance [m] between the odometry's (x, y) and MuJoCo's true base position."""
    return float(np.linalg.norm(result.q_measured[:, 0:2] - result.base_pose[:, 0:2], axis=1).max())


# ------------------------------------------------------------------ the loop
@needs_mujoco
def test_auto_calls_the_compiled_controller_and_gives_the_python_run(robot):
    """Under auto a MuJoCo run calls the controller's compiled twin (and says
    so); the run is the one the Python controller gives under backend="python"."""
    scenario, theta_star = gentle(robot, duration=0.4, **{"disturbance.instants": [0.1], "disturbance.amplitude": 0.5})
    runs = {name: experiment.run(scenario, robot, theta_star=theta_star, backend=name) for name in ("auto", "python")}
    assert runs["auto"].backend_reason == f"{backend.MUJOCO_PLANT}; {mujoco_loop.COMPILED_TWIN}"
    assert runs["python"].backend_reason == backend.MUJOCO_PLANT
    for name in ("q", "eta", "tau", "d_hat", "base_pose", "wheel_slip"):
        a, b = getattr(runs["auto"], name), getattr(runs["python"], name)
        assert np.abs(a - b).max() < 1e-10, (name, np.abs(a - b).max())


@needs_mujoco
def test_a_policy_without_a_twin_runs_in_python_and_says_why(robot):
    from mobman_pin.control.controller import DecouplingController

    class Clipped(DecouplingController):
        pass

    scenario, theta_star = gentle(robot, duration=0.05)
    setup = experiment.build(scenario, robot, theta_star)
    setup.controller.__class__ = Clipped
    result = mujoco_loop.simulate_mujoco(setup.mujoco, setup.q0, setup.eta0, 0.05, setup.controller)
    assert result.backend_reason.startswith(f"{backend.MUJOCO_PLANT}; the policy runs in Python: ")
    assert "Clipped" in result.backend_reason


@needs_mujoco
def test_the_loop_runs_mujoco_with_sensors_actuators_and_disturbances(robot):
    scenario, theta_star = gentle(
        robot,
        duration=0.6,
        **{
            "sensors.enabled": True,
            "sensors.velocity_cutoff": 100.0,
            "actuators.limits": "urdf",
            "actuators.lag": 0.005,
            "friction.viscous": 0.02,
            "disturbance.instants": [0.2],
            "disturbance.amplitude": 0.5,
            "disturbance.duration": 0.1,
        },
    )
    result = experiment.run(scenario, robot, theta_star=theta_star)
    assert result.plant == "mujoco" and result.metadata["plant"] == "mujoco"
    assert result.backend == "python"
    assert result.backend_reason == f"{backend.MUJOCO_PLANT}; {mujoco_loop.COMPILED_TWIN}"
    n = len(result)
    assert n == 601 and result.base_pose.shape == (n, 6) and result.wheel_slip.shape == (n, 4)
    assert len(result.contact_names) == result.contact_force.shape[1] == 4
    # the robot stands on its contacts: on average they carry its weight
    weight = experiment.build(scenario, robot).mujoco.total_mass() * 9.81
    assert result.contact_force.sum(axis=1).mean() == pytest.approx(weight, rel=0.01)
    # the policy saw measurements, not the state; the actuators lagged; the impact acted
    assert result.q_measured.shape == result.q.shape and not np.array_equal(result.q_measured, result.q)
    assert np.abs(result.tau - result.tau_commanded).max() > 1e-3
    pulse, outside = (result.t >= 0.2) & (result.t < 0.3), (result.t < 0.199) | (result.t > 0.301)
    assert np.abs(result.d[pulse]).min() == 0.5 and np.abs(result.d[outside]).max() == 0.0
    # the joint friction is MuJoCo's damping, -b eta
    np.testing.assert_allclose(result.friction[1:, 0], -0.02 * result.eta[1:, 0], rtol=0.02)
    assert np.linalg.norm(result.ee_error[:, :2], axis=1).max() < 0.02


@needs_mujoco
def test_odometry_drift_stays_small_on_a_rolling_run_and_grows_when_wheels_slip(robot):
    """At mu = 1 the wheels roll: odometry errs by the encoders' resolution,
    the compressed rolling radius (r - delta: delta / r = 16 um / 0.051 m of
    the distance, 0.1 mm over the 0.25 m of 0.5 s) and the slip of at most
    0.5 mm/s (docs/design.md, "The MuJoCo plant"): below 0.5 mm. At mu =
    0.05 each wheel has 0.07-0.15 N m of traction, less than the circle's
    0.6-0.8 N m: the wheels spin and odometry is off by far more."""
    errors = {}
    for mu in (1.0, 0.05):
        scenario, theta_star = gentle(robot, duration=0.5, **{"sensors.enabled": True, "plant.ground_friction": mu})
        result = run_or_partial(scenario, robot, theta_star)
        errors[mu] = odometry_error(result)
        slip = np.abs(result.wheel_slip).max()
        assert (slip < 1e-3) if mu == 1.0 else (slip > 0.05)
        if mu == 0.05:  # the drift grows while the wheels spin
            drift = np.linalg.norm(result.q_measured[:, 0:2] - result.base_pose[:, 0:2], axis=1)
            assert drift[-1] > 2 * drift[len(drift) // 4] > 0
    resolution = robot.wheels.radius * 2 * np.pi / DEFAULT_COUNTS
    assert resolution / 10 < errors[1.0] < 5e-4
    assert errors[0.05] > 10 * errors[1.0]


@needs_mujoco
def test_negative_control_at_friction_005_under_the_papers_circle_the_slip_exceeds_its_threshold(robot):
    """The slip metric can fail: under the paper's circle (2 m/s, from the
    warm start at 10 s, where the wheels need 0.6-0.8 N m) at mu = 0.05 the
    wheels have 0.07-0.15 N m of traction and spin: within 20 ms their slip
    exceeds 0.05 m/s, a hundred times the 0.5 mm/s a rolling wheel stays
    under (docs/design.md, validation ii), which the slow circle at mu = 1
    keeps over the same time."""
    fast, theta_fast = warm_start(load_scenario(shipped_scenario("paper_vibratory")), robot, 10.0)
    fast = with_values(fast, {"plant.kind": "mujoco", "plant.ground_friction": 0.05, "duration": 0.02})
    slow, theta_slow = gentle(robot, "paper_vibratory", duration=0.02)
    spinning = np.abs(run_or_partial(fast, robot, theta_fast).wheel_slip).max()
    rolling = np.abs(run_or_partial(slow, robot, theta_slow).wheel_slip).max()
    assert spinning > 0.05 > 100 * rolling


# ------------------------------------------------------------ validation iii
@needs_mujoco
def test_the_paper_vibration_on_both_plants_stays_within_the_stated_margin(robot):
    """Validation (iii), short (docs/design.md gives the full runs): the
    paper's vibratory experiment (PD-DOB) on the slow circle, 2 s from the
    warm start, both plants. The bound: MuJoCo's max |e| within 10 % plus
    0.25 mm of the rolling plant's: the loop is the same, the plant
    differs by a base tilting by tens of urad (0.5 m above the ground: tens
    of um), the compressed rolling radius (0.3 mm per metre) and slip below
    0.5 mm/s, which the controller corrects as it tracks."""
    errors = {}
    for kind in ("pinocchio", "mujoco"):
        scenario, theta_star = gentle(robot, "paper_vibratory", duration=2.0, **{"plant.kind": kind})
        result = experiment.run(scenario, robot, theta_star=theta_star)
        errors[kind] = np.linalg.norm(result.ee_error[:, :2], axis=1).max()
    assert abs(errors["mujoco"] - errors["pinocchio"]) < 0.1 * errors["pinocchio"] + 2.5e-4
    assert errors["mujoco"] != errors["pinocchio"]


@needs_mujoco
def test_at_the_papers_speed_the_inner_wheel_lifts_off(robot):
    """Why the table's warm start at 2 m/s diverges on MuJoCo: the
    centripetal 2 m/s^2 leaves the inner (left) wheel some 10 N, for which
    it needs mu = 2.3; at mu = 1 it slides and its normal force drops to 0
    within some 10 ms, after which the controller spins the free wheel
    (tests/test_ground_check.py: on a ground that grips it stays down)."""
    scenario, theta_star = warm_start(load_scenario(shipped_scenario("paper_impact")), robot, 10.0)
    result = run_or_partial(with_values(scenario, {"plant.kind": "mujoco", "duration": 0.02}), robot, theta_star)
    left = result.contact_names.index(next(n for n in result.contact_names if "left" in n))
    assert result.contact_force[0, left] > 20.0 and result.contact_force[:, left].min() == 0.0


@needs_mujoco
def test_a_decimated_run_keeps_the_plant_series_of_the_full_run(robot):
    """The plant's own series are computed at the kept samples only
    (record_every): they are the full run's at those samples, to the bit,
    and so is the whole trajectory."""
    scenario, theta_star = gentle(robot, duration=0.1)
    full = experiment.run(scenario, robot, theta_star=theta_star)
    kept = experiment.run(with_values(scenario, {"record_every": 7}), robot, theta_star=theta_star)
    assert kept.samples == full.samples and len(kept) == len(full.t[::7])
    for name in ("q", "eta", "tau", "d_hat", "base_pose", "contact_force", "wheel_slip", "friction"):
        np.testing.assert_array_equal(getattr(kept, name), getattr(full, name)[::7], err_msg=name)


@needs_mujoco
def test_mujoco_warnings_reach_the_result_not_a_file(robot, tmp_path, monkeypatch):
    """A completed run says MuJoCo had nothing to say; a torque MuJoCo
    refuses stops the run, its warning in the partial result's metadata and
    no MUJOCO_LOG.TXT in the working folder."""
    from mobman_pin.mujoco.plant import MujocoPlant

    monkeypatch.chdir(tmp_path)
    scenario, theta_star = gentle(robot, duration=0.02)
    assert experiment.run(scenario, robot, theta_star=theta_star).metadata["mujoco_warnings"] == []
    setup = experiment.build(scenario, robot, theta_star)
    plant = MujocoPlant(setup.plant, friction=1.0, effort_limits=False)
    huge = np.full(robot.k, 1e20)
    with pytest.raises(SimulationError, match="MuJoCo plant diverged") as info:
        mujoco_loop.simulate_mujoco(plant, setup.q0, setup.eta0, 0.02, lambda t, q, eta: huge)
    warnings = info.value.result.metadata["mujoco_warnings"]
    assert warnings[0].startswith("mjWARN_BADCTRL: ") and any("CTRL" in w for w in warnings[1:]), warnings
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------ save and load
@needs_mujoco
def test_a_mujoco_result_saves_and_loads_with_its_series(robot, tmp_path):
    scenario, theta_star = gentle(robot, duration=0.05)
    result = experiment.run(scenario, robot, theta_star=theta_star)
    paths = experiment.save_run(result, tmp_path, "mj")
    loaded = SimulationResult.load(paths["npz"])
    assert loaded.plant == "mujoco" and loaded.contact_names == result.contact_names
    for name in ("base_pose", "contact_force", "wheel_slip", "q", "tau"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert {"base_z", "base_pitch", "slip_left_lat", *(f"contact_{c}" for c in result.contact_names)} <= set(header)
    summary = json.loads(paths["json"].read_text())
    assert summary["plant"] == "mujoco" and summary["scenario"]["plant"]["kind"] == "mujoco"
    # a file whose contact names do not fit its forces is refused in one line
    broken = tmp_path / "broken.npz"
    arrays = dict(np.load(paths["npz"]))
    info = json.loads(str(arrays["info_json"]))
    info["contact_names"] = info["contact_names"][:-1]
    arrays["info_json"] = np.array(json.dumps(info))
    np.savez(broken, **arrays)
    with pytest.raises(MobmanError, match="contact_force has shape") as error:
        SimulationResult.load(broken)
    assert "\n" not in str(error.value)


def test_a_pinocchio_result_has_no_mujoco_series(robot, tmp_path):
    scenario = with_values(load_scenario(shipped_scenario("paper_impact")), {"duration": 0.05})
    result = experiment.run(scenario, robot)
    assert result.plant == "pinocchio" and result.base_pose is None and result.metadata["plant"] == "pinocchio"
    path = result.save(tmp_path / "p.npz")
    assert "base_pose.npy" not in np.load(path).files
    assert SimulationResult.load(path).base_pose is None


# --------------------------------------------------------------- scenarios
def test_the_default_plant_leaves_every_shipped_scenario_as_it_was():
    scenario = load_scenario(shipped_scenario("paper_impact"))
    assert scenario.plant.kind == "pinocchio" and "plant" not in scenario_table(scenario)
    on = with_values(scenario, {"plant.kind": "mujoco"})
    table = scenario_table(on)
    assert table["plant"] == {"kind": "mujoco", "ground_friction": 1.0, "timestep": 0.0005}
    assert scenario_from_table(table) == on.replace(source="")
    assert scenario_digest(on) != scenario_digest(scenario)


@pytest.mark.parametrize(
    "values, match",
    [
        ({"plant.kind": "bullet"}, r"plant.kind = 'bullet': .*pinocchio, mujoco"),
        ({"plant.kind": "mujoco", "plant.ground_friction": -0.1}, r"plant.ground_friction = -0.1: must be >= 0"),
        (
            {"plant.kind": "mujoco", "plant.ground_friction": float("nan")},
            r"plant.ground_friction = nan: must be finite",
        ),
        ({"plant.timestep": 5e-4}, r"plant.timestep = 0.0005: is a MuJoCo setting"),
        ({"plant.kind": "mujoco", "plant.timestep": 3e-4}, r"plant.timestep = 0.0003: must divide dt_plant = 0.001"),
        ({"plant.kind": "mujoco", "plant.timestep": 2e-3}, r"plant.timestep = 0.002: must be at most 0.001 s"),
        ({"plant.kind": "mujoco", "plant.friction": 1.0}, r"plant.friction: unknown key"),
    ],
)
def test_a_bad_plant_is_one_clear_error(values, match):
    with pytest.raises(ScenarioError, match=match) as error:
        with_values(load_scenario(shipped_scenario("paper_impact")), values)
    assert "\n" not in str(error.value)


def test_the_compiled_backend_refuses_the_mujoco_plant():
    with pytest.raises(ParameterError, match="backend = 'compiled': the compiled core cannot run this: the MuJoCo"):
        backend.mujoco_reason("compiled")


def test_without_mujoco_a_mujoco_scenario_names_the_extra(tmp_path, monkeypatch, capsys):
    real = importlib.import_module

    def missing(name, *args):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", missing)
    code = main(["simulate", "paper_impact", "--set", "plant.kind=mujoco", "--out", str(tmp_path), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "pip install 'mobman_pin[mujoco]'" in err


# ------------------------------------------------------------ command line
@needs_mujoco
def test_simulate_runs_a_mujoco_scenario_from_the_command_line(robot, tmp_path, capsys):
    scenario, _ = gentle(robot)
    table = scenario_table(scenario)
    initial = "\n".join(
        f"{key} = {list(map(float, table['initial'][key]))}" for key in ("base", "wheels", "arm", "eta")
    )
    path = tmp_path / "gentle.toml"
    path.write_text(
        f'name = "gentle"\nduration = 0.1\n[initial]\n{initial}\n'
        f"[reference]\nangular_rate = 0.25\nphase = {table['reference']['phase']}\n"
    )
    out = tmp_path / "runs"
    argv = ["simulate", str(path), "--set", "plant.kind=mujoco"]
    assert main([*argv, "--out", str(out), "--quiet", "--verbose"]) == 0
    assert backend.MUJOCO_PLANT in capsys.readouterr().out
    assert SimulationResult.load(out / "gentle.npz").plant == "mujoco"
    assert main([*argv, "--out", str(out), "--backend", "compiled"]) == 2
    assert "the MuJoCo plant has no twin" in capsys.readouterr().err
    # the paper's own start spins the wheels: one line, the partial result saved
    assert main(["simulate", "paper_impact", "--set", "plant.kind=mujoco", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "diverged at t = 0.0030 s" in err and "partial result saved" in err


def test_the_help_texts_show_how_to_choose_the_plant(capsys):
    for command in ("simulate", "compare", "reproduce", "sweep", "animate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "plant.kind=mujoco" in capsys.readouterr().out


# ------------------------------------------------------------------ viewer
@needs_mujoco
def test_a_mujoco_run_is_drawn_on_its_free_base(robot):
    pytest.importorskip("meshcat")
    from mobman_pin.viewer import Scene

    scenario, theta_star = gentle(robot, duration=0.1)
    result = experiment.run(scenario, robot, theta_star=theta_star)
    scene = Scene(robot, result, fps=30)
    assert scene.commands and result.base_pose[:, 2].min() < 0.0  # B sinks into the compliant ground


def test_the_viewer_lifts_links_onto_the_free_base(robot):
    from mobman_pin.viewer.scene import free_base_correction

    q = robot.configuration(0.4, -0.2, 0.7, np.zeros(robot.k))
    pose = np.array([0.4, -0.2, 0.01, 0.02, -0.03, 0.7])
    lifted = free_base_correction(q, pose) @ np.eye(4)  # B's frame at q is the planar pose...
    planar = np.eye(4)
    planar[:2, :2] = [[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]]
    planar[:2, 3] = 0.4, -0.2
    moved = free_base_correction(q, pose) @ planar  # ...moved to the free base
    import pinocchio as pin

    np.testing.assert_allclose(moved[:3, 3], pose[:3], atol=1e-12)
    np.testing.assert_allclose(moved[:3, :3], pin.rpy.rpyToMatrix(*pose[3:]), atol=1e-12)
    assert not np.allclose(lifted, np.eye(4))
