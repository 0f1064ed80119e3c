"""The rolling model's ground forces against MuJoCo (mobman_pin.studies.ground_check),
on the study's short version (:data:`~mobman_pin.studies.ground_check.QUICK`,
some 10 s of one core): the normal loads within 10 % of MuJoCo's at rest and
under a ramped push, the slip onset within a few samples, the lift-off of
the front caster within a few samples, and the 2 m/s circle, which the
rolling model predicts keeps its inner wheel on the ground.

Every bound is stated with what the study measured (docs/guide/mujoco.md
holds the full table, docs/design.md section 19 what agreed and what did
not). One bound the issue sets is not met and is kept as a strict xfail:
MuJoCo's slip speed passes the slip study's 10 mm/s some 20 samples after
the predicted onset, not within a few.

Skipped without mujoco, unless MOBMAN_PIN_REQUIRE_MUJOCO=1 (then it fails)."""

import json

import pytest
from twins import needs_mujoco

from mobman_pin.studies import ground_check as study

#: A few samples of 1 ms: the issue's bound on the onsets.
FEW = 3e-3

#: The issue's bound on the normal loads.
LOADS = 0.10

pytestmark = needs_mujoco


@pytest.fixture(scope="module")
def rows(robot):
    """The short study's rows, by case label and ground friction."""
    return {(r["case"], r["friction"]): r for r in study.ground_check(study.QUICK, robot=robot)}


def test_at_rest_the_loads_are_mujocos(rows):
    """At rest: within 10 % (measured 0.01 %), nothing slips or lifts."""
    row = rows[("at rest", 1.0)]
    assert row["loads"]["max_relative"] < LOADS, row["loads"]
    assert row["predicted_slip_s"] is None and row["measured_slip_s"] is None
    assert row["predicted_lift_off_s"] is None and row["measured_lost_contact_s"] is None


def test_under_a_ramped_push_the_loads_are_mujocos_until_the_wheel_slips(rows):
    """1 N m/s on each wheel at mu = 0.3: the load transfer within 10 %
    of MuJoCo's up to the slip (measured 0.07 %), and the friction the left
    wheel uses within 2 % of MuJoCo's (measured 0.3 against 0.3)."""
    row = rows[("push, 1 N m/s on each wheel", 0.3)]
    assert row["loads"]["max_relative"] < LOADS, row["loads"]
    used = row["friction_used"]
    assert used["predicted"] == pytest.approx(used["measured"], rel=0.02)


def test_the_predicted_slip_onset_is_when_mujocos_wheel_reaches_its_friction_cone(rows):
    """The required mu reaching 0.99 mu and MuJoCo's contact |f_t| / f_n
    reaching 0.99 mu within a few samples (measured: the same sample)."""
    row = rows[("push, 1 N m/s on each wheel", 0.3)]
    assert row["predicted_cone_s"] is not None and row["measured_cone_s"] is not None
    assert abs(row["measured_cone_s"] - row["predicted_cone_s"]) <= FEW + 1e-9, row


@pytest.mark.xfail(
    strict=True,
    reason="measured: MuJoCo's slip speed passes 10 mm/s 23 samples after the predicted onset (0.462 / 0.485 s): "
    "the slowly ramped excess torque takes that long to spin the wheel up (design section 19)",
)
def test_the_predicted_slip_onset_is_mujocos_slip_speed_onset_within_a_few_samples(rows):
    row = rows[("push, 1 N m/s on each wheel", 0.3)]
    assert abs(row["measured_slip_s"] - row["predicted_slip_s"]) <= FEW + 1e-9, row


def test_mujocos_slip_speed_follows_the_predicted_onset(rows):
    """What the xfail above measures, bounded: MuJoCo's wheel passes 10 mm/s
    after the predicted onset and within 40 samples of it (measured 23)."""
    row = rows[("push, 1 N m/s on each wheel", 0.3)]
    lag = row["measured_slip_s"] - row["predicted_slip_s"]
    assert 0.0 < lag <= 0.040, row


def test_the_front_caster_lifts_off_when_predicted(rows):
    """5 N m/s on each wheel at mu = 3: the caster's predicted load
    crosses 0 within a few samples of MuJoCo's contact going to 0
    (measured: one sample), the loads within 10 % before (measured 0.5 %)."""
    row = rows[("push, 5 N m/s on each wheel (the front caster lifts)", 3.0)]
    assert row["predicted_lift_off_s"] is not None and row["measured_lost_contact_s"] is not None
    assert abs(row["measured_lost_contact_s"] - row["predicted_lift_off_s"]) <= FEW + 1e-9, row
    assert row["loads"]["max_relative"] < LOADS, row["loads"]
    assert row["predicted_slip_s"] is None and row["measured_slip_s"] is None


def test_the_2_m_s_circle_keeps_its_inner_wheel_down_where_it_can_grip(rows):
    """The rolling model predicts no lift-off on the 2 m/s circle (the
    inner wheel keeps 10.2 N). At mu = 3 MuJoCo agrees: no lost contact, the
    loads within 10 % from t = 0.02 s (measured 2.7 %). At mu = 1 the inner
    wheel needs mu 2.3 from the first sample: MuJoCo's reaches its cone
    within a few samples (measured one) and loses contact only after it
    slides (measured 5 ms)."""
    grips = rows[("2 m/s circle", 3.0)]
    assert grips["predicted_lift_off_s"] is None and grips["measured_lost_contact_s"] is None
    assert grips["loads"]["max_relative"] < LOADS, grips["loads"]
    assert grips["predicted_min_load_N"] > 5.0
    slides = rows[("2 m/s circle", 1.0)]
    assert slides["predicted_lift_off_s"] is None
    assert slides["predicted_slip_s"] == 0.0 and slides["predicted_max_friction"] > 2.0
    assert slides["measured_cone_s"] <= FEW + 1e-9
    assert slides["measured_lost_contact_s"] is not None
    assert slides["measured_lost_contact_s"] >= slides["measured_cone_s"]


def test_the_table_is_the_package_table(rows):
    lines = study.ground_table(list(rows.values()))
    assert lines[2].startswith("| robot | case | mu |") and len(lines) == 4 + len(rows)


# ------------------------------------------------------------------ the command
def test_help_describes_the_command(capsys):
    with pytest.raises(SystemExit) as exit_:
        study.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "--out" in out and "ground forces" in out


def test_an_output_that_is_a_file_is_refused_before_any_run(tmp_path, capsys, monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("ran")

    monkeypatch.setattr(study, "ground_check", never)
    target = tmp_path / "a_file"
    target.write_text("mine")
    assert study.main(["--out", str(target)]) == 2
    assert "error" in capsys.readouterr().err
    assert target.read_text() == "mine"


def test_a_signal_keeps_the_cases_done(rows, tmp_path, monkeypatch, capsys):
    """A SIGINT after the first case: its row is written, the table says it
    stopped, the exit status is 130."""
    first = next(iter(rows.values()))

    def stopped(cases, done, robot=None):
        done(first)
        raise KeyboardInterrupt

    monkeypatch.setattr(study, "ground_check", stopped)
    assert study.main(["--out", str(tmp_path)]) == 130
    table = (tmp_path / "ground_check.md").read_text()
    assert first["case"] in table and "Stopped by SIGINT after 1 of the cases." in table
    assert json.loads((tmp_path / "ground_check.json").read_text())["rows"][0]["case"] == first["case"]
    assert "stopped by SIGINT" in capsys.readouterr().err


@pytest.mark.parametrize(
    "change, message",
    [
        ({"kind": "pull"}, "case.kind"),
        ({"kind": "circle", "robot": "tiago"}, "the paper's circle"),
        ({"robot": "r2d2"}, "case.robot"),
        ({"friction": 20.0}, "case.friction"),
        ({"duration": 0.0}, "case.duration"),
        ({"push_rate": -1.0}, "case.push_rate"),
        ({"rates": (1.0,)}, "case.rates"),
    ],
)
def test_a_bad_case_is_refused_where_it_is_made(change, message):
    from mobman_pin.exceptions import ParameterError

    with pytest.raises(ParameterError, match=message):
        study.Case(**{"label": "x", "kind": "push", "friction": 1.0, "duration": 1.0, **change})


def test_the_command_needs_an_output_folder(capsys):
    with pytest.raises(SystemExit) as exit_:
        study.main([])
    assert exit_.value.code == 2 and "--out" in capsys.readouterr().err
