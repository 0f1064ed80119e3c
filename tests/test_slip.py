"""The slip study (mobman_pin.studies.reproduce_slip, docs/design.md "The slip
study"): the low-friction patch of the MuJoCo ground (the friction a wheel's
contact gets inside and outside it, a wheel spinning on it under a torque
that rolls it elsewhere, the tiles agreeing with the plane, bad input), the
study on short runs, the MuJoCo section of ``reproduce`` and the shipped
MuJoCo sweep on a local Dask cluster.

Without mujoco the tests that step it skip, unless MOBMAN_PIN_REQUIRE_MUJOCO=1."""

import importlib.util
import math

import numpy as np
import pytest
import tomllib
from twins import needs_mujoco

from mobman_pin.exceptions import ScenarioError
from mobman_pin.mujoco.model import GROUND_EXTENT, PATCH, GroundPatch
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
from mobman_pin.sim.sensing import DEFAULT_COUNTS
from mobman_pin.studies import reproduce, reproduce_slip
from mobman_pin.sweep.store import COMPLETED

try:
    import mujoco
except ImportError:
    mujoco = None


#: The bound a rolling wheel's slip stays under on MuJoCo [m/s] (docs/design.md, validation ii).
ROLLING_SLIP = 5e-4


def plant(robot, mu=1.0, patch=None):
    """A MuJoCo plant of the shipped robot reset at the paper's start, (6, 4) facing +y, at rest."""
    from mobman_pin.mujoco.plant import MujocoPlant

    scenario = load_scenario(shipped_scenario("paper_impact"))
    q0 = experiment.build(with_values(scenario, {"duration": 0.01}), robot).q0
    p = MujocoPlant(robot, friction=mu, patch=None if patch is None else GroundPatch(**patch))
    p.reset(q0, np.zeros(robot.k))
    return p


def wheel_contacts(p):
    """{wheel or caster geom name: (the other geom's name, friction, condim)} of the current contacts."""
    name = lambda g: mujoco.mj_id2name(p.model, mujoco.mjtObj.mjOBJ_GEOM, g)  # noqa: E731
    out = {}
    for c in p.data.contact[: p.data.ncon]:
        a, b = name(c.geom[0]), name(c.geom[1])
        robot_geom, ground = (a, b) if a in p.contact_geom_ids else (b, a)
        out[robot_geom] = (ground, float(c.friction[0]), int(c.dim))
    return out


def drive(p, torque, seconds):
    """Hold ``torque`` [N m] on both wheels for ``seconds``; returns the largest slip speed [m/s]."""
    slip = 0.0
    for _ in range(int(round(seconds / 1e-3))):
        p.step(np.array([torque, torque, 0.0, 0.0]), 1e-3)
        p.refresh()
        slip = max(slip, float(np.abs(p.wheel_slip()).max()))
    return slip


UNDER = {"friction": 0.05, "x": [5.0, 7.0], "y": [3.0, 5.0]}  # under the robot at (6, 4)
AWAY = {"friction": 0.05, "x": [50.0, 52.0], "y": [50.0, 52.0]}


# --------------------------------------------------------------- the patch
@needs_mujoco
def test_a_wheel_on_the_patch_gets_its_friction_and_off_it_the_grounds(robot):
    """MuJoCo takes a contact's friction from the geom of higher priority (the
    maximum only at equal priority): the tiles outrank the wheels, the
    casters outrank the tiles and stay frictionless."""
    on, off = wheel_contacts(plant(robot, patch=UNDER)), wheel_contacts(plant(robot, mu=0.7, patch=AWAY))
    wheels = [n for n in on if "wheel" in n]
    assert len(wheels) == 2
    for name in wheels:
        assert on[name] == (PATCH, 0.05, 3)
        assert off[name][1:] == (0.7, 3) and off[name][0].startswith("ground")
    casters = [n for n in on if "caster" in n]
    assert casters and all(on[n][2] == 1 and off[n][2] == 1 for n in casters)
    p = plant(robot, patch=UNDER)  # why the tiles must outrank the wheels (priority 1, mu = 1)
    patch = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_GEOM, PATCH)
    for priority in (1, 0):  # equal: the larger friction; lower: the wheel's
        p.model.geom_priority[patch] = priority
        mujoco.mj_forward(p.model, p.data)
        assert all(wheel_contacts(p)[name][1] == 1.0 for name in wheels)


@needs_mujoco
def test_a_torque_that_rolls_the_wheels_elsewhere_spins_them_on_the_patch(robot):
    """0.5 N m on each wheel: within the traction mu N r at mu = 1 (1.3 and 3
    N m), beyond it on the patch's 0.05 (0.07 and 0.15 N m)."""
    assert drive(plant(robot, patch=AWAY), 0.5, 0.05) < ROLLING_SLIP
    assert drive(plant(robot, patch=UNDER), 0.5, 0.05) > 100 * ROLLING_SLIP


@needs_mujoco
def test_tiles_of_the_grounds_friction_give_the_planes_run(robot):
    """The patched ground is boxes, met by MuJoCo's convex collider instead
    of the analytic plane one: at mujoco_model.CCD_TOLERANCE the same 0.5 s
    drive ends where the plane's does, to the nanometre."""
    plane, tiles = plant(robot), plant(robot, patch={"friction": 1.0, "x": [50.0, 51.0], "y": [50.0, 51.0]})
    for p in (plane, tiles):
        drive(p, 0.5, 0.5)
    assert np.abs(plane.base_pose() - tiles.base_pose()).max() < 1e-9
    assert np.linalg.norm(plane.base_pose()[:2] - plane.q()[:2]) == 0.0  # q reads the base pose
    assert abs(plane.base_pose()[1] - 4.0) > 0.05  # it went somewhere


def test_the_patch_is_a_scenario_key_and_absent_leaves_the_table_as_it_was():
    scenario = with_values(load_scenario(shipped_scenario("paper_impact")), {"plant.kind": "mujoco"})
    patched = with_values(scenario, {"plant.patch": {"friction": 0.1, "x": [0, 1], "y": [-1, 2.5]}})
    assert patched.plant.patch == GroundPatch(0.1, (0.0, 1.0), (-1.0, 2.5))
    table = scenario_table(patched)
    assert table["plant"]["patch"] == {"friction": 0.1, "x": [0.0, 1.0], "y": [-1.0, 2.5]}
    assert scenario_from_table(table) == patched.replace(source="")
    assert "patch" not in scenario_table(scenario)["plant"]
    assert scenario_digest(patched) != scenario_digest(scenario)
    assert with_values(patched, {"plant.patch.friction": 0.2}).plant.patch.friction == 0.2  # a dotted key sweeps it


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"friction": float("nan"), "x": [0, 1], "y": [0, 1]}, r"plant.patch.friction = nan: must be finite"),
        ({"friction": -0.1, "x": [0, 1], "y": [0, 1]}, r"plant.patch.friction = -0.1: must be >= 0"),
        ({"friction": 0.1, "x": [1, 1], "y": [0, 1]}, r"plant.patch.x = \[1.0, 1.0\]: must be \[low, high\]"),
        ({"friction": 0.1, "x": [0, 1], "y": [2, -1]}, r"plant.patch.y = \[2.0, -1.0\]: must be \[low, high\]"),
        ({"friction": 0.1, "x": [0, 1, 2], "y": [0, 1]}, r"plant.patch.x = .*2 numbers"),
        ({"friction": 0.1, "x": [0, GROUND_EXTENT], "y": [0, 1]}, r"plant.patch.x = .*inside \+-200 m"),
        ({"friction": 0.1, "x": [0, 1]}, r"plant.patch = .*has no 'y'"),
        ({"friction": 0.1, "x": [0, 1], "y": [0, 1], "mu": 1}, r"plant.patch.mu = 1: unknown key"),
        (0.1, r"plant.patch = 0.1: expected a table"),
    ],
)
def test_a_bad_patch_is_one_clear_error(patch, match):
    with pytest.raises(ScenarioError, match=match) as error:
        with_values(load_scenario(shipped_scenario("paper_impact")), {"plant.kind": "mujoco", "plant.patch": patch})
    assert "\n" not in str(error.value)


def test_a_patch_on_the_pinocchio_plant_is_one_clear_error():
    patch = {"friction": 0.1, "x": [0, 1], "y": [0, 1]}
    with pytest.raises(ScenarioError, match=r"plant.patch = .*is a MuJoCo setting") as error:
        with_values(load_scenario(shipped_scenario("paper_impact")), {"plant.patch": patch})
    assert "\n" not in str(error.value)


def test_the_study_patch_lies_on_the_bases_circle():
    """The patch crosses the base's path: the slow circle's base runs about
    (3, 3) at some 1.8 m (its end effector on the circle of radius 2)."""
    patch = GroundPatch(**reproduce_slip.PATCH)
    angles = np.linspace(0.0, 2.0 * math.pi, 721)
    inside = [patch.contains(3.0 + 1.8 * math.cos(a), 3.0 + 1.8 * math.sin(a)) for a in angles]
    assert 0.1 < np.mean(inside) < 0.5


# ---------------------------------------------------------------- the study
#: Two conditions of the study: mu = 1 and the patch under the warm start's
#: base at (2.1, 4.6), so that the wheels reach it at once.
SHORT_CONDITIONS = (
    ("mu = 1.0", {"plant.ground_friction": 1.0}, None),
    ("patch", {"plant.patch": {"friction": 0.05, "x": [1.5, 2.6], "y": [4.2, 5.0]}}, None),
)


@pytest.fixture(scope="module")
def short_study():
    """:data:`SHORT_CONDITIONS`, 0.3 s each, every variant, in this process."""
    return reproduce_slip.slip_study(["duration=0.3"], conditions=SHORT_CONDITIONS)


@needs_mujoco
def test_the_study_on_worker_processes_is_the_serial_one(short_study):
    """The study's runs computed on two worker processes (as mobman
    reproduce computes them) give the serial run's table and series to the
    digit, the slipping runs on the patch included."""
    from mobman_pin.studies.pool import ProcessPool

    with ProcessPool(2) as pool:
        rows = reproduce_slip.plan_slip_study(pool, ["duration=0.3"], SHORT_CONDITIONS)()
    assert reproduce_slip.slip_table(rows) == reproduce_slip.slip_table(short_study)
    assert [r["condition"] for r in rows] == [r["condition"] for r in short_study]
    for parallel, serial in zip(rows, short_study):
        for key in ("t", "drift_m", "slip_m_s"):
            assert np.array_equal(parallel["series"][key], serial["series"][key])


@needs_mujoco
def test_the_study_measures_drift_slip_error_and_the_observer(short_study, robot):
    rows = {(r["condition"], r["controller"], r["pose"]): r for r in short_study}
    assert len(rows) == 8
    resolution = robot.wheels.radius * 2 * np.pi / DEFAULT_COUNTS
    for (condition, controller, pose), r in rows.items():
        assert r["ended"] == "completed" or condition == "patch"
        if condition == "mu = 1.0":  # rolling: the encoders, the compressed radius (0.3 mm per metre)
            assert r["slipping"] == 0.0 and r["slip_max_m_s"] < ROLLING_SLIP
            assert resolution / 10 < r["drift_max_m"] < 2.5e-4 and r["max_error_m"] < 0.05
        else:  # on the patch the wheels spin: drift grows far beyond
            assert r["slipping"] > 0.5 and r["slip_max_m_s"] > 100 * ROLLING_SLIP
            assert r["drift_max_m"] > 10 * rows[("mu = 1.0", controller, pose)]["drift_max_m"]
        assert (r["dhat_roll_N_m"] is None) == (controller == "PD")
        series = r["series"]
        assert len(series["t"]) == len(series["drift_m"]) == len(series["slip_m_s"]) > 10
    assert rows[("patch", "PD-DOB", "odometry")]["dhat_slip_N_m"] is not None


@needs_mujoco
def test_the_odometry_replay_is_the_runs_own_odometry(robot):
    """The drift of an external-pose run is the odometry that would have
    run: replayed from the encoders, it equals the odometry a run used (the
    controller sees it one period later: physical_impact's delay = 1)."""
    base, _ = reproduce_slip.study_scenario(["duration=0.3"])
    variant = with_values(base, dict(reproduce_slip.SENSING)["odometry"])
    warm, theta_star = warm_start(variant, robot, reproduce_slip.WARM_START)
    scenario = with_values(warm, {"plant.kind": "mujoco", "plant.ground_friction": 0.3})
    result = experiment.run(scenario, robot, theta_star=theta_star)
    replay = reproduce_slip.odometry_poses(result, robot, scenario)
    delay = scenario.sensors.delay
    assert delay == 1
    assert np.abs(replay[:-delay, 0:2] - result.q_measured[delay:, 0:2]).max() < 1e-12


@needs_mujoco
def test_the_table_and_figure_hold_every_run(short_study, tmp_path):
    lines = reproduce_slip.slip_table(short_study)
    assert len([line for line in lines if line.startswith("| patch |")]) == 4
    assert "odometry drift: max, final [mm]" in lines[2]
    path = reproduce_slip.plot_slip_study(short_study, tmp_path / "slip.png")
    assert path.stat().st_size > 20_000
    assert all("series" not in r for r in reproduce_slip.summary_rows(short_study))


#: The statement of a chaotic run lost beyond 1 m or stopped.
LOST = "lost: >= 1 m or stopped"


def row(slipping, error, drift=0.02, dhat=None, ended="completed"):
    """A study row as slip_study makes it, with the measures a table reads."""
    return {
        "condition": "c",
        "controller": "PD-DOB",
        "pose": "odometry",
        "ended": ended,
        "slipping": slipping,
        "max_error_m": error,
        "drift_max_m": drift,
        "drift_final_m": drift,
        "slip_max_m_s": 30.0,
        "slip_rms_m_s": 8.0,
        "dhat_slip_N_m": dhat,
        "dhat_roll_N_m": 0.38 if dhat else None,
    }


@pytest.mark.parametrize(
    "r, cells",
    [
        (row(1.0, 25.5619, 25.41, 656.0), [LOST, ">= 1 m", "above 10", "more than 50", ">= 100 N m slipping"]),
        (row(0.9, 7.0077, 7.37, 263.0), [LOST, ">= 1 m", "above 10", "more than 50", ">= 100 N m slipping"]),
        (row(0.3, None, 5.5, None, "stopped at t = 5.471 s: x"), [LOST, ">= 1 m", "above 10", "1 to 50", ""]),
        (row(0.02, 0.0449, 0.0102), [">= 0.01 m", ">= 0.01 m", "above 10", "1 to 50", ""]),
        (row(0.6, 0.35, 0.0), [">= 0.1 m", "0 m", "above 10", "more than 50", ""]),
    ],
)
def test_a_chaotic_row_states_what_holds_on_any_build(r, cells):
    """A row whose wheels slip in more than 1 % of its samples gives the
    decade of its error below 1 m and of its drift up to 1 m, not digits
    that change with MuJoCo's build (mu = 0.1: 25561.9 mm on one, 7007.7 mm
    on another, two decades), and a run lost beyond 1 m or stopped (which
    of the two changes with the build too) as one statement."""
    assert reproduce_slip.is_chaotic(r)
    assert reproduce_slip.chaotic_cells(r) == cells


def test_a_row_that_rolls_keeps_its_digits():
    r = row(0.0, 0.000509, 0.009986, None)
    assert not reproduce_slip.is_chaotic(r) and not reproduce_slip.is_chaotic(row(0.01, 0.01))
    line = next(x for x in reproduce_slip.slip_table([r]) if x.startswith("| c |"))
    assert "| 0.509 | 9.986, 9.986 | 3e+04, 8e+03 | 0.0 |" in line


@needs_mujoco
@pytest.mark.slow
def test_a_fresh_study_gives_the_committed_rows():
    """Two rows of the study run afresh, full length, on both cores (PD-DOB
    with its estimate's column: mu = 1 with the external pose, rolling; mu
    = 0.1 on odometry, every wheel spinning), give the committed
    reproduction's rows (docs/reproduction/results.md) line for line: the
    rolling one to the digit, the chaotic one as its statements."""
    from pathlib import Path

    from mobman_pin.studies.pool import ProcessPool

    committed = (Path(__file__).parents[1] / "docs" / "reproduction" / "results.md").read_text().splitlines()
    conditions = tuple(c for c in reproduce_slip.CONDITIONS if c[0] in ("mu = 1.0", "mu = 0.1"))
    chosen = {("mu = 1.0", "PD-DOB", "external"), ("mu = 0.1", "PD-DOB", "odometry")}
    with ProcessPool(2) as pool:
        rows = reproduce_slip.plan_slip_study(pool, None, conditions, only=chosen.__contains__)()
    fresh = [line for line in reproduce_slip.slip_table(rows) if line.startswith("| mu = ")]
    assert len(fresh) == 2 and sum("more than 50" in line for line in fresh) == 1
    assert all(line in committed for line in fresh), [line for line in fresh if line not in committed]


@needs_mujoco
def test_reproduce_writes_the_mujoco_section(tmp_path):
    conditions = (("mu = 0.5", {"plant.ground_friction": 0.5}, None),)
    section, figures = reproduce.run_mujoco(tmp_path, ["duration=0.2"], None, conditions, tiago=False)
    assert [r["condition"] for r in section["slip"]] == ["mu = 0.5"] * 4
    assert figures["slip_study"].exists()
    text = "\n".join(reproduce.mujoco_table({"mujoco": section}))
    assert "The slip study on MuJoCo" in text and "| mu = 0.5 | PD-DOB | external |" in text


def test_without_mujoco_reproduce_skips_its_section_with_one_line(tmp_path, monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a))
    section, figures = reproduce.run_mujoco(tmp_path, None, None)
    assert section == {"skipped": reproduce.MUJOCO_SKIPPED} and figures == {}
    assert capsys.readouterr().out == reproduce.MUJOCO_SKIPPED + "\n"
    assert reproduce.mujoco_table({"mujoco": section}) == ["", reproduce.MUJOCO_SKIPPED]
    assert "pip install 'mobman_pin[mujoco]'" in reproduce.MUJOCO_SKIPPED


# ---------------------------------------------------------------- the sweep
def shipped_sweep():
    from mobman_pin.sweep import SWEEP_DIR

    path = SWEEP_DIR / "mujoco_slip.toml"
    return path, tomllib.loads(path.read_text())


def test_the_shipped_mujoco_sweep_starts_from_the_studys_warm_start(robot):
    from mobman_pin.sweep import load_sweep

    path, raw = shipped_sweep()
    sweep = load_sweep(path)
    assert sweep.n_runs == 80 and list(sweep.variants) == ["PD", "PD-DOB"]
    scenario, info = sweep.scenario(79)
    assert scenario.plant.kind == "mujoco" and 0.05 <= scenario.plant.ground_friction <= 1.0
    assert 0.0 <= scenario.uncertainty.payload <= 2.0 and info["variant"] == "PD-DOB"
    base, length = reproduce_slip.study_scenario()
    warm, _ = warm_start(base, robot, reproduce_slip.WARM_START)
    expected, got = scenario_table(warm), scenario_table(sweep.base)
    assert got["initial"] == expected["initial"] and got["reference"] == expected["reference"]
    assert got["duration"] == length and got["disturbance"]["instants"] == expected["disturbance"]["instants"]


@needs_mujoco
def test_the_mujoco_sweep_runs_on_a_local_cluster(tmp_path):
    """Two samples of the shipped sweep, 0.3 s each, on two worker
    processes (each imports mujoco and builds the plant) and serially: the
    same rows; and the sweep's report of them."""
    pytest.importorskip("dask.distributed")
    pytest.importorskip("pyarrow")
    from mobman_pin.sweep import close_cluster, local_cluster, read_rows, run, sweep_from_dict
    from mobman_pin.sweep.report import report

    path, raw = shipped_sweep()
    raw = {**raw, "samples": 2, "set": {**raw["set"], "duration": 0.3}}
    sweep = sweep_from_dict(raw, path)
    run(sweep, out=tmp_path / "serial", workers=0)
    client = local_cluster(2)
    try:
        summary = run(sweep, client=client, out=tmp_path / "cluster")
    finally:
        close_cluster(client)
    keys = ("run", "variant", "status", "max_abs_e", "param.plant.ground_friction", "param.uncertainty.payload")
    serial = [{k: r[k] for k in keys} for r in read_rows(tmp_path / "serial")]
    assert summary["computed"] == 4 and [{k: r[k] for k in keys} for r in read_rows(tmp_path / "cluster")] == serial
    assert all(r["status"] in COMPLETED for r in serial)
    summary = report(tmp_path / "cluster", worst_runs=False)
    assert list(summary["variants"]) == ["PD", "PD-DOB"] and summary["swept"] == [
        "plant.ground_friction",
        "uncertainty.payload",
    ]
    assert "PD-DOB" in (tmp_path / "cluster" / "report.md").read_text()


def test_a_run_the_controller_stops_is_a_row_up_to_its_last_sample(monkeypatch):
    """A singular arm raises without a partial result: the study runs the
    scenario again up to the last sample before the one that raised (the
    loop's progress reports each next sample's time)."""
    from mobman_pin.exceptions import SingularConfigurationError

    calls = []

    def fake_run(scenario, robot, progress=None, theta_star=None):
        calls.append(scenario.timing.duration)
        if len(calls) == 1:
            for i in range(1, 1235):
                progress(i * 1e-3)
            raise SingularConfigurationError("Phi_r", float("inf"), "arm angles [0.8, 0]")
        return "the shorter run"

    monkeypatch.setattr(reproduce_slip, "run", fake_run)
    scenario = load_scenario(shipped_scenario("paper_impact"))
    result, ended = reproduce_slip._run(scenario, None, None, None)
    assert calls == [30.0, pytest.approx(1.233)] and result == "the shorter run"
    assert ended == "stopped at t = 1.234 s: decoupling matrix Phi_r is singular at arm angles [0.8, 0]"
