"""Paths named inside a file resolve inside that file's folder, the
package's data or MOBMAN_PIN_ROOTS (mobman_pin/common/confinement.py); paths the
user gives on the command line are the user's own."""

import re

import pytest

import mobman_pin as mp
from mobman_pin.cli import main
from mobman_pin.common.confinement import ROOTS_ENV, ConfinementError, confine
from mobman_pin.scenario.files import load_scenario


@pytest.fixture
def layout(tmp_path):
    """project/scenarios/s.toml beside an outside folder holding a robot."""
    outside = tmp_path / "outside"
    outside.mkdir()
    robot = outside / "robot.urdf"
    robot.write_text(mp.paper_robot_urdf().read_text())
    scenarios = tmp_path / "project" / "scenarios"
    scenarios.mkdir(parents=True)
    (scenarios / "inside.urdf").write_text(mp.paper_robot_urdf().read_text())
    (scenarios / "link.urdf").symlink_to(robot)
    return {"root": tmp_path, "robot": robot, "scenarios": scenarios}


def scenario_naming(folder, urdf: str):
    path = folder / "s.toml"
    path.write_text(f'name = "s"\nduration = 0.1\n[robot]\nurdf = "{urdf}"\n')
    return path


@pytest.mark.parametrize("urdf", ["../../outside/robot.urdf", "{root}/outside/robot.urdf", "link.urdf", "/etc/passwd"])
def test_a_scenario_cannot_name_a_urdf_outside_its_folder(layout, urdf):
    path = scenario_naming(layout["scenarios"], urdf.format(root=layout["root"]))
    with pytest.raises(ConfinementError, match=r"the URDF .* resolves to .*outside the folders"):
        load_scenario(path)


def test_inside_the_folder_the_package_data_and_the_listed_roots_are_allowed(layout, monkeypatch):
    assert load_scenario(scenario_naming(layout["scenarios"], "inside.urdf")).robot.urdf.endswith("inside.urdf")
    shipped = mp.paper_robot_urdf()
    assert load_scenario(scenario_naming(layout["scenarios"], str(shipped))).robot.urdf == str(shipped.resolve())
    monkeypatch.setenv(ROOTS_ENV, str(layout["root"] / "outside"))
    loaded = load_scenario(scenario_naming(layout["scenarios"], "link.urdf"))
    assert loaded.robot.urdf == str(layout["robot"].resolve())  # the link resolved, then allowed


def test_a_path_given_on_the_command_line_is_not_confined(layout):
    path = scenario_naming(layout["scenarios"], "inside.urdf")
    loaded = load_scenario(path, [f"robot.urdf={layout['robot']}"])
    assert loaded.robot.urdf == str(layout["robot"])


def test_the_command_line_says_it_in_one_line(layout, capsys):
    path = scenario_naming(layout["scenarios"], "../../outside/robot.urdf")
    assert main(["simulate", str(path), "--out", str(layout["root"] / "runs"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mobman: error: ") and ROOTS_ENV in err[0]
    assert not (layout["root"] / "runs").exists() or not any((layout["root"] / "runs").iterdir())


def test_confine_resolves_relative_to_the_naming_file(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "m.stl").write_text("x")
    assert confine("m.stl", tmp_path / "a" / "r.urdf", "mesh 'm.stl'") == (tmp_path / "a" / "m.stl").resolve()
    with pytest.raises(ConfinementError, match=r"r.urdf: mesh '../b.stl' resolves to .*/b.stl, outside"):
        confine("../b.stl", tmp_path / "a" / "r.urdf", "mesh '../b.stl'")


@pytest.fixture
def custom_robot_result(layout, tmp_path):
    """A saved result of a short run of a robot whose URDF lies outside the
    result's folder (as the user's own results often are)."""
    from mobman_pin.scenario.experiment import run, save_run
    from mobman_pin.scenario.files import scenario_from_table

    scenario = scenario_from_table({"name": "custom", "duration": 0.05, "robot": {"urdf": str(layout["robot"])}})
    folder = tmp_path / "results"
    return save_run(run(scenario), folder, "custom")["npz"]


def test_a_result_cannot_name_a_urdf_outside_its_folder_but_the_user_can(custom_robot_result, layout, capsys):
    html = custom_robot_result.parent / "x.html"
    assert main(["animate", "--result", str(custom_robot_result), "--html", str(html)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(r"custom.npz: the URDF .*robot.urdf' resolves to .*outside the folders", err[0])
    assert not html.exists()
    # the same URDF given on the command line is the user's own
    assert (
        main(["animate", "--result", str(custom_robot_result), "--urdf", str(layout["robot"]), "--html", str(html)])
        == 0
    )
    assert html.stat().st_size > 0


def test_urdf_goes_with_result(capsys, tmp_path):
    assert main(["animate", "--scenario", "paper_impact", "--urdf", "x.urdf", "--html", str(tmp_path / "x.html")]) == 2
    assert "--urdf goes with --result" in capsys.readouterr().err


def test_a_sweep_cannot_name_a_scenario_outside_its_folder(layout, capsys):
    outside = layout["root"] / "outside" / "base.toml"
    outside.write_text('name = "base"\nduration = 0.05\n')
    sweep = layout["scenarios"] / "sweep.toml"
    sweep.write_text('name = "sw"\nscenario = "../../outside/base.toml"\nsamples = 1\n')
    assert main(["sweep", str(sweep), "--out", str(layout["root"] / "out"), "--workers", "0", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(
        r"sweep.toml: the scenario '../../outside/base.toml' resolves to .*outside", err[0]
    )
    from mobman_pin.sweep import sweep_from_dict

    # a table built in Python is the user's own
    assert sweep_from_dict({"scenario": str(outside), "samples": 1}).base.name == "base"


def test_a_sweep_folder_cannot_name_a_urdf_outside_it(layout, tmp_path, capsys):
    """A colleague's sweep folder whose runs used a URDF of theirs: its
    report re-simulates nothing from a URDF outside the folder."""
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "sw"\nscenario = "paper_impact"\nsamples = 1\n[set]\nduration = 0.05\n')
    folder = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                str(sweep),
                "--out",
                str(folder),
                "--workers",
                "0",
                "--quiet",
                "--no-worst",
                "--set",
                f"robot.urdf={layout['robot']}",
            ]
        )
        == 0
    )  # the user's own path: allowed
    capsys.readouterr()
    assert main(["sweep-report", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(r"sweep.json: the URDF .*robot.urdf' resolves to .*outside", err[0]), err
    assert not (folder / "worst").exists()


@pytest.mark.parametrize(
    "table, message",
    [({"robot": []}, r"\[robot\] must be a table"), ({"controller": {"kp": -1}}, r"controller.kp = -1")],
)
def test_a_stored_scenario_that_does_not_validate_names_its_file(table, message):
    from mobman_pin.scenario.files import ScenarioError, stored_scenario

    with pytest.raises(ScenarioError, match=rf"the scenario stored in /x/r.npz: {message}"):
        stored_scenario(table, "/x/r.npz")
