"""``mobman compare`` across controllers on one scenario: ``--variant NAME``
or ``--variant 'NAME: key=value ...'``, a controller column and the observer
that actually ran (a law runs without one)."""

import json
import shlex

import pytest

from mobman_pin.cli import EPILOG, NAMED_VARIANTS, main, parse_variant

SHORT = ["--set", "duration=0.05", "--quiet"]


def rows(printed: str) -> dict[str, list[str]]:
    """The table's rows by variant: the cells after the scenario's."""
    lines = [line for line in printed.splitlines() if line.startswith("| ") and not line.startswith("| scenario")]
    cells = [[c.strip() for c in line.strip("|").split("|")] for line in lines]
    return {c[1]: c for c in cells}


def test_two_variants_of_one_scenario(tmp_path, capsys):
    argv = [
        "compare",
        "paper_impact",
        "--variant",
        "PD-DOB",
        "--variant",
        "ADRC: controller.law=adrc observer.form=off",
    ]
    assert main([*argv, *SHORT, "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0].startswith("| scenario | variant | controller | observer | max abs e_x [mm] |")
    table = rows(printed)
    assert table["PD-DOB"][:4] == ["paper_impact", "PD-DOB", "pd", "momentum"]
    assert table["ADRC"][:4] == ["paper_impact", "ADRC", "adrc", "off"]  # the law ran alone: no observer
    assert float(table["ADRC"][4]) != float(table["PD-DOB"][4])
    saved = json.loads((tmp_path / "paper_impact_ADRC.json").read_text())["scenario"]
    assert saved["controller"]["law"] == "adrc" and saved.get("observer", {"form": "off"})["form"] == "off"
    assert (tmp_path / "paper_impact_PD-DOB.npz").is_file()


def test_a_law_by_name_runs_alone_with_its_tuned_gains(tmp_path, capsys):
    argv = ["compare", "paper_impact", "--variant", "PD", "--variant", "gpi", *SHORT, "--out", str(tmp_path)]
    assert main(argv) == 0
    table = rows(capsys.readouterr().out)
    assert table["PD"][2:4] == ["pd", "off"]
    assert table["gpi"][2:4] == ["adrc, tuned gains", "off"]
    controller = json.loads((tmp_path / "paper_impact_gpi.json").read_text())["scenario"]["controller"]
    assert controller["order"] == 2 and controller["gains"] == "tuned" and controller["omega_o"] == 250.0


def test_without_variants_the_table_has_the_controller_and_the_observer_that_ran(capsys):
    law = ["--set", "controller.law=pid"]  # paper_impact's [observer] is the default: the law drops it
    assert main(["compare", "paper_impact", *SHORT, *law]) == 0
    printed = capsys.readouterr().out
    assert "| scenario | controller | observer |" in printed and "| paper_impact | pid | off |" in printed


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("X", "--variant 'X': no variant of that name; a name alone is one of PD, PD-DOB,"),
        ("PD_DOB", "--variant 'PD_DOB': no variant of that name (did you mean 'PD-DOB'?)"),
        ("A: duration", "--variant 'A: duration': 'duration' is not key=value"),
        ("A:", "--variant 'A:': no key=value after 'A:'"),
        ("a/b: duration=1", "--variant 'a/b: duration=1': its name = 'a/b': must be"),
        (": duration=1", "--variant ': duration=1': its name = ''"),
        ("A: 'duration=1", '--variant "A: \'duration=1": No closing quotation'),
        ("A: duration=-1", "variant 'A': duration = -1: must be > 0"),
    ],
)
def test_a_bad_variant_is_one_line(capsys, text, message):
    assert main(["compare", "paper_impact", "--variant", text, *SHORT]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mobman: error: {message}") and err.count("\n") == 1, err


def test_a_variant_given_twice_is_refused(capsys):
    assert main(["compare", "paper_impact", "--variant", "PD", "--variant", "PD: kp=50", *SHORT]) == 2
    assert "--variant 'PD' is given twice" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["paper_impact", "--variant", "PD", "--variant", "PD-DOB", "--set", "controller.law=pid"],
            "paper_impact, variant PD and paper_impact, variant PD-DOB run the same scenario with --set "
            "controller.law=pid duration=0.05: their rows would be one controller under two names",
        ),
        (
            ["paper_impact", "paper_impact"],
            "paper_impact and paper_impact run the same scenario (given twice) with --set duration=0.05",
        ),
        (
            ["paper_impact", "--variant", "A: observer.order=2", "--variant", "B: observer.order=2"],
            "paper_impact, variant A and paper_impact, variant B run the same scenario",
        ),
    ],
)
def test_two_runs_that_compute_the_same_are_refused(argv, message, capsys):
    """A --set or a variant that makes two of compare's rows one run (PD and
    PD-DOB once the law runs alone) is refused before anything runs (issue 29, item 8)."""
    assert main(["compare", *argv, *SHORT]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_runs_that_differ_only_in_the_rolling_plants_ground_friction_both_run(capsys):
    """The ground's friction is not in a rolling plant's scenario table, but it
    sets the run's traction limit (its health) and the MPC's cone: two runs
    that differ in it are two runs, not one under two names."""
    argv = ["compare", "paper_impact", "--variant", "A: plant.ground_friction=0.2"]
    assert main([*argv, "--variant", "B: plant.ground_friction=1.0", *SHORT]) == 0
    assert set(rows(capsys.readouterr().out)) == {"A", "B"}


def test_the_variant_syntax():
    assert parse_variant("PD") == ("PD", ("observer.form=off",))
    assert parse_variant("PD-DOB") == ("PD-DOB", ())
    assert parse_variant(' Q : controller.allocation=qp "actuators.limits=[4, 4, 4, 4]"') == (
        "Q",
        ("controller.allocation=qp", "actuators.limits=[4, 4, 4, 4]"),
    )
    assert parse_variant("adrc")[1] == ("controller.law=adrc", "observer.form=off", "controller.gains=tuned")
    assert "controller.order=2" in parse_variant("gpi")[1]


def test_the_help_shows_the_syntax_and_its_examples_parse():
    text = EPILOG["compare"]
    assert "'NAME: key=value ...'" in text and ", ".join(NAMED_VARIANTS) in text
    examples = [line.split("   (")[0].strip() for line in text.splitlines() if line.startswith("  mobman compare")]
    assert any("--variant" in line for line in examples)
    for line in examples:
        words = shlex.split(line)
        for i, word in enumerate(words):
            if word == "--variant":
                parse_variant(words[i + 1])
