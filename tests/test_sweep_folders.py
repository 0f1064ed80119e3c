"""A sweep folder or sweep file from someone else: links inside the folder,
paths the file names, row tables that declare more than they hold, and rows
whose numbers are not a run's. Each ends in one error line, with nothing
read or written outside."""

import json

import pytest
from refusals import assert_one_error_line

from mobman_pin.cli import main
from mobman_pin.common.locks import LOCK_FILE

pytest.importorskip("pyarrow")

SWEEP = 'name = "s"\nscenario = "paper_impact"\nsamples = 1\n[set]\n"duration" = 0.05\n'


@pytest.fixture
def done(tmp_path, capsys):
    """A real folder of a finished one-run sweep, and the secret beside it."""
    (tmp_path / "sw.toml").write_text(SWEEP)
    folder = tmp_path / "fold"
    assert (
        main(["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--no-worst", "--quiet"]) == 0
    )
    capsys.readouterr()
    (tmp_path / "precious.txt").write_text("precious")
    (tmp_path / "victim").mkdir()
    return folder


def refused(capsys, argv, pattern):
    assert_one_error_line(main(argv), capsys.readouterr().err, pattern)


def test_a_lock_file_that_is_a_link_is_refused_and_its_target_untouched(tmp_path, capsys):
    (tmp_path / "sw.toml").write_text(SWEEP)
    (tmp_path / "precious.txt").write_text("precious")
    folder = tmp_path / "shared"
    folder.mkdir()
    (folder / LOCK_FILE).symlink_to(tmp_path / "precious.txt")
    refused(
        capsys,
        ["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--quiet"],
        rf"{LOCK_FILE} is a symbolic link .*lock file must be its own",
    )
    assert (tmp_path / "precious.txt").read_text() == "precious"


def test_a_worst_folder_that_is_a_link_is_refused(done, capsys):
    victim = done.parent / "victim"
    (done / "worst").symlink_to(victim)
    refused(capsys, ["sweep-report", str(done)], r"worst is a symbolic link .*worst-run folder must be its own")
    assert not any(victim.iterdir())


def test_a_rows_folder_or_part_that_is_a_link_is_refused(done, capsys, tmp_path):
    parts = done / "rows"
    moved = tmp_path / "victim" / "rows"
    parts.rename(moved)
    parts.symlink_to(moved)
    refused(capsys, ["sweep-report", str(done), "--no-worst"], r"rows is a symbolic link .*rows folder must be")
    parts.unlink()
    parts.mkdir()
    (parts / "part-00000-000000.parquet").symlink_to(next(moved.glob("part-*.parquet")))
    refused(capsys, ["sweep-report", str(done), "--no-worst"], r"part-00000-000000.parquet is a symbolic link")


def test_a_sweep_json_that_is_a_link_is_refused(done, capsys, tmp_path):
    real = tmp_path / "victim" / "sweep.json"
    (done / "sweep.json").rename(real)
    (done / "sweep.json").symlink_to(real)
    refused(capsys, ["sweep-report", str(done), "--no-worst"], r"sweep.json is a symbolic link")


def test_a_base_scenario_outside_the_sweep_file_is_refused_whatever_its_suffix(tmp_path, capsys):
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "notes").write_text('name = "leak"\ndescription = "TOPSECRET"\nduration = 0.05\n')
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    (sweeps / "s.toml").write_text(SWEEP.replace('"paper_impact"', f'"{secret / "notes"}"'))
    refused(
        capsys,
        ["sweep", str(sweeps / "s.toml"), "--out", str(tmp_path / "o"), "--workers", "0", "--quiet"],
        r"the scenario '.*/notes' resolves to .*outside the folders",
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "where",
    [
        '[set]\n"robot.urdf" = "{u}"',
        '[variants]\nA = {{ "robot.urdf" = "{u}" }}',
        '[grid]\n"robot.urdf" = ["{u}"]',
        '[parameters]\n"robot.urdf" = {{ choice = ["{u}"] }}',
    ],
)
def test_a_urdf_a_sweep_file_sets_anywhere_is_confined(tmp_path, capsys, where):
    import mobman_pin as mp

    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "robot.urdf").write_text(mp.paper_robot_urdf().read_text())
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    text = 'name = "s"\nscenario = "paper_impact"\n' + ("" if "grid" in where else "samples = 1\n")
    (sweeps / "s.toml").write_text(text + where.format(u=outside / "robot.urdf") + "\n")
    refused(
        capsys,
        [
            "sweep",
            str(sweeps / "s.toml"),
            "--out",
            str(tmp_path / "o"),
            "--workers",
            "0",
            "--quiet",
            "--set",
            "duration=0.05",
        ],
        r"the URDF '.*robot.urdf' resolves to .*outside the folders",
    )
    assert not (tmp_path / "o").exists()


def test_parts_that_declare_more_rows_than_the_budget_are_refused_before_reading(done, capsys, monkeypatch):
    import pyarrow as pa
    import pyarrow.parquet as pq

    part = next((done / "rows").glob("part-*.parquet"))
    row = pq.read_table(part).to_pylist()[0]
    table = pa.Table.from_pylist([row]).take([0] * 200_000)  # 200,000 identical rows: a few KB of zstd
    pq.write_table(table, part, compression="zstd")
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", "64M")
    refused(capsys, ["sweep-report", str(done), "--no-worst"], r"the 200000 rows of .* would take about")


@pytest.mark.parametrize(
    "column, value, message",
    [
        ("max_abs_e", float("nan"), r"run 0 completed with max_abs_e = nan"),
        ("max_abs_e", -1.0, r"run 0 completed with max_abs_e = -1.0"),
        ("sample", 999999, r"run 0 is recorded as sample 999999 of variant 'default'; .* it is sample 0"),
    ],
)
def test_rows_whose_numbers_are_not_a_runs_are_refused(done, capsys, column, value, message):
    import pyarrow as pa
    import pyarrow.parquet as pq

    part = next((done / "rows").glob("part-*.parquet"))
    rows = pq.read_table(part).to_pylist()
    rows[0][column] = value
    pq.write_table(pa.Table.from_pylist(rows), part)
    refused(capsys, ["sweep-report", str(done), "--no-worst"], message)
    assert json.loads((done / "sweep.json").read_text())["name"] == "s"


def test_text_from_the_rows_cannot_put_html_or_a_heading_into_the_report(tmp_path, capsys):
    """A swept value a part records as text (a choice's) is printed in the
    worst run's line of report.md: escaped, it stays text on that line."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    sweep = SWEEP + '[parameters]\n"observer.form" = { choice = ["momentum"] }\n'
    (tmp_path / "sw.toml").write_text(sweep)
    folder = tmp_path / "fold"
    argv = ["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--no-worst", "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    clean = (folder / "report.md").read_text()
    part = next((folder / "rows").glob("part-*.parquet"))
    rows = pq.read_table(part).to_pylist()
    rows[0]["param.observer.form"] = "x</p><script>alert(1)</script>\n\n# Owned\n<img src=x onerror=alert(2)> | |"
    pq.write_table(pa.Table.from_pylist(rows), part)
    assert main(["sweep-report", str(folder), "--no-worst"]) == 0
    capsys.readouterr()
    text = (folder / "report.md").read_text()
    assert "<" not in text.replace("<=", "") and not any(line.startswith("#") for line in text.splitlines())
    assert len(text.splitlines()) == len(clean.splitlines())  # no line added: the value stayed on its own
    worst = next(line for line in text.splitlines() if line.startswith("Worst default run"))
    assert "observer.form = x&lt;/p&gt;&lt;script&gt;alert(1)&lt;/script&gt;  # Owned &lt;img" in worst
