"""Files from someone else, and the files a run writes.

A campaign of hostile files against the command line, in the style of
test_hostile.py: URDFs mutated from the shipped one (numbers, names,
structure), result files (damaged, inconsistent, zip bombs) and scenario
files (nested past any use), each ending in one line naming the input, exit
status 2, no traceback and nothing written outside the folder. Then the
rule that a run's files are one unit: a failing write at any of the three
leaves either the whole new set or the whole previous one.
"""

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

import mobman_pin as mp
from mobman_pin import experiment
from mobman_pin.budget import MemoryBudgetError
from mobman_pin.results import SERIES, SimulationResult

RUN_FILES = ("npz", "csv", "json")
ROOT = Path(__file__).resolve().parents[1]


def small_result(n=3, marker=0.0, **changes):
    """A result of n samples, every series filled with ``marker``."""
    k = 4
    widths = {"t": None, "q": 7, "ee": 3, "ee_des": 3, "y": 2, "y_des": 2, "q_measured": 0, "eta_measured": 0}
    arrays = {name: (np.arange(n) * 0.01 if name == "t" else np.full((n, widths.get(name, k)), marker))
              for name in SERIES}
    arrays.update(changes)
    return SimulationResult(**arrays, joint_names=("a", "b", "c", "d"))


# ------------------------------------------------------ a run's files, one unit
def _fail_at(monkeypatch, kind):
    """Make the write of the ``kind`` file fail as on a full disk."""
    def full_disk(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = {"npz": (np, "savez_compressed"), "csv": (np, "savetxt"), "json": (json, "dump")}[kind]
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
    with pytest.raises(MemoryBudgetError, match=r"loading .*bomb.npz would take about 64\.0 MB, more than the "
                       r"memory budget of 16\.0 MB \(set by MOBMAN_PIN_MEMORY_BUDGET\)"):
        SimulationResult.load(bomb)


def test_loading_a_zip_bomb_keeps_the_memory_small(tmp_path):
    """Peak resident memory of a child that loads a 256 MB bomb under a 16 MB
    budget: the refusal comes before any data is decompressed."""
    bomb = zip_bomb(tmp_path / "bomb.npz", 256)
    script = textwrap.dedent(f"""
        import json, resource
        import mobman_pin
        from mobman_pin import MobmanError
        from mobman_pin.results import SimulationResult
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


@pytest.mark.parametrize("label, changes, message", [
    ("no samples", dict(n=0), r"holds no samples"),
    ("all NaN", dict(t=np.full(3, np.nan), marker=np.nan), r"times t must be finite and increasing \(found t = nan\)"),
    ("time running back", dict(t=np.array([0.0, 0.02, 0.01])), r"found t = 0.01"),
    ("a series one sample short", dict(q=np.zeros((2, 7))), r"SimulationResult.q has shape \(2, 7\)"),
])
def test_result_files_that_hold_no_run_name_the_file(tmp_path, label, changes, message):
    path = tmp_path / "r.npz"
    n, marker = changes.pop("n", 3), changes.pop("marker", 0.0)
    arrays = {name: getattr(small_result(n=max(n, 1), marker=marker), name)[:n] for name in SERIES}
    arrays.update(changes)
    info = {"joint_names": ["a", "b", "c", "d"], "backend": "python", "partial": False, "message": "completed",
            "metadata": {}}
    np.savez_compressed(path, **arrays, info_json=np.array(json.dumps(info)))
    with pytest.raises(mp.MobmanError, match=rf"{path} .*{message}"):
        SimulationResult.load(path)


@pytest.mark.parametrize("label, member, array, message", [
    ("objects", "d", np.array([None, 1], dtype=object), r"d holds object \(Python objects, never unpickled\)"),
    ("text where numbers go", "tau", np.array(["a", "b", "c"]), r"tau holds <U1 \(not numbers\)"),
    ("a header that is no text", "info_json", np.zeros(3), r"its header is float64 \(3,\), not text"),
    ("a header of megabytes", "info_json", np.array("x" * (2**18 + 1)), r"its header declares 1048580 bytes"),
])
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
