"""A hostile campaign against the sweep commands: sweep files a colleague
sent (unquoted dotted keys, keys both swept and set, draws out of range,
plans too large to hold), scheduler addresses, and sweep folders whose rows
or sweep.json were tampered with. Every case must end in one line naming
what was wrong, exit status 2, no traceback, and nothing written outside the
case's folder."""

import json
import re
import shutil

import pytest

pytest.importorskip("pyarrow")

import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from refusals import assert_one_error_line

from mobman_pin.cli import main  # noqa: E402
from mobman_pin.sweep import LOCK_FILE, load_sweep, run  # noqa: E402

BASE = """
name = "small"
scenario = "paper_impact"
samples = 2
seed = 3
[set]
duration = 0.2
metrics_start = 0.1
"disturbance.instants" = [0.1]
"disturbance.duration" = 0.05
[parameters]
"uncertainty.payload" = { uniform = [0.0, 1.0] }
"controller.kp" = { uniform = [50.0, 150.0] }
[variants]
PD = { "observer.form" = "off" }
PD-DOB = {}
"""

GRID = BASE.replace("samples = 2\n", "").replace(
    '[parameters]\n"uncertainty.payload" = { uniform = [0.0, 1.0] }\n"controller.kp" = { uniform = [50.0, 150.0] }',
    '[grid]\n"controller.kp" = [50.0, 100.0]',
)

#: Sweep files: name -> text (each written as {d}/<name>.toml).
SWEEPS = {
    "both_swept_and_set": BASE.replace("PD-DOB = {}", 'FIXED = { "controller.kp" = 50 }'),
    "grid_and_set": GRID.replace("PD-DOB = {}", 'FIXED = { "controller.kp" = 50 }'),
    "part_swept_section_set": BASE.replace("PD-DOB = {}", 'LOW = { "controller" = { kp = 50 } }'),
    "unquoted_parameter": BASE.replace('"uncertainty.payload" =', "uncertainty.payload ="),
    "unquoted_variant": BASE.replace('{ "observer.form" = "off" }', '{ observer.form = "off" }'),
    "unquoted_set": BASE.replace('"disturbance.duration" = 0.05', "disturbance.duration = 0.05"),
    "unquoted_grid": GRID.replace('"controller.kp" = [50.0, 100.0]', "controller.kp = [50.0, 100.0]"),
    "set_header": BASE.replace("[parameters]", "[set.observer]\nform = 'off'\n[parameters]"),
    "normal_out_of_range": BASE.replace("samples = 2", "samples = 40").replace(
        "{ uniform = [0.0, 1.0] }", "{ normal = [0.3, 0.5] }"
    ),
    "normal_mass_scale": BASE.replace("samples = 2", "samples = 40").replace(
        '"uncertainty.payload" = { uniform = [0.0, 1.0] }', '"uncertainty.base_mass_scale" = { normal = [1.0, 0.5] }'
    ),
    "a_billion_samples": BASE.replace("samples = 2", "samples = 1000000000"),
    "a_huge_grid": GRID.replace(
        '"controller.kp" = [50.0, 100.0]',
        "\n".join(
            f'"{key}" = [{", ".join(f"{low + 0.01 * i:g}" for i in range(100))}]'
            for key, low in [
                ("controller.kp", 50),
                ("controller.kd", 50),
                ("uncertainty.payload", 0),
                ("reference.radius", 1),
                ("disturbance.amplitude", 1),
            ]
        ),
    ),
    "variant_climbing_out": BASE.replace("PD-DOB = {}", '"../../PD-DOB" = {}'),
    "name_climbing_out": BASE.replace('name = "small"', 'name = "../../small"'),
    "hidden_name": BASE.replace('name = "small"', 'name = ".small"'),
    "other_seed": BASE.replace("seed = 3", "seed = 4"),
}


def _done(folder):
    """The template sweep folder: the base sweep, run serially."""
    template = folder.parent / "template"
    if not template.exists():
        run(load_sweep(_write(folder.parent, "base", BASE)), out=template, workers=0)
    return template


def _write(folder, name, text):
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def _part(folder):
    return sorted((folder / "rows").glob("part-*.parquet"))[0]


def _rewrite_rows(folder, change):
    part = _part(folder)
    table = change(pq.read_table(part))
    pq.write_table(table, part)


def _with_column(name, values):
    def change(table):
        index = table.schema.get_field_index(name)
        return table.set_column(index, name, pa.array(values))

    return change


def _edit_info(folder, change):
    path = folder / "sweep.json"
    info = json.loads(path.read_text())
    change(info)
    path.write_text(json.dumps(info))


def _foreign_part(folder):
    """A Parquet part of another table beside the sweep's."""
    pq.write_table(pa.table({"x": [1, 2]}), folder / "rows" / "part-00099-000000.parquet")


def _wrong_types(folder):
    _rewrite_rows(folder, lambda t: _with_column("max_abs_e", ["far"] * t.num_rows)(t))


def _climbing_variant(folder):
    _rewrite_rows(folder, lambda t: _with_column("variant", ["../../../x"] * t.num_rows)(t))


def _empty_cell(folder):
    _rewrite_rows(folder, lambda t: _with_column("run", [None] + t.column("run").to_pylist()[1:])(t))


def _foreign_run(folder):
    _rewrite_rows(folder, lambda t: _with_column("run", [999] + t.column("run").to_pylist()[1:])(t))


def _another_scenario(folder):
    """The worst row's digest is not its scenario's: the row came from another sweep.json."""

    def change(table):
        errors = table.column("max_abs_e").to_pylist()
        worst = errors.index(max(errors))
        digests = table.column("digest").to_pylist()
        digests[worst] = "0" * 16
        return _with_column("digest", digests)(table)

    _rewrite_rows(folder, change)


#: Sweep folders: name -> how the template is damaged (each copied to {d}/<name>).
FOLDERS = {
    "done": lambda f: None,
    "rows_climbing_out": _climbing_variant,
    "rows_foreign_schema": _foreign_part,
    "rows_wrong_types": _wrong_types,
    "rows_empty_cell": _empty_cell,
    "rows_foreign_run": _foreign_run,
    "rows_another_scenario": _another_scenario,
    "rows_not_parquet": lambda f: (f / "rows" / "part-00099-000000.parquet").write_bytes(b"PAR1 garbage"),
    "info_not_json": lambda f: (f / "sweep.json").write_text("{ not json"),
    "info_partial": lambda f: (f / "sweep.json").write_text('{"name": "small", "tol'),
    "info_missing_keys": lambda f: _edit_info(f, lambda i: i.pop("variants")),
    "info_wrong_types": lambda f: _edit_info(f, lambda i: i.update(samples="many")),
    "info_not_an_object": lambda f: (f / "sweep.json").write_text("[1, 2]"),
    "info_name_climbing_out": lambda f: _edit_info(f, lambda i: i.update(name="../../x")),
    "info_variant_climbing_out": lambda f: _edit_info(
        f, lambda i: i.update(variants={"../../../x": {}, "PD": i["variants"]["PD"]})
    ),
    "info_bad_distribution": lambda f: _edit_info(
        f, lambda i: i["parameters"].update({"uncertainty.payload": {"gauss": [0, 1]}})
    ),
    "rows_without_info": lambda f: (f / "sweep.json").unlink(),
}

SWEEP = ["sweep", "{d}/base.toml", "--workers", "0", "--no-worst", "--quiet"]


def _sweep(name):
    """The command that runs sweep file {d}/<name>.toml into {d}/o."""
    return ["sweep", f"{{d}}/{name}.toml", "--out", "{d}/o", "--workers", "0", "--no-worst", "--quiet"]


CASES = [
    # sweep files
    (
        "a key swept and set by a variant",
        _sweep("both_swept_and_set"),
        r"variants.FIXED sets 'controller.kp', which the sweep varies \(\[parameters\]",
    ),
    (
        "a grid key set by a variant",
        _sweep("grid_and_set"),
        r"variants.FIXED sets 'controller.kp', which the sweep varies \(\[grid\]",
    ),
    (
        "a section set by a variant",
        _sweep("part_swept_section_set"),
        r"variants.LOW: controller = \{'kp': 50\} reads as a table.*quote it: \"controller.kp\"",
    ),
    (
        "unquoted dotted key in [parameters]",
        _sweep("unquoted_parameter"),
        r"\[parameters\]: uncertainty = .* reads as a table.*quote it: \"uncertainty.payload\" = ",
    ),
    (
        "unquoted dotted key in [variants]",
        _sweep("unquoted_variant"),
        r"variants.PD: observer = \{'form': 'off'\}.*quote it: \"observer.form\" = ",
    ),
    (
        "unquoted dotted key in [set]",
        _sweep("unquoted_set"),
        r"\[set\]: disturbance = .*quote it: \"disturbance.duration\" = ",
    ),
    (
        "unquoted dotted key in [grid]",
        _sweep("unquoted_grid"),
        r"\[grid\]: controller = .*quote it: \"controller.kp\" = ",
    ),
    ("a [set.section] header", _sweep("set_header"), r"\[set\]: observer = .*quote it: \"observer.form\" = "),
    (
        "a normal draw below the range",
        _sweep("normal_out_of_range"),
        r"parameters.'uncertainty.payload' = \{ normal = \[0.3, 0.5\] \}: sample \d+ draws -\d.*must be >= 0",
    ),
    (
        "a normal draw of a negative mass",
        _sweep("normal_mass_scale"),
        r"parameters.'uncertainty.base_mass_scale' = \{ normal = \[1.0, 0.5\] \}: sample \d+ draws -\d"
        r".*must be a positive factor",
    ),
    (
        "a billion samples",
        _sweep("a_billion_samples"),
        r"the rows of 2000000000 runs would take about .*memory budget.*fewer samples",
    ),
    ("a grid of 10^10 points", _sweep("a_huge_grid"), r"the rows of 20000000000 runs would take about .*fewer samples"),
    ("variant name climbing out", _sweep("variant_climbing_out"), r"variant = '../../PD-DOB': must be 1-100 letters"),
    ("sweep name climbing out", _sweep("name_climbing_out"), r"name = '../../small': must be 1-94 letters"),
    ("hidden sweep name", _sweep("hidden_name"), r"name = '.small'"),
    # scheduler addresses
    *[
        (
            f"scheduler {address!r}",
            [*SWEEP, "--out", "{d}/o", "--scheduler", address],
            rf"argument --scheduler: {re.escape(repr(address))}: {why}",
        )
        for address, why in [
            ("notanaddress", "expected"),
            ("tcp://", "no host"),
            ("tcp://[::1", "Invalid IPv6 URL"),
            ("ucx://", "scheme 'ucx'"),
            ("tcp://127.0.0.1:99999", "the port is not a port number"),
            ("tls://127.0.0.1:1", "scheme 'tls'"),
            ("ucx://127.0.0.1:1", "scheme 'ucx'"),
            ("tcp://127.0.0.1", "no port"),
            ("http://127.0.0.1:8786", "scheme 'http'"),
        ]
    ],
    # sweep folders that hold another sweep, or a damaged one
    (
        "resuming another sweep",
        ["sweep", "{d}/other_seed.toml", "--out", "{d}/done", "--workers", "0"],
        r"holds sweep 'small' \([0-9a-f]{16}\), not .*'small' \([0-9a-f]{16}\)",
    ),
    ("resuming into rows without sweep.json", [*SWEEP, "--out", "{d}/rows_without_info"], r"no sweep.json"),
    ("resuming into a damaged sweep.json", [*SWEEP, "--out", "{d}/info_not_json"], r"is not JSON"),
    ("report: rows naming a path", ["sweep-report", "{d}/rows_climbing_out"], r"variant = '../../../x'"),
    (
        "report: rows of a foreign schema",
        ["sweep-report", "{d}/rows_foreign_schema"],
        r"part-00099-000000.parquet is not a sweep table: no column 'run'",
    ),
    (
        "report: rows of wrong types",
        ["sweep-report", "{d}/rows_wrong_types"],
        r"is not a sweep table: column 'max_abs_e' is string, expected a number",
    ),
    (
        "report: rows with an empty cell",
        ["sweep-report", "{d}/rows_empty_cell"],
        r"is not a sweep table: column 'run' has empty cells",
    ),
    (
        "report: rows of a run the sweep lacks",
        ["sweep-report", "{d}/rows_foreign_run"],
        r"rows holds run 999, which sweep 'small' does not have \(runs 0 to 3\)",
    ),
    (
        "report: a worst run from another scenario",
        ["sweep-report", "{d}/rows_another_scenario"],
        r"was not computed from its sweep.json: its scenario's digest is 0{16}",
    ),
    ("report: rows not Parquet", ["sweep-report", "{d}/rows_not_parquet"], r"is not a sweep table"),
    ("report: sweep.json not JSON", ["sweep-report", "{d}/info_not_json"], r"sweep.json is not JSON"),
    ("report: sweep.json cut short", ["sweep-report", "{d}/info_partial"], r"sweep.json is not JSON"),
    (
        "report: sweep.json without variants",
        ["sweep-report", "{d}/info_missing_keys"],
        r"sweep.json .*no key 'variants'",
    ),
    (
        "report: sweep.json of wrong types",
        ["sweep-report", "{d}/info_wrong_types"],
        r"sweep.json is not a sweep description: samples = 'many': expected a whole number",
    ),
    ("report: sweep.json a list", ["sweep-report", "{d}/info_not_an_object"], r"sweep.json .*not a JSON object"),
    ("report: sweep.json naming a path", ["sweep-report", "{d}/info_name_climbing_out"], r"name = '../../x'"),
    (
        "report: sweep.json variant naming a path",
        ["sweep-report", "{d}/info_variant_climbing_out"],
        r"variant = '../../../x'",
    ),
    (
        "report: sweep.json unknown distribution",
        ["sweep-report", "{d}/info_bad_distribution"],
        r"unknown distribution 'gauss'",
    ),
    ("report: nan tolerance", ["sweep-report", "{d}/done", "--tolerance", "nan"], r"--tolerance: 'nan'"),
    ("report: negative tolerance", ["sweep-report", "{d}/done", "--tolerance", "-1"], r"--tolerance: '-1'"),
    ("report: tolerance a word", ["sweep-report", "{d}/done", "--tolerance", "tight"], r"--tolerance: 'tight'"),
    ("too many workers", [*SWEEP, "--out", "{d}/o", "--workers", "300"], r"expected 0 \(serial\) to 256"),
]


def _prepare(folder, argv):
    """Write the files and folders that argv names."""
    for name, text in SWEEPS.items():
        if f"{{d}}/{name}.toml" in argv:
            _write(folder, name, text)
    _write(folder, "base", BASE)
    for name, damage in FOLDERS.items():
        if f"{{d}}/{name}" in argv:
            shutil.copytree(_done(folder), folder / name)
            damage(folder / name)


def _files(folder):
    """Each file under folder (but the lock, which a sweep takes) with its
    modification time."""
    return {p: p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file() and p.name != LOCK_FILE}


@pytest.mark.parametrize("label, argv, message", CASES, ids=[c[0] for c in CASES])
def test_hostile_sweep_input_gets_one_line_and_exit_2(label, argv, message, tmp_path, capsys):
    folder = tmp_path / "case"
    folder.mkdir()
    _prepare(folder, argv)
    args = [a.format(d=folder) for a in argv]
    before = sorted(p.name for p in tmp_path.parent.iterdir()), sorted(p.name for p in tmp_path.iterdir())
    inside = _files(folder)
    try:
        status = main(args)
    except SystemExit as exit_:  # argparse refuses before main's handler
        status = exit_.code
    assert_one_error_line(status, capsys.readouterr().err, message, label)
    after = sorted(p.name for p in tmp_path.parent.iterdir()), sorted(p.name for p in tmp_path.iterdir())
    assert after == before  # nothing written beside the case's folder
    assert not (folder / "o").exists()  # a refused sweep creates no folder
    assert _files(folder) == inside  # a refused command writes nothing and changes nothing it found


def test_the_campaign_is_large_enough():
    assert len(CASES) >= 25
