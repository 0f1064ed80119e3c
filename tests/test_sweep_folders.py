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
    worst run's line of report.md: escaped, it stays text on that line. A
    row's parameters are the sweep's own plan's (a tampered row is refused
    as it is read back), so the text comes from the sweep file: a choice of
    descriptions."""
    hostile = "x</p><script>alert(1)</script>\n\n# Owned\n<img src=x onerror=alert(2)> | |"
    plain = SWEEP + '[parameters]\n"description" = { choice = ["plain"] }\n'
    (tmp_path / "plain.toml").write_text(plain)
    argv = ["sweep", str(tmp_path / "plain.toml"), "--out", str(tmp_path / "clean"), "--workers", "0"]
    assert main([*argv, "--no-worst", "--quiet"]) == 0
    clean = (tmp_path / "clean" / "report.md").read_text()
    (tmp_path / "sw.toml").write_text(plain.replace('"plain"', json.dumps(hostile)))
    folder = tmp_path / "fold"
    argv = ["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--no-worst", "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["sweep-report", str(folder), "--no-worst"]) == 0
    capsys.readouterr()
    text = (folder / "report.md").read_text()
    assert "<" not in text.replace("<=", "") and not any(line.startswith("#") for line in text.splitlines())
    assert len(text.splitlines()) == len(clean.splitlines())  # no line added: the value stayed on its own
    worst = next(line for line in text.splitlines() if line.startswith("Worst default run"))
    assert "description = x&lt;/p&gt;&lt;script&gt;alert(1)&lt;/script&gt;  # Owned &lt;img" in worst


# ------------------------------------------------ reading back re-derives (issue 29, item 3)
SWEPT = SWEEP.replace("samples = 1", "samples = 2") + '[parameters]\n"controller.kp" = { uniform = [50.0, 150.0] }\n'


@pytest.fixture
def swept(tmp_path, capsys):
    """A real folder of a finished two-run sweep over controller.kp."""
    (tmp_path / "sw.toml").write_text(SWEPT)
    folder = tmp_path / "fold"
    assert main(["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--quiet"]) == 0
    capsys.readouterr()
    return folder


def _rewrite(folder, change):
    import pyarrow as pa
    import pyarrow.parquet as pq

    part = next((folder / "rows").glob("part-*.parquet"))
    rows = pq.read_table(part).to_pylist()
    change(rows)
    pq.write_table(pa.Table.from_pylist(rows), part)


def test_rows_whose_parameters_are_not_their_plans_are_refused_on_report_and_resume(swept, capsys):
    def change(rows):
        rows[1]["param.controller.kp"] = 1.0  # the run, sample and digest its own: only its parameter differs

    _rewrite(swept, change)
    message = r"run 1 is recorded with controller.kp = 1.0; in sweep 's' its sample 1 draws \d"
    refused(capsys, ["sweep-report", str(swept), "--no-worst"], message)
    argv = ["sweep", str(swept.parent / "sw.toml"), "--out", str(swept), "--workers", "0", "--quiet"]
    refused(capsys, argv, message)


def test_a_part_with_a_column_the_sweep_does_not_have_is_refused_before_reading(swept, capsys):
    def change(rows):
        for row in rows:
            row["param.observer.form"] = "off"

    _rewrite(swept, change)
    refused(
        capsys,
        ["sweep-report", str(swept), "--no-worst"],
        r"part-.*is not this sweep's table: it has a column 'param.observer.form', which the sweep's rows do "
        r"not \(they have param.controller.kp beside the rest\)",
    )


def _wide(folder, columns):
    """The folder's part with ``columns`` extra columns (one row: a few MB)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    part = next((folder / "rows").glob("part-*.parquet"))
    table = pq.read_table(part).slice(0, 1)
    extra = pa.table({f"x{i}": [0.0] for i in range(columns)})
    pq.write_table(
        pa.Table.from_arrays([*table.columns, *extra.columns], [*table.column_names, *extra.column_names]), part
    )


def test_parts_are_estimated_by_their_columns_before_reading(swept, capsys, monkeypatch):
    """10,000 extra columns in a part of one row: about 160 MB to read (pyarrow takes some 10 kB a
    column), refused under a budget of 100 MB before the part is read, and before its columns are
    compared with the sweep's (the estimate by rows alone said 1.3 MB)."""
    _wide(swept, 10_000)
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", "100M")
    refused(
        capsys,
        ["sweep-report", str(swept), "--no-worst"],
        r"the 1 rows of .*rows \(100\d\d columns, 1 parts\) would take about 15\d.\d MB, more than the memory "
        r"budget of 100.0 MB",
    )


def test_a_footer_beyond_the_budget_is_refused_before_it_is_decoded(swept, capsys, monkeypatch):
    _wide(swept, 10_000)  # a footer of about 2 MB: some 30 MB decoded
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", "16M")
    refused(capsys, ["sweep-report", str(swept), "--no-worst"], r"the footers of the 1 parts of .* would take about")


def _redigest(folder):
    """Rows whose digests are the ones the folder's (edited) sweep.json plans: what a colleague
    who edits sweep.json can write too."""
    from mobman_pin.sweep import read_sweep

    sweep = read_sweep(folder)

    def change(rows):
        for row in rows:
            row["digest"] = sweep.planned(row["run"])[1]["digest"]

    _rewrite(folder, change)


def test_a_worst_run_beyond_the_cpu_budget_is_refused_before_it_runs(swept, capsys, monkeypatch):
    info = json.loads((swept / "sweep.json").read_text())
    info["base"]["duration"] = 2e5
    (swept / "sweep.json").write_text(json.dumps(info))
    _redigest(swept)
    refused(
        capsys,
        ["sweep-report", str(swept)],
        r"re-simulating run \d of .*fold \(duration = 200000 s at dt_plant = 0.001 s\) would take at least 2e\+03 s "
        r"of CPU time, more than the budget of 600 s \(the default; MOBMAN_PIN_TIME_BUDGET changes it\): give "
        r"--no-worst",
    )
    monkeypatch.setenv("MOBMAN_PIN_TIME_BUDGET", "1e-9")  # the budget is the rule: the shipped duration too
    info["base"]["duration"] = 0.05
    (swept / "sweep.json").write_text(json.dumps(info))
    _redigest(swept)
    refused(capsys, ["sweep-report", str(swept)], r"duration = 0.05 s .* more than the budget of 1e-09 s \(set by")
    monkeypatch.setenv("MOBMAN_PIN_TIME_BUDGET", "soon")
    refused(capsys, ["sweep-report", str(swept)], r"MOBMAN_PIN_TIME_BUDGET = 'soon': expected a positive number")


def test_an_edited_urdf_is_another_robot_for_a_digest_a_resume_and_a_report(tmp_path, capsys, monkeypatch):
    from mobman_pin.common.locations import paper_robot_urdf
    from mobman_pin.scenario.files import load_scenario, scenario_digest

    monkeypatch.setenv("MOBMAN_PIN_ROOTS", str(tmp_path))  # the worst run loads the URDF beside the sweep file
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(paper_robot_urdf().read_text())
    (tmp_path / "sw.toml").write_text(SWEPT.replace("[set]\n", '[set]\n"robot.urdf" = "robot.urdf"\n'))
    (tmp_path / "sc.toml").write_text('name = "sc"\n[robot]\nurdf = "robot.urdf"\n')
    before = scenario_digest(load_scenario(tmp_path / "sc.toml"))
    folder = tmp_path / "fold"
    argv = ["sweep", str(tmp_path / "sw.toml"), "--out", str(folder), "--workers", "0", "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    urdf.write_text(urdf.read_text().replace("<robot ", "<!-- edited -->\n<robot ", 1))  # same robot, other file
    assert scenario_digest(load_scenario(tmp_path / "sc.toml")) != before
    refused(
        capsys,
        argv,
        r"holds sweep 's' \([0-9a-f]{16}\), not this one, 's' \([0-9a-f]{16}\): the URDF .*robot.urdf has changed "
        r"since its runs \(SHA-256 [0-9a-f]{12} then, [0-9a-f]{12} now\), and its rows are of the robot before",
    )
    refused(
        capsys,
        ["sweep-report", str(folder)],
        r"the URDF .*robot.urdf has changed since the runs of .*fold \(SHA-256 [0-9a-f]{12} then, [0-9a-f]{12} now\)",
    )
    assert main(["sweep-report", str(folder), "--no-worst"]) == 0  # the rows stand as the robot they ran


@pytest.mark.parametrize(
    "urdfs, message",
    [
        ({"": "not a digest"}, r"urdfs.'' = 'not a digest': expected a SHA-256 in hexadecimal"),
        (
            {"": "0" * 64, "other.urdf": "0" * 64},
            r"urdfs records \['', 'other.urdf'\], but the sweep's runs load \[''\]",
        ),
        ([], r"urdfs = \[\]: expected a table"),
        (None, r"no key 'urdfs' .*run the sweep again into a new folder"),
    ],
)
def test_a_sweep_json_whose_urdf_record_is_not_its_runs_is_refused(done, capsys, urdfs, message):
    info = json.loads((done / "sweep.json").read_text())
    if urdfs is None:
        del info["urdfs"]
    else:
        info["urdfs"] = urdfs
    (done / "sweep.json").write_text(json.dumps(info))
    refused(capsys, ["sweep-report", str(done), "--no-worst"], message)
