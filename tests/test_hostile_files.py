"""Files from someone else, and the files a run writes.

A campaign of hostile files against the command line, in the style of
test_hostile.py: URDFs mutated from the shipped one (numbers, names,
structure), result files (damaged, inconsistent, zip bombs) and scenario
files (nested past any use), each ending in one line naming the input, exit
status 2, no traceback and nothing written outside the folder. Then the
rule that a run's files are one unit: a failing write at any of the three
leaves either the whole new set or the whole previous one.
"""

import csv
import errno
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from refusals import assert_one_error_line

import mobman_pin as mp
from mobman_pin.cli import main
from mobman_pin.common.budget import MemoryBudgetError
from mobman_pin.results.result import SERIES, SimulationResult
from mobman_pin.scenario import experiment

RUN_FILES = ("npz", "csv", "json")
ROOT = Path(__file__).resolve().parents[1]


def small_result(n=3, marker=0.0, **changes):
    """A result of n samples, every series filled with ``marker``."""
    k = 4
    widths = {"t": None, "q": 7, "ee": 3, "ee_des": 3, "y": 2, "y_des": 2, "q_measured": 0, "eta_measured": 0}
    arrays = {
        name: (np.arange(n) * 0.01 if name == "t" else np.full((n, widths.get(name, k)), marker)) for name in SERIES
    }
    arrays.update(changes)
    return SimulationResult(**arrays, joint_names=("a", "b", "c", "d"))


# ------------------------------------------------------ a run's files, one unit
def _fail_at(monkeypatch, kind):
    """Make the write of the ``kind`` file fail as on a full disk."""

    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = {"npz": (np, "savez_compressed"), "csv": (csv, "writer"), "json": (json, "dump")}[kind]
    monkeypatch.setattr(*target, full_disk)


def _contents(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.parametrize("kind", RUN_FILES)
def test_a_failing_write_without_a_previous_set_leaves_nothing(tmp_path, monkeypatch, kind):
    _fail_at(monkeypatch, kind)
    with pytest.raises(mp.MobmanError) as info:
        experiment.save_run(small_result(), tmp_path, "run")
    message = str(info.value)
    assert f"cannot write {tmp_path / f'run.{kind}'}" in message
    assert "No space left on device" in message and message.endswith("nothing was written")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", RUN_FILES)
def test_a_failing_write_keeps_the_previous_set_whole(tmp_path, monkeypatch, kind):
    experiment.save_run(small_result(marker=1.0), tmp_path, "run")
    before = _contents(tmp_path)
    assert sorted(before) == ["run.csv", "run.json", "run.npz"]
    _fail_at(monkeypatch, kind)
    with pytest.raises(mp.MobmanError) as info:
        experiment.save_run(small_result(marker=2.0), tmp_path, "run")
    assert str(info.value).endswith("the previous run.npz/.csv/.json are unchanged")
    assert _contents(tmp_path) == before


def test_a_failing_rename_puts_the_previous_set_back(tmp_path, monkeypatch):
    experiment.save_run(small_result(marker=1.0), tmp_path, "run")
    before = _contents(tmp_path)
    replace = os.replace

    def fail_on_the_csv(source, destination):  # the new csv only, not the previous one put back
        if str(destination) == str(tmp_path / "run.csv") and "previous" not in str(source):
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        replace(source, destination)

    monkeypatch.setattr(experiment.os, "replace", fail_on_the_csv)
    with pytest.raises(mp.MobmanError, match=r"run.csv.*Input/output error.*previous run.npz/.csv/.json are unchanged"):
        experiment.save_run(small_result(marker=2.0), tmp_path, "run")
    assert _contents(tmp_path) == before


def test_a_new_set_replaces_the_previous_one_whole(tmp_path):
    experiment.save_run(small_result(marker=1.0), tmp_path, "run")
    paths = experiment.save_run(small_result(n=5, marker=2.0), tmp_path, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.json", "run.npz"]
    assert paths == {kind: tmp_path / f"run.{kind}" for kind in RUN_FILES}
    assert len(SimulationResult.load(paths["npz"])) == 5
    assert json.loads(paths["json"].read_text())["samples"] == 5
    assert len(paths["csv"].read_text().splitlines()) == 6


def test_a_folder_in_the_way_is_refused_and_kept(tmp_path):
    (tmp_path / "run.csv").mkdir()
    (tmp_path / "run.csv" / "notes.txt").write_text("mine")
    with pytest.raises(mp.MobmanError, match=r"run.csv is a folder"):
        experiment.save_run(small_result(), tmp_path, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    assert (tmp_path / "run.csv" / "notes.txt").read_text() == "mine"


# ------------------------------------------------ result files: declared sizes
def zip_bomb(path, megabytes):
    """A result file whose q declares ``megabytes`` MB of float64 zeros,
    deflated to about a thousandth of that; written without holding it."""
    small = small_result().save(path.with_name("small.npz"))
    rows = megabytes * 2**20 // 56
    with zipfile.ZipFile(small) as source, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as out:
        for item in source.infolist():
            if item.filename != "q.npy":
                out.writestr(item, source.read(item))
        with out.open("q.npy", "w", force_zip64=True) as stream:
            np.lib.format.write_array_header_1_0(stream, {"descr": "<f8", "fortran_order": False, "shape": (rows, 7)})
            for start in range(0, rows * 56, 2**20):
                stream.write(bytes(min(2**20, rows * 56 - start)))
    small.unlink()
    return path


def test_a_zip_bomb_is_refused_from_its_headers(tmp_path, monkeypatch):
    bomb = zip_bomb(tmp_path / "bomb.npz", 64)
    assert bomb.stat().st_size < 2**20
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", "16M")
    with pytest.raises(
        MemoryBudgetError,
        match=r"loading .*bomb.npz would take about 64\.0 MB, more than the "
        r"memory budget of 16\.0 MB \(set by MOBMAN_PIN_MEMORY_BUDGET\)",
    ):
        SimulationResult.load(bomb)


def test_loading_a_zip_bomb_keeps_the_memory_small(tmp_path):
    """Peak resident memory of a child that loads a 256 MB bomb under a 16 MB
    budget: the refusal comes before any data is decompressed."""
    bomb = zip_bomb(tmp_path / "bomb.npz", 256)
    script = textwrap.dedent(f"""
        import json, resource
        import mobman_pin
        from mobman_pin import MobmanError
        from mobman_pin.results.result import SimulationResult
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        try:
            SimulationResult.load({str(bomb)!r})
            outcome = "loaded"
        except MobmanError as exc:
            outcome = type(exc).__name__
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(json.dumps({{"outcome": outcome, "before_kb": before, "after_kb": after,
                          "package": mobman_pin.__file__}}))
    """)
    env = {**os.environ, "MOBMAN_PIN_MEMORY_BUDGET": "16M", "PYTHONPATH": str(ROOT)}
    child = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert child.returncode == 0, child.stderr
    measured = json.loads(child.stdout)
    assert measured["package"] == str(ROOT / "mobman_pin" / "__init__.py")
    assert measured["outcome"] == "MemoryBudgetError"
    assert measured["after_kb"] - measured["before_kb"] < 8 * 1024, measured  # under 8 MB of the 256 declared


@pytest.mark.parametrize(
    "label, changes, message",
    [
        ("no samples", dict(n=0), r"holds no samples"),
        ("all NaN", dict(t=np.full(3, np.nan), marker=np.nan), r"t\[0\] = nan: time must be finite"),
        ("time running back", dict(t=np.array([0.0, 0.02, 0.01])), r"t\[2\] = 0.01 after t\[1\] = 0.02"),
        ("a series one sample short", dict(q=np.zeros((2, 7))), r"SimulationResult.q has shape \(2, 7\)"),
    ],
)
def test_result_files_that_hold_no_run_name_the_file(tmp_path, label, changes, message):
    path = tmp_path / "r.npz"
    n, marker = changes.pop("n", 3), changes.pop("marker", 0.0)
    arrays = {name: getattr(small_result(n=max(n, 1), marker=marker), name)[:n] for name in SERIES}
    arrays.update(changes)
    np.savez_compressed(path, **arrays, info_json=np.array(json.dumps(INFO)))
    with pytest.raises(mp.MobmanError, match=rf"{path} .*{message}"):
        SimulationResult.load(path)


@pytest.mark.parametrize(
    "label, member, array, message",
    [
        ("objects", "d", np.array([None, 1], dtype=object), r"d holds object \(Python objects, never unpickled\)"),
        ("text where numbers go", "tau", np.array(["a", "b", "c"]), r"tau holds <U1 \(not numbers\)"),
        ("a header that is no text", "info_json", np.zeros(3), r"its header is float64 \(3,\), not text"),
        ("a header of megabytes", "info_json", np.array("x" * (2**18 + 1)), r"its header declares 1048580 bytes"),
    ],
)
def test_result_members_are_refused_from_their_headers(tmp_path, label, member, array, message):
    path = small_result().save(tmp_path / "r.npz")
    with zipfile.ZipFile(path) as archive:
        members = {item.filename: archive.read(item) for item in archive.infolist()}
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            if name != f"{member}.npy":
                archive.writestr(name, data)
        with archive.open(f"{member}.npy", "w") as stream:
            np.lib.format.write_array(stream, array, allow_pickle=True)
    with pytest.raises(mp.MobmanError, match=rf"{path} is not a mobman_pin result file: {message}"):
        SimulationResult.load(path)


def test_a_saved_result_loads_back_whole(tmp_path):
    result = small_result(n=4, marker=0.5)
    loaded = SimulationResult.load(result.save(tmp_path / "r.npz"))
    for name in SERIES:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(result, name))
    assert loaded.joint_names == result.joint_names


# ------------------------------------------------------ the hostile campaign
PAPER = mp.paper_robot_urdf().read_text()
ARM_1_INERTIA = '<inertia ixx="2.6e-4" ixy="0" ixz="0" iyy="2.6e-4" iyz="0" izz="2.6e-4"/>'
ARM_1_JOINT = '<parent link="base_link"/>\n    <child link="arm_link_1"/>'

#: URDFs mutated from the shipped one: file name -> (text replaced, replacement).
URDF_MUTATIONS = {
    # numbers
    "nan_inertia": ('ixx="2.6e-4"', 'ixx="nan"'),
    "infinite_mass": ('<mass value="1.07"/>', '<mass value="inf"/>'),
    "mass_as_a_word": ('<mass value="1.07"/>', '<mass value="heavy"/>'),
    "inertial_without_mass": ('<mass value="1.07"/>', ""),
    "inertia_missing_a_moment": ('ixy="0" ixz="0" iyy="2.6e-4"', 'ixz="0" iyy="2.6e-4"'),
    "not_positive_definite": (ARM_1_INERTIA, ARM_1_INERTIA.replace('ixy="0"', 'ixy="5e-4"')),
    "negative_moment": (ARM_1_INERTIA, ARM_1_INERTIA.replace('ixx="2.6e-4"', 'ixx="-2.6e-4"')),
    "triangle_inequality": (ARM_1_INERTIA, ARM_1_INERTIA.replace('izz="2.6e-4"', 'izz="9e-4"')),
    "origin_as_words": ('<origin xyz="0.508 0 0.04"', '<origin xyz="0.508 up 0.04"'),
    "infinite_rpy": ('<origin xyz="0.508 0 0.04" rpy="0 0 0"/>', '<origin xyz="0.508 0 0.04" rpy="0 0 -inf"/>'),
    "zero_axis": ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>'),
    "nan_axis": ('<axis xyz="0 0 1"/>', '<axis xyz="nan 0 1"/>'),
    "short_axis": ('<axis xyz="0 0 1"/>', '<axis xyz="0 1"/>'),
    "limits_crossed": ('lower="-3.14159" upper="3.14159" effort="20"', 'lower="1" upper="-1" effort="20"'),
    "infinite_effort": ('effort="20"', 'effort="inf"'),
    "nan_velocity": ('effort="20" velocity="10"', 'effort="20" velocity="nan"'),
    # names and structure
    "unknown_parent": ('<parent link="arm_link_1"/>', '<parent link="arm_link_7"/>'),
    "unknown_child": ('<child link="arm_link_2"/>', '<child link="arm_link_8"/>'),
    "two_parents": ('<child link="arm_link_2"/>', '<child link="arm_link_1"/>'),
    "loop": (ARM_1_JOINT, ARM_1_JOINT.replace("base_link", "end_effector")),
    "two_roots": ('  <joint name="end_effector_joint"', '  <link name="spare"/>\n  <joint name="end_effector_joint"'),
    "link_twice": ('<link name="end_effector">', '<link name="arm_link_2">'),
    "joint_without_parent": ('<parent link="arm_link_2"/>', ""),
    "unknown_joint_type": ('type="revolute"', 'type="spinning"'),
}

SHORT = 'name = "short"\nduration = 0.2\n'
DEEP = "[" * 50_000 + "]" * 50_000
INFO = {
    "joint_names": ["a", "b", "c", "d"],
    "backend": "python",
    "partial": False,
    "message": "completed",
    "metadata": {},
}


def _urdf(old_new):
    def make(path):
        old, new = old_new
        assert old in PAPER, old
        path.write_text(PAPER.replace(old, new, 1))

    return make


def _result(n=3, **changes):
    def make(path):
        arrays = {name: getattr(small_result(n=max(n, 1)), name)[:n] for name in SERIES}
        arrays.update(changes)
        np.savez_compressed(path, **arrays, info_json=np.array(json.dumps(INFO)))

    return make


def _member(member, array):
    def make(path):
        small_result().save(path)
        with zipfile.ZipFile(path) as archive:
            members = {item.filename: archive.read(item) for item in archive.infolist()}
        with zipfile.ZipFile(path, "w") as archive:
            for name, data in members.items():
                if name != f"{member}.npy":
                    archive.writestr(name, data)
            with archive.open(f"{member}.npy", "w") as stream:
                np.lib.format.write_array(stream, array, allow_pickle=True)

    return make


def _sparse(size):
    def make(path):
        with open(path, "wb") as handle:
            handle.truncate(size)  # sparse: the size is declared, not written

    return make


#: Files a case may name: file name -> writer(path).
FILES = {
    **{f"{name}.urdf": _urdf(mutation) for name, mutation in URDF_MUTATIONS.items()},
    "huge.urdf": _sparse(51 * 2**20),
    "s.toml": lambda path: path.write_text(SHORT),
    "same_name.toml": lambda path: path.write_text(SHORT.replace("0.2", "0.4")),
    "deep.toml": lambda path: path.write_text(f'name = "deep"\nduration = {DEEP}\n'),
    "deep_table.toml": lambda path: path.write_text("name = " + "{a = " * 50_000 + "1" + "}" * 50_000 + "\n"),
    "bad_robot.toml": lambda path: path.write_text(SHORT + '[robot]\nurdf = "nan_inertia.urdf"\n'),
    "empty.npz": _result(n=0),
    "all_nan.npz": _result(t=np.full(3, np.nan), q=np.full((3, 7), np.nan)),
    "time_backwards.npz": _result(t=np.array([0.0, 0.02, 0.01])),
    "ragged.npz": _result(q=np.zeros((2, 7))),
    "objects.npz": _member("d", np.array([None, 1], dtype=object)),
    "huge_header.npz": _member("info_json", np.array("x" * (2**18 + 1))),
    "deep_header.npz": _member("info_json", np.array("[" * 100_000 + "]" * 100_000)),
    "bomb.npz": lambda path: zip_bomb(path, 64),
}

U = "{d}/%s.urdf"
R = ["animate", "--html", "{d}/x.html", "--result"]
HOSTILE_FILES = [
    # URDF numbers urdfdom would drop or misread
    ("NaN moment of inertia", ["info", "--urdf", U % "nan_inertia"], r"link 'arm_link_1' has <inertia ixx='nan'>"),
    ("infinite mass", ["info", "--urdf", U % "infinite_mass"], r"link 'arm_link_1' has <mass value='inf'>"),
    ("mass as a word", ["info", "--urdf", U % "mass_as_a_word"], r"<mass value='heavy'>: not a number"),
    (
        "an inertial without mass",
        ["info", "--urdf", U % "inertial_without_mass"],
        r"link 'arm_link_1' has an <inertial> without <mass>",
    ),
    ("inertia missing a moment", ["info", "--urdf", U % "inertia_missing_a_moment"], r"<inertia> without ixy"),
    (
        "inertia not positive definite",
        ["info", "--urdf", U % "not_positive_definite"],
        r"link 'arm_link_1' has an inertia that is not positive definite \(ixx=0.00026, .*ixy=0.0005",
    ),
    (
        "negative moment",
        ["info", "--urdf", U % "negative_moment"],
        r"ixx=-0.00026.*not positive definite|"
        r"not positive definite.*ixx=-0.00026",
    ),
    (
        "triangle inequality",
        ["info", "--urdf", U % "triangle_inequality"],
        r"link 'arm_link_1' .*\(0.00026, 0.00026, 0.0009\) kg m\^2 break the triangle inequality",
    ),
    (
        "origin as words",
        ["info", "--urdf", U % "origin_as_words"],
        r"joint 'arm_joint_2' has <origin xyz='0.508 up 0.04'>",
    ),
    ("infinite rpy", ["info", "--urdf", U % "infinite_rpy"], r"joint 'arm_joint_2' has <origin rpy='0 0 -inf'>"),
    (
        "zero axis",
        ["info", "--urdf", U % "zero_axis"],
        r"joint 'arm_joint_1' has <axis xyz='0 0 0'>: an axis must not be zero",
    ),
    ("NaN axis", ["info", "--urdf", U % "nan_axis"], r"joint 'arm_joint_1' has <axis xyz='nan 0 1'>"),
    ("axis of two numbers", ["info", "--urdf", U % "short_axis"], r"<axis xyz='0 1'>: expected 3 numbers"),
    (
        "limits crossed",
        ["info", "--urdf", U % "limits_crossed"],
        r"joint 'arm_joint_1' has <limit lower='1' upper='-1'>",
    ),
    ("infinite effort", ["info", "--urdf", U % "infinite_effort"], r"joint 'arm_joint_1' has <limit effort='inf'>"),
    ("NaN velocity limit", ["info", "--urdf", U % "nan_velocity"], r"joint 'arm_joint_1' has <limit velocity='nan'>"),
    # URDF names and structure
    (
        "unknown parent link",
        ["info", "--urdf", U % "unknown_parent"],
        r"joint 'arm_joint_2' has parent link 'arm_link_7'",
    ),
    ("unknown child link", ["info", "--urdf", U % "unknown_child"], r"joint 'arm_joint_2' has child link 'arm_link_8'"),
    ("a link with two parents", ["info", "--urdf", U % "two_parents"], r"link 'arm_link_1' has two parents"),
    ("a joint loop", ["info", "--urdf", U % "loop"], r"the joints make a loop: arm_link_1 -> end_effector -> "),
    ("two root links", ["info", "--urdf", U % "two_roots"], r"2 root links \('base_link', 'spare'\)"),
    ("a link defined twice", ["info", "--urdf", U % "link_twice"], r"link 'arm_link_2' is defined 2 times"),
    (
        "a joint without parent",
        ["info", "--urdf", U % "joint_without_parent"],
        r"joint 'end_effector_joint' has no <parent link=...>",
    ),
    (
        "unknown joint type",
        ["info", "--urdf", U % "unknown_joint_type"],
        r"Pinocchio cannot build a model: Joint \[arm_joint_1\] has no known type \[spinning\]",
    ),
    (
        "a URDF of 51 MB",
        ["info", "--urdf", "{d}/huge.urdf"],
        r"huge.urdf: is 51.0 MB; a robot description is at most 50 MB",
    ),
    ("a scenario naming a bad URDF", ["simulate", "{d}/bad_robot.toml"], r"nan_inertia.urdf: link 'arm_link_1'"),
    # result files
    ("a result of no samples", [*R, "{d}/empty.npz"], r"empty.npz holds no samples"),
    ("an all-NaN result", [*R, "{d}/all_nan.npz"], r"all_nan.npz .*t\[0\] = nan: time must be finite"),
    (
        "a result whose time runs back",
        [*R, "{d}/time_backwards.npz"],
        r"time_backwards.npz .*t\[2\] = 0.01 after t\[1\] = 0.02",
    ),
    ("arrays of inconsistent lengths", [*R, "{d}/ragged.npz"], r"ragged.npz .*SimulationResult.q has shape \(2, 7\)"),
    ("a result holding objects", [*R, "{d}/objects.npz"], r"objects.npz .*d holds object"),
    ("a result header of megabytes", [*R, "{d}/huge_header.npz"], r"huge_header.npz .*header declares 1048580 bytes"),
    (
        "a result header nested 100,000 deep",
        [*R, "{d}/deep_header.npz"],
        r"deep_header.npz is not a mobman_pin result file \(RecursionError",
    ),
    ("a zip bomb", [*R, "{d}/bomb.npz"], r"loading .*bomb.npz would take about 64.0 MB, more than the memory budget"),
    # scenario files and --set
    ("a scenario nested 50,000 deep", ["simulate", "{d}/deep.toml"], r"deep.toml: arrays or tables nested too deep"),
    ("a scenario table nested 50,000 deep", ["simulate", "{d}/deep_table.toml"], r"deep_table.toml: arrays or tables"),
    (
        "--set nested 50,000 deep",
        ["simulate", "{d}/s.toml", "--set", f"duration={DEEP}"],
        r"--set 'duration=\[\[\[.*: arrays or tables nested too deep",
    ),
    (
        "compare --out, one name twice",
        ["compare", "{d}/s.toml", "{d}/same_name.toml", "--out", "{d}/out"],
        r"s.toml and .*same_name.toml are both named 'short'",
    ),
]


@pytest.mark.parametrize("label, argv, message", HOSTILE_FILES, ids=[c[0] for c in HOSTILE_FILES])
def test_hostile_files_get_one_line_and_exit_2(label, argv, message, tmp_path, capsys, monkeypatch):
    folder = tmp_path / "work"
    folder.mkdir()
    args = [a.format(d=folder) for a in argv]
    for name, make in FILES.items():
        if any(name in a for a in args) or (name == "nan_inertia.urdf" and "bad_robot.toml" in " ".join(args)):
            make(folder / name)
    if args[0] == "simulate":
        args += ["--out", str(folder / "runs")]
    monkeypatch.chdir(folder)
    monkeypatch.setenv("MOBMAN_PIN_MEMORY_BUDGET", "32M")
    before = sorted(tmp_path.iterdir())
    inside = sorted(folder.iterdir())
    status = main(args + ["--quiet"] if args[0] in ("simulate", "compare", "animate") else args)
    assert_one_error_line(status, capsys.readouterr().err, message, label)
    assert sorted(tmp_path.iterdir()) == before  # nothing written beside the folder
    runs = folder / "runs"  # simulate's --out, made before the robot loads: it stays empty
    assert sorted(set(folder.iterdir()) - {runs}) == inside and not (runs.exists() and any(runs.iterdir()))


def test_the_file_campaign_is_large_enough():
    assert len(HOSTILE_FILES) >= 30


def test_running_out_of_memory_is_one_line_naming_the_command_and_the_budget(monkeypatch, capsys):
    from mobman_pin import cli

    def exhausted(args):
        raise MemoryError

    monkeypatch.setattr(cli, "cmd_info", exhausted)
    monkeypatch.delenv("MOBMAN_PIN_MEMORY_BUDGET", raising=False)
    status = main(["info", "--urdf", "robot.urdf"])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("mobman: error: mobman info --urdf robot.urdf ran out of memory.")
    assert "memory budget (50% of the memory available now; MOBMAN_PIN_MEMORY_BUDGET changes it)" in err


@pytest.mark.parametrize(
    "label, header, message",
    [
        ("metadata a number", {"metadata": 5}, r"its header's metadata = 5 is not a dict"),
        ("metadata a list", {"metadata": []}, r"its header's metadata = \[\] is not a dict"),
        ("partial a word", {"partial": "yes"}, r"its header's partial = 'yes' is not a bool"),
        ("joint names not strings", {"joint_names": [1, 2, 3, 4]}, r"its joint names are not all strings"),
        ("too many joint names", {"joint_names": [f"j{i}" for i in range(100)]}, r"100 joint names for 4 torque"),
        ("an unknown backend", {"backend": "gpu"}, r"backend 'gpu' is neither of python, compiled"),
    ],
)
def test_a_result_header_of_the_wrong_shape_is_refused(tmp_path, label, header, message):
    """Each header value is checked for its type before it is used (a
    list as metadata was an AttributeError in animate)."""
    path = tmp_path / "r.npz"
    arrays = {name: getattr(small_result(), name) for name in SERIES}
    np.savez_compressed(path, **arrays, info_json=np.array(json.dumps({**INFO, **header})))
    with pytest.raises(mp.MobmanError, match=rf"{path} is not a mobman_pin result file: {message}"):
        SimulationResult.load(path)


# ------------------------------------------------- a joint name against the CSV
#: A joint name that would split a naive CSV header and run as a formula.
HOSTILE_JOINT = 'a,b"=HYPERLINK(1)'


def test_a_joint_named_to_break_the_csv_is_one_quoted_column(tmp_path, capsys):
    """A URDF's joint name is a header cell of the run's CSV: quoted per
    RFC 4180, it reads back as one column of its own name, and every row
    has the header's width."""
    (tmp_path / "robot.urdf").write_text(
        PAPER.replace('<joint name="arm_joint_1"', '<joint name="a,b&quot;=HYPERLINK(1)"', 1)
    )
    (tmp_path / "s.toml").write_text(
        f'name = "hostile"\nduration = 0.05\n[robot]\nurdf = "robot.urdf"\narm = [\'{HOSTILE_JOINT}\', "arm_joint_2"]\n'
    )
    assert main(["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "runs"), "--quiet"]) == 0, (
        capsys.readouterr().err
    )
    with open(tmp_path / "runs" / "hostile.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    header = rows[0]
    joints = ["right_wheel_joint", "left_wheel_joint", HOSTILE_JOINT, "arm_joint_2"]
    joint_columns = [f"{label}_{joint}" for label in ("tau", "d", "d_hat") for joint in joints]
    assert header[7 : 7 + len(joint_columns)] == joint_columns
    assert all(name.startswith(("normal_", "mu_needed_", "zmp_margin")) for name in header[7 + len(joint_columns) :])
    assert len(rows) > 10 and all(len(row) == len(header) for row in rows)
    assert all(isinstance(float(cell), float) for row in rows[1:] for cell in row)  # numbers, each in its column


def test_a_header_cell_that_would_be_a_formula_is_neutralised(tmp_path):
    """Each header cell of a run's CSV starts with its label (t, ee_x,
    tau_NAME, ...): never a formula; the writer neutralises any that would be."""
    path = small_result().to_csv(tmp_path / "run.csv")
    with open(path, newline="") as handle:
        header = next(csv.reader(handle))
    assert header[:7] == ["t", "ee_x", "ee_y", "ee_z", "ee_des_x", "ee_des_y", "ee_des_z"]
    assert not any(cell.startswith(("=", "+", "-", "@", "\t", "\r")) for cell in header)
